# `dpm-ros train` settings (command-line flags override).  FF-NN and DPM share everything here
# except the `dpm:` block, which only the DPM's physics layers read: the fair-comparison rule of
# issue [C] (same trunk, optimizer, schedule, epoch budget, early stopping, data and seeds).
dataset:
  history: 4          # H, paper eq. 4
  dt: 0.1             # [s] control period
  test_fraction: 0.3  # 7:3 split (paper IV-B), by 20 s segments
  segment_s: 20.0
  seed: 0             # split seed (fixed across model seeds so every run sees the same split)
  step_tolerance: 0.25  # stamp steps within ±25 % of dt count as one period (wall-time bags jitter)
model:
  hidden: [64, 64, 64]   # three ReLU hidden layers + the output layer = four FC layers
train:
  epochs: 400
  batch_size: 512
  lr: 0.001
  weight_decay: 0.0
  patience: 20            # early stopping on the test split (paper IV-B)
  lr_decay_patience: 8    # ReduceLROnPlateau on the test score
  lr_decay: 0.5
seeds: [0, 1, 2]
dpm:
  physics_guard: true     # coefficients bounded to physical ranges (false: unbounded affine map)
  # coefficient_ranges: {Fx: [-1.5, 1.5], B: [1.0, 40.0], C: [0.5, 2.5], D: [0.02, 1.6], E: [-4.0, 1.0]}
  #                       the guard's [lo, hi] per coefficient (these are the defaults; Fx in m·g)
  # tire_model: free       # free = per-sample B, C, D, E (the paper); friction_scaled = one learned curve
  #                       per axle, per sample only a friction level (see ModelConfig; screened, not better)
  # combined_slip: none    # ellipse = Fy shrinks with each axle's share of Fx, learned D as μ (screened, not better)
  # load_transfer: false   # true = axle loads move by Fx·h/L (needs chassis.cg_height; screened, not better)
  steering: rate_limited  # "command" = the paper's δ_t; "learned_lag" = first-order steering actuator, learned τ;
                          # "rate_limited" = rate-limited first-order actuator over the history, learned τ and rate
  substeps: 4             # Euler sub-steps of the bicycle layer over dt (paper: 1)
  relaxation: true        # transient tire slip with learned relaxation lengths (paper: false)
  low_speed: 1.0          # [m/s] vx floor in the slip angles
  c_alpha_threshold: 60000.0  # [N/rad] C_α,th of ΔCα (paper eq. 10): stored in the model file, the estimator's fallback only (ARCHITECTURE.md)
