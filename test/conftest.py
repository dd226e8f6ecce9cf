"""Fixtures shared by the whole test tree."""

from __future__ import annotations

import pytest


@pytest.fixture()
def context():
    """A private rclpy context (no signal handlers) for building nodes without spinning them."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(args=[], context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    yield ctx
    rclpy.try_shutdown(context=ctx)
