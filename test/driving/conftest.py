"""Every ROS process of this test session stays on this machine, in a domain of its own.

Applied at import, before any test initialises rclpy; child processes inherit the environment.
Also: the in-process maneuver runs shared by several tests, computed once per session.
"""

from __future__ import annotations

import functools

import pytest

from dpm_ros.graph.env import apply_isolated_env

ROS_ENV = apply_isolated_env()

TRACK_OF = {"zigzag": "six_corner", "high_speed": "six_corner", "slide": "flat_ground", "random": "flat_ground"}


@functools.lru_cache(maxsize=None)
def _maneuver_run(maneuver: str, mu: float, duration: float = 60.0, seed: int = 0):
    """(log, driver, track) of one in-process episode on the maneuver's track at friction ``mu``."""
    from dpm_ros.driving import make_driver
    from dpm_ros.experiments.maneuver_drive import ManeuverDriveConfig, run_maneuver_drive
    from dpm_ros.track import load_track

    track = load_track(TRACK_OF[maneuver], mu=mu)
    driver = make_driver(maneuver, track, seed)
    log = run_maneuver_drive(ManeuverDriveConfig(track=track, maneuver=maneuver, duration=duration, seed=seed),
                             driver=driver)
    return log, driver, track


@pytest.fixture(scope="session")
def maneuver_run():
    """``maneuver_run(maneuver, mu, duration=60, seed=0) -> (log, driver, track)``, cached per session."""
    return _maneuver_run
