# DPM-R calibration of the model next to this file (dpm-ros calibrate): the estimator's C_α,th.
# Cα,r here is the DPM's latent F_y,r/α_r, not the tire's physical cornering stiffness.
c_alpha_threshold: 111823.7
rule: C_α,th = the q-quantile of the fitted DPM's Cα,r = F_y,r/α_r over the dry-road
  windows with alpha_min ≤ |α_r| ≤ alpha_max and vx ≥ min_speed
quantile: 0.1
alpha_min: 0.01
alpha_max: 0.05
min_speed: 3.0
windows: 844
windows_used: 161
c_alpha_rear:
  p05: 108100.828125
  p10: 111823.6640625
  median: 129899.9609375
  p90: 149984.546875
share_with_delta_c_alpha_zero: 0.9006211180124224
model_file_threshold: 60000.0
model: /work/main/results/sensing/training/models/dpm_ideal.pt
data:
- /tmp/L_work/bags/train_ideal/024_zigzag_mu1.00
- /tmp/L_work/bags/train_ideal/025_high_speed_mu1.00
- /tmp/L_work/bags/train_ideal/026_slide_mu1.00
- /tmp/L_work/bags/train_ideal/027_random_mu1.00
data_commands:
- unknown (no readable campaign.yaml)
- unknown (no readable campaign.yaml)
- unknown (no readable campaign.yaml)
- unknown (no readable campaign.yaml)
command: dpm-ros calibrate --model /work/main/results/sensing/training/models/dpm_ideal.pt
  --data /tmp/L_work/bags/train_ideal/024_zigzag_mu1.00 /tmp/L_work/bags/train_ideal/025_high_speed_mu1.00
  /tmp/L_work/bags/train_ideal/026_slide_mu1.00 /tmp/L_work/bags/train_ideal/027_random_mu1.00
git: 31a8da09de6d369fdcf63baa28e59f2203491c26+dirty
