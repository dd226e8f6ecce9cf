# pi_controller parameters (ros2 run dpm_ros pi_controller --ros-args --params-file <this>).
# The gain block mirrors the defaults of dpm_ros.control.pi.PIGains; load_pi_gains() reads it too.
pi_controller:
  ros__parameters:
    use_sim_time: true
    kp: 0.35
    ki: 0.05
    kff: 0.012
    integral_limit: 4.0
    brake_ratio: 0.6
    throttle_max: 1.0
    brake_max: 1.0
    hold_speed: 0.3
    hold_vdes: 0.05
    hold_brake: 0.3
    rate_hz: 10.0             # nominal rate; dt of the first step = 1/rate_hz
    v_des_timeout: 0.5        # [s sim] no v_des for this long (odometry stamps) -> safe stop (msg_docs/failsafe.md)
    stale_decel: 3.0          # [m/s²] v_des stale: the speed target falls this fast (μ unknown: conservative)
    stale_jerk: 6.0           # [m/s³] ramp-in of that deceleration
    trigger: v_des            # v_des: once per v_des paired with the same-stamp odometry (lockstep) | odom: every odometry (realtime: `dpm-ros up` / drive.launch.py set it)
    stamp_window: 1.0         # [s sim] stamps further ahead of the clock are refused; further back = time jump (msg_docs/stamps.md)
    interface: ""             # topic contract YAML (names, QoS, frames); "" = the defaults of config/interface.yaml
