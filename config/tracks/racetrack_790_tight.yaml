# The first design of the 790 m race track, kept as a harder variant: corner radii 10-18 m, so
# corners 0, 3 and 7 need slowing below v_max even on μ = 1.0, and a μ = 0.4 corner needs
# 6.3-8.4 m/s.  Neither DPM nor DPM-R passed its first corner (results/racetrack notes).
# Otherwise as racetrack_790: μ = 0.4 on the corners (the "white
# regions" of the paper's track figure), μ = 1.0 elsewhere.  Eight corners, lane width 10 m,
# straights 40-217 m.  The vertices are a hand-designed octagon scaled (factor 1.02899) so the
# filleted centre line is 790.0 m long.  s = 0 is the start of the 217 m straight leading into
# corner 0 (the car starts at s = 20); corner 0's low-μ patch begins exactly at the corner entry
# (margin_before: 0), as in the paper's first-corner figure (μ: 1.0 -> 0.4 at the corner entry).
# Schema (see dpm_ros/track/track.py):
#   kind: polygon; vertices in driving order (counter-clockwise); corner_radius: fillet per vertex;
#   patches: {corner: i, mu, margin_before, margin_after}, later ones override earlier ones.
# Turning angles [deg]: 90, 45, -60, 105, 75, -45, 60, 90.
name: racetrack_790_tight
kind: polygon
width: 10.0
default_mu: 1.0
spacing: 0.5
patch_margin: 2.0
vertices:
  - [0.0, 0.0]
  - [72.03, 0.0]
  - [137.51, 65.48]
  - [197.15, 49.51]
  - [197.15, 162.69]
  - [137.51, 178.67]
  - [101.5, 241.05]
  - [0.0, 241.05]
corner_radius: [12.0, 18.0, 15.0, 10.0, 14.0, 16.0, 15.0, 12.0]
start: {s: 20.0}   # on the straight, clear of the last corner patch
patches:
  - {corner: 0, mu: 0.4, margin_before: 0.0, margin_after: 10.0}
  - {corner: 1, mu: 0.4, margin_before: 5.0, margin_after: 10.0}
  - {corner: 2, mu: 0.4, margin_before: 5.0, margin_after: 10.0}
  - {corner: 3, mu: 0.4, margin_before: 5.0, margin_after: 10.0}
  - {corner: 4, mu: 0.4, margin_before: 5.0, margin_after: 10.0}
  - {corner: 5, mu: 0.4, margin_before: 5.0, margin_after: 10.0}
  - {corner: 6, mu: 0.4, margin_before: 5.0, margin_after: 10.0}
  - {corner: 7, mu: 0.4, margin_before: 5.0, margin_after: 10.0}
