"""The paper's controllers as smppi_controller overrides: they differ only in ``model`` and ``risk_aware``.

Everything else is shared (``config/smppi_controller.yaml``); nothing is tuned per controller.
Here in the core so that the graph's stack and the experiments both read it without importing each
other (ARCHITECTURE.md).
"""

from __future__ import annotations

#: controller name → the parameters that make it ("oracle": the upper bound, in-process only)
CONTROLLERS: dict[str, dict] = {
    "dpmr": {"model": "dpm", "risk_aware": True},
    "dpm": {"model": "dpm", "risk_aware": False},
    "ffnn": {"model": "ffnn", "risk_aware": False},
    "oracle": {"model": "dpm", "risk_aware": False},
}


def controller_params(kind: str) -> dict:
    """smppi_controller overrides for the paper's three controllers and the oracle (a fresh dict)."""
    return dict(CONTROLLERS[kind])
