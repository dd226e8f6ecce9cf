# DPM-R calibration of the model next to this file (dpm-ros calibrate): the estimator's C_α,th.
# Cα,r here is the DPM's latent F_y,r/α_r, not the tire's physical cornering stiffness.
c_alpha_threshold: 56385.6
rule: C_α,th = the q-quantile of the fitted DPM's Cα,r = F_y,r/α_r over the dry-road
  windows with alpha_min ≤ |α_r| ≤ alpha_max and vx ≥ min_speed
quantile: 0.1
alpha_min: 0.01
alpha_max: 0.05
min_speed: 3.0
windows: 2925
windows_used: 668
c_alpha_rear:
  p05: 51773.7763671875
  p10: 56385.61171875
  median: 80010.9765625
  p90: 99329.51796875
share_with_delta_c_alpha_zero: 0.8997005988023952
model_file_threshold: 60000.0
model: /tmp/byov/res_work/models/my_car/dpm.pt
data:
- /tmp/byov/res_work/bags/my_car_dry
data_commands:
- /work/main/.venv/bin/dpm-ros collect --external --interface /tmp/byov/res_work/my_sim.yaml
  --surface dry --out /tmp/byov/res_work/bags/my_car_dry --minutes 5
command: dpm-ros calibrate --model /tmp/byov/res_work/models/my_car/dpm.pt --data
  /tmp/byov/res_work/bags/my_car_dry
git: d0a6cd38ce06bd124ce2b01bc74f53b0625efabb
