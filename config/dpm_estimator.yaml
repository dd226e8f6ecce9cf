# dpm_estimator parameters (ros2 run dpm_ros dpm_estimator --ros-args --params-file <this>).
dpm_estimator:
  ros__parameters:
    use_sim_time: true
    model: dpm                    # 'dpm' = the DPM shipped in the package, or a model file path
    c_alpha_threshold: 110000.0   # [N/rad] C_α,th of ΔCα = max(0, C_α,th − Cα,r) (paper eq. 10)
