# Circular track of the paper's path-tracking experiment (Sec. VI, "Circular track").
# Schema (see dpm_ros/track/track.py):
#   kind: circle | polygon | flat     width: lane width [m]     default_mu: μ outside patches, (0, 2]
#   radius: centre-line radius [m] (circle centred at (0, 0), driven counter-clockwise)
#   start: {x, y, yaw} or {s} (optional; default centre line at s = 0)
#   patches: [{polygon: [[x, y], ...], mu}, {s_start, s_end, mu}]  (later ones override earlier ones)
# The friction level is set per run: load_track("circle", mu=0.45).
name: circle
kind: circle
radius: 20.0        # lane centre [m]; inner edge 12 m, outer edge 28 m
width: 16.0
default_mu: 1.0
start: {x: 20.0, y: 0.0, yaw: 1.5707963267948966}
patches: []
