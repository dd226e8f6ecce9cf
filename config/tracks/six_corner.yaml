# Race track with six sharp corners: training data (zig-zag / high-speed driving) and the paper's
# validation drive (Sec. VI-A).  Centre line 583.6 m, lane width 10 m, straights 44-164 m.
# Schema (see dpm_ros/track/track.py):
#   kind: polygon; vertices: closed loop in driving order (counter-clockwise), one fillet radius per
#   vertex in corner_radius [m]; s = 0 is the start of the straight leading into corner 0.
#   patches: {corner: i, mu, margin_before, margin_after} covers fillet i's arc-length range
#   (extended by the margins) over the lane width + patch_margin each side; later patches override.
# All patches are μ = 1.0 here; variants come from the loader:
#   load_track("six_corner", mu=0.6)                                          # one level everywhere
#   load_track("six_corner", corner_mu=[0.45, 0.55, 0.65, 0.75, 0.85, 0.95])  # validation track
# Turning angles [deg]: 105, 90, -75 (right-hander), 120, 45, 75.
name: six_corner
kind: polygon
width: 10.0
default_mu: 1.0
spacing: 0.5
patch_margin: 2.0
vertices:
  - [0.0, 0.0]
  - [110.0, 0.0]
  - [110.0, 90.0]
  - [177.61, 108.12]
  - [106.9, 178.83]
  - [47.92, 178.83]
corner_radius: [10.0, 14.0, 12.0, 8.0, 15.0, 11.0]
start: {s: 10.0}   # on the straight, clear of the last corner patch
patches:
  - {corner: 0, mu: 1.0, margin_before: 5.0, margin_after: 5.0}
  - {corner: 1, mu: 1.0, margin_before: 5.0, margin_after: 5.0}
  - {corner: 2, mu: 1.0, margin_before: 5.0, margin_after: 5.0}
  - {corner: 3, mu: 1.0, margin_before: 5.0, margin_after: 5.0}
  - {corner: 4, mu: 1.0, margin_before: 5.0, margin_after: 5.0}
  - {corner: 5, mu: 1.0, margin_before: 5.0, margin_after: 5.0}
