# dpm_estimator parameters (ros2 run dpm_ros dpm_estimator --ros-args --params-file <this>).
dpm_estimator:
  ros__parameters:
    use_sim_time: true
    model: dpm                    # 'dpm' = the DPM shipped in the package, or a model file path
    c_alpha_threshold: .nan       # [N/rad] C_α,th of ΔCα = max(0, C_α,th − Cα,r) (paper eq. 10); .nan = <model>.calibration.yaml next to the model file (dpm-ros calibrate), else the model file's value; a number overrides both
    stiffness_filter_tau: 0.0     # [s] low-pass on Cα,r before ΔCα: the remedy for noisy odometry (less noise, ~τ delay; msg_docs/sensing.md); 0 = off
    threads: 1                    # torch threads (1: the same floats as an in-process run)
    wait_for_commands: true       # hold the estimate for t_k until the commands answering t_{k-1} are in
    stamp_window: 1.0         # [s sim] stamps further ahead of the clock are refused; further back = time jump (msg_docs/stamps.md)
    interface: ""             # topic contract YAML (names, QoS, frames); "" = the defaults of config/interface.yaml
