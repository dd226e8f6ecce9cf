# The paper's 790 m race track (Sec. VI, "Race track"): μ = 0.4 on the corners (the "white
# regions" of the paper's track figure), μ = 1.0 elsewhere.  Eight corners, lane width 10 m,
# straights 24-203 m.  The vertices are a hand-designed octagon scaled (factor 1.02899 × 1.02165) so
# the filleted centre line is 790.0 m long.  Corner radii 18-28 m: every corner is drivable at
# v_max = 40 km/h on μ = 1.0 (R > v_max²/g = 12.6 m) and needs slowing on μ = 0.4 (R < v_max²/(0.4 g)
# = 31.4 m), so speed is limited by friction alone, as in the paper's race track.  The first
# design's 10-18 m corners (racetrack_790_tight) also needed slowing on dry tarmac, and no
# controller that learns the friction only on the patch passed its first corner (results/racetrack).  s = 0 is the start of the long straight leading into
# corner 0 (the car starts at s = 20); corner 0's low-μ patch begins exactly at the corner entry
# (margin_before: 0), as in the paper's first-corner figure (μ: 1.0 -> 0.4 at the corner entry).
# Schema (see dpm_ros/track/track.py):
#   kind: polygon; vertices in driving order (counter-clockwise); corner_radius: fillet per vertex;
#   patches: {corner: i, mu, margin_before, margin_after}, later ones override earlier ones.
# Turning angles [deg]: 90, 45, -60, 105, 75, -45, 60, 90.
name: racetrack_790
kind: polygon
width: 10.0
default_mu: 1.0
spacing: 0.5
patch_margin: 2.0
vertices:
  - [0.0, 0.0]
  - [73.59, 0.0]
  - [140.49, 66.9]
  - [201.42, 50.58]
  - [201.42, 166.21]
  - [140.49, 182.54]
  - [103.7, 246.27]
  - [0.0, 246.27]
corner_radius: [20.0, 28.0, 24.0, 18.0, 22.0, 26.0, 24.0, 20.0]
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
