# smppi_controller parameters (ros2 run dpm_ros smppi_controller --ros-args --params-file <this>).
# The in-process experiments read this same file (dpm_ros.mppi.settings.load_controller_settings),
# so both run with identical numbers.  FF-NN, DPM and DPM-R differ only in model and risk_aware.
smppi_controller:
  ros__parameters:
    use_sim_time: true
    model: dpm                    # dynamics model: 'dpm' / 'ffnn' (shipped) or a model file path
    risk_aware: false             # DPM-R: v_ref from ΔCα (estimator/cornering_stiffness); false: fixed v_ref
    v_ref: 11.11                  # fixed reference speed (risk off); v_max of the risk law [m/s]
    risk_v_min: 3.0               # lowest v_ref of the risk law [m/s]
    risk_w1: 1.0                  # w1 of v_ref = v_max − w1·log(w2·ΔCα + w3) [m/s] (one value for every μ)
    risk_w2: 0.001                # w2 of the risk law [rad/N]
    risk_w3: 1.0                  # w3 of the risk law
    risk_floor: 0.0               # DPM-R noise floor [N/rad]: ΔCα below it counts as no risk; 0 = off (the paper's law; results/sensing)
    risk_v_ref_rise: 0.2          # DPM-R: v_ref climbs back at most this fast (falls at once) [m/s²]
    fallback_decel: 3.0           # [m/s²] non-finite odometry / none for odom_timeout: steering held, v_des falls this fast
    track: circle                 # track of the cost map (config/tracks name or YAML path)
    samples: 1024                 # K: sampled sequences per iteration
    samples_min: 256              # trigger timer only: deadline keeping halves K (1024, 512, 256) when a plan would overrun, back when the CPU frees; >= samples: off
    cycle_budget: 0.0             # [s] trigger timer: a plan longer than 0.8 of this steps K down; 0 = the loop's deadline (0.8 × dt = 0.08 s)
    horizon: 30                   # T: steps of dt
    temperature: 10.0             # λ of the path-integral weights
    noise_steer_rate: 0.35        # std of the sampled steering rate [rad/s]
    noise_accel: 1.5              # std of the sampled v_des rate [m/s²]
    smooth_steer_rate: 50.0       # weight of δ̇² per step
    smooth_accel: 0.5             # weight of v̇_des² per step
    vehicle: ""                   # vehicle YAML whose steering block bounds δ, δ̇ ("" = config/vehicle.yaml)
    steer_limit: .nan             # |δ| bound [rad]; .nan = steer_lock_share × the vehicle YAML's steering.max_angle (0.5)
    steer_lock_share: 0.8         # share of full lock the plan may use (full lock is where the learned model has least data)
    steer_rate_limit: .nan        # |δ̇| bound [rad/s]; .nan = the vehicle YAML's steering.max_rate (0.7)
    accel_limit: 4.0              # |v̇_des| bound [m/s²]
    speed_max: 11.11              # v_des upper bound [m/s]
    weight_track: 10000.0         # weight of the cost map M (outside the track)
    track_absorbing: true         # a rollout that left the track counts as outside for the rest of its horizon
    track_margin: 0.0             # keep-out band inside each track edge the cost map counts as outside [m]
    weight_circle: 1.0            # weight of (√(px²+py²) − R)² (circle track only)
    weight_slip: 1.0              # weight of the slip cost
    slip_threshold: 0.1           # α_th of the slip cost's hard part [rad]
    weight_speed: 1.0             # weight of (vx − v_ref)²
    seed: 0                       # seed of the sampling noise
    threads: 1                    # torch intra-op threads (0: torch default)
    compile: true                 # torch.compile the model step at start-up (≈5× faster; falls back to eager if it fails)
    rollout: torch                # torch: the model step by step (CPU or CUDA); fast: the blocked CPU kernel (dpm_ros/mppi/fast_rollout.py, falls back to torch with one WARN)
    wait_for_risk: true            # risk_aware: answer only with the estimate of the same stamp (lockstep)
    risk_timeout: 0.5              # [s sim] risk_aware without waiting: older estimates count as missing
    risk_hold: 5.0                 # [s sim] risk_aware without waiting: across a gap in the odometry (lost link) the last estimate is held this long from its stamp, then v_min; 0: never
    risk_first_wait: 2.0           # [s sim] risk_aware, trigger timer: the first plan waits this long for the estimator's first ΔCα (none by then: v_min)
    publish_rollouts: 0            # sampled rollouts published as markers (0: none)
    publish_track: true            # track edges as markers on controller/track (transient local)
    trigger: odom                  # odom: answer each odometry (lockstep); timer: own 10 Hz clock, overrun-safe (realtime: `dpm-ros up` / drive.launch.py in mode realtime set it)
    odom_timeout: 0.5              # [s] trigger timer: no new odometry this long -> v_des ramps down at 3 m/s², steering held
    stamp_window: 1.0              # [s sim] stamps further ahead of the clock are refused; further back = time jump (msg_docs/stamps.md)
    interface: ""                  # topic contract YAML (names, QoS, frames); "" = defaults (config/interface.yaml)
