# DPM-R calibration of the model next to this file (dpm-ros calibrate): the estimator's C_α,th.
# Cα,r here is the DPM's latent F_y,r/α_r, not the tire's physical cornering stiffness.
c_alpha_threshold: 76506.3
rule: C_α,th = the q-quantile of the fitted DPM's Cα,r = F_y,r/α_r over the dry-road
  windows with alpha_min ≤ |α_r| ≤ alpha_max and vx ≥ min_speed
quantile: 0.1
alpha_min: 0.01
alpha_max: 0.05
min_speed: 3.0
windows: 6073
windows_used: 1337
c_alpha_rear:
  p05: 67070.4421875
  p10: 76506.2828125
  median: 90498.5
  p90: 101543.21250000001
share_with_delta_c_alpha_zero: 0.8997756170531039
model_file_threshold: 60000.0
model: /tmp/byov_me/res/models/my_car/dpm.pt
data:
- /tmp/byov_me/res/bags/my_car_dry
data_commands:
- /work/main/.venv/bin/dpm-ros collect --external --interface /tmp/byov_me/res/my_sim.yaml
  --surface dry --out /tmp/byov_me/res/bags/my_car_dry --minutes 10
command: dpm-ros calibrate --model /tmp/byov_me/res/models/my_car/dpm.pt --data /tmp/byov_me/res/bags/my_car_dry
git: 0ef94891132208e9c89dd3bc77492966891994e4+dirty
