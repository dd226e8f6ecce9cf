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


@pytest.fixture
def one_torch_thread():
    """torch on one thread for the test (deterministic reductions, and room for the nodes it starts)."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
