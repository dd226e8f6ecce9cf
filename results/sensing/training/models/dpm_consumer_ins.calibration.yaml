# DPM-R calibration of the model next to this file (dpm-ros calibrate): the estimator's C_α,th.
# Cα,r here is the DPM's latent F_y,r/α_r, not the tire's physical cornering stiffness.
c_alpha_threshold: 26493.9
rule: C_α,th = the q-quantile of the fitted DPM's Cα,r = F_y,r/α_r over the dry-road
  windows with alpha_min ≤ |α_r| ≤ alpha_max and vx ≥ min_speed
quantile: 0.1
alpha_min: 0.01
alpha_max: 0.05
min_speed: 3.0
windows: 806
windows_used: 274
c_alpha_rear:
  p05: 24428.03671875
  p10: 26493.937109375
  median: 96261.44140625
  p90: 169520.32656250003
share_with_delta_c_alpha_zero: 0.8978102189781022
model_file_threshold: 60000.0
model: /work/main/results/sensing/training/models/dpm_consumer_ins.pt
data:
- /tmp/L_work/bags/train_consumer_ins/024_zigzag_mu1.00
- /tmp/L_work/bags/train_consumer_ins/025_high_speed_mu1.00
- /tmp/L_work/bags/train_consumer_ins/026_slide_mu1.00
- /tmp/L_work/bags/train_consumer_ins/027_random_mu1.00
data_commands:
- unknown (no readable campaign.yaml)
- unknown (no readable campaign.yaml)
- unknown (no readable campaign.yaml)
- unknown (no readable campaign.yaml)
command: dpm-ros calibrate --model /work/main/results/sensing/training/models/dpm_consumer_ins.pt
  --data /tmp/L_work/bags/train_consumer_ins/024_zigzag_mu1.00 /tmp/L_work/bags/train_consumer_ins/025_high_speed_mu1.00
  /tmp/L_work/bags/train_consumer_ins/026_slide_mu1.00 /tmp/L_work/bags/train_consumer_ins/027_random_mu1.00
git: bae41f0bcbf66a0d68467c2cc8fdb937b2c654a6+dirty
