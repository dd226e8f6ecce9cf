"""The sensing experiment's run names: file stems under runs/ and the remedies' labels.

Its own module so that the experiment and its report both use them without importing each other.
"""

from __future__ import annotations


def run_label(preset: str, track: str, mu, filter_tau: float, risk_floor: float = 0.0) -> str:
    """A run's file stem under runs/ (without a floor: the name it had before the floor existed)."""
    return f"{preset}_{track}_mu{mu}_tau{filter_tau:g}" + (f"_floor{risk_floor:g}" if risk_floor else "")


def remedy_name(filter_tau: float, risk_floor: float = 0.0) -> str:
    """'off', 'τ 1 s', 'floor 8000', 'τ 1 s + floor 8000'."""
    parts = ([f"τ {filter_tau:g} s"] if filter_tau else []) + ([f"floor {risk_floor:g}"] if risk_floor else [])
    return " + ".join(parts) or "off"
