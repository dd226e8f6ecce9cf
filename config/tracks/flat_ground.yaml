# Unbounded flat ground for the sliding and random-motion training maneuvers (Sec. VI-A).
# No centre line: is_outside() is always False, project()/distance_to_centerline() return NaN.
# Schema (see dpm_ros/track/track.py): kind: flat, no width; only polygon patches
#   ({polygon: [[x, y], ...], mu}) are possible.  Friction level per run: load_track("flat_ground", mu=0.5).
name: flat_ground
kind: flat
default_mu: 1.0
start: {x: 0.0, y: 0.0, yaw: 0.0}
patches: []
