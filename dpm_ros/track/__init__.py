"""Race tracks: centre line, lane bounds (the cost map M) and road friction patches.

Plain NumPy/numba, no ROS.  Tracks are YAML data (``config/tracks``); see :mod:`dpm_ros.track.track`
for the schema and :mod:`dpm_ros.track.friction_kernel` for the jitted μ lookup used by the simulator.
"""

from __future__ import annotations

from dpm_ros.track.errors import TrackError
from dpm_ros.track.friction_kernel import FrictionTables, friction_at, friction_many
from dpm_ros.track.track import FrictionPatch, Track, available_tracks, load_track, tracks_dir

__all__ = [
    "FrictionPatch",
    "FrictionTables",
    "Track",
    "TrackError",
    "available_tracks",
    "friction_at",
    "friction_many",
    "load_track",
    "tracks_dir",
]
