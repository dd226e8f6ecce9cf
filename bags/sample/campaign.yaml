command: .venv/bin/dpm-ros collect --out bags/sample --minutes 1.6 --mu-levels 0.6
episodes:
- name: 000_zigzag_mu0.60
  index: 0
  maneuver: zigzag
  track: six_corner
  mu: 0.6
  corner_mu: null
  duration_s: 24.0
  seed: 2968811710
  v_max: 11.11111111111111
- name: 001_high_speed_mu0.60
  index: 1
  maneuver: high_speed
  track: six_corner
  mu: 0.6
  corner_mu: null
  duration_s: 24.0
  seed: 3677149159
  v_max: 11.11111111111111
- name: 002_slide_mu0.60
  index: 2
  maneuver: slide
  track: flat_ground
  mu: 0.6
  corner_mu: null
  duration_s: 24.0
  seed: 745650761
  v_max: 11.11111111111111
- name: 003_random_mu0.60
  index: 3
  maneuver: random
  track: flat_ground
  mu: 0.6
  corner_mu: null
  duration_s: 24.0
  seed: 2884920346
  v_max: 11.11111111111111
wall_s: 38.3
simulated_s: 96.0
