"""Training-data drivers, no ROS: the paper's four maneuvers (the "manual driving" stand-in) and the
campaign plans that schedule them over friction levels.

* :mod:`dpm_ros.driving.maneuvers` — :class:`ManeuverDriver` ``command(t, state) -> (steer, v_des)``
  and :class:`ZigZag`, :class:`HighSpeed`, :class:`Slide`, :class:`RandomMotion`.
* :mod:`dpm_ros.driving.path_following` — pure pursuit on a track's centre line, curvature speed envelope.
* :mod:`dpm_ros.driving.campaign` — the 70-minute training plan and the validation plan.
"""

from __future__ import annotations

from dpm_ros.driving.campaign import (
    MU_LEVELS,
    VALIDATION_CORNER_MU,
    Episode,
    plan_summary,
    training_campaign,
    validation_campaign,
)
from dpm_ros.driving.maneuvers import (
    FLAT_MANEUVERS,
    MANEUVERS,
    TRACK_MANEUVERS,
    V_MAX,
    DriverState,
    HighSpeed,
    ManeuverDriver,
    RandomMotion,
    Slide,
    ZigZag,
    make_driver,
    yaw_through_quaternion,
)

__all__ = [
    "FLAT_MANEUVERS",
    "MANEUVERS",
    "MU_LEVELS",
    "TRACK_MANEUVERS",
    "VALIDATION_CORNER_MU",
    "V_MAX",
    "DriverState",
    "Episode",
    "HighSpeed",
    "ManeuverDriver",
    "RandomMotion",
    "Slide",
    "ZigZag",
    "make_driver",
    "plan_summary",
    "training_campaign",
    "validation_campaign",
    "yaw_through_quaternion",
]
