"""Locate the package's shared data (``config/``) for source checkouts, pip and colcon installs."""

from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE_NAME = "dpm_ros"


def _candidates() -> list[Path]:
    here = Path(__file__).resolve().parent
    out = [here.parent / "config"]  # source checkout / editable install
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            out.append(Path(prefix) / "share" / PACKAGE_NAME / "config")
    out.append(Path(sys.prefix) / "share" / PACKAGE_NAME / "config")
    # colcon: <prefix>/lib/python3.X/site-packages/dpm_ros -> <prefix>/share/dpm_ros/config
    for parent in here.parents:
        out.append(parent / "share" / PACKAGE_NAME / "config")
    return out


def config_dir() -> Path:
    """Return the directory holding ``vehicle.yaml``, ``tracks/`` and node parameter files."""
    for cand in _candidates():
        if (cand / "vehicle.yaml").is_file():
            return cand
    raise FileNotFoundError(
        "dpm_ros config directory not found (looked next to the package, in AMENT_PREFIX_PATH "
        "and in sys.prefix/share/dpm_ros/config)"
    )


def config_file(*parts: str) -> Path:
    """Path of a file under the config directory."""
    return config_dir().joinpath(*parts)
