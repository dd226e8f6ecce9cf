# DPM-R calibration of the model next to this file (dpm-ros calibrate): the estimator's C_α,th.
# Cα,r here is the DPM's latent F_y,r/α_r, not the tire's physical cornering stiffness.
c_alpha_threshold: 121630.2
rule: C_α,th = the q-quantile of the fitted DPM's Cα,r = F_y,r/α_r over the dry-road
  windows with alpha_min ≤ |α_r| ≤ alpha_max and vx ≥ min_speed
quantile: 0.1
alpha_min: 0.01
alpha_max: 0.05
min_speed: 3.0
windows: 5976
windows_used: 1301
c_alpha_rear:
  p05: 115485.578125
  p10: 121630.2421875
  median: 137678.640625
  p90: 152085.15625
share_with_delta_c_alpha_zero: 0.9000768639508071
model_file_threshold: 60000.0
model: dpm_ros/models/default/dpm.pt
data:
- bags/dry
data_commands:
- .venv/bin/dpm-ros collect --out /tmp/byov/dry_ours --mu-levels 1.0 --minutes 10
  --seed 0
command: dpm-ros calibrate --model dpm_ros/models/default/dpm.pt --data bags/dry
git: 489842cfa2359c468a25da17740174c183d76d69+dirty
