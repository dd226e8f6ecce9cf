# vehicle_simulator parameters (ros2 run dpm_ros vehicle_simulator --ros-args --params-file <this>).
# Floats may be written as integers.  See msg_docs/ for the topics and the lockstep protocol.
vehicle_simulator:
  ros__parameters:
    mode: realtime            # realtime (wall-timer pacing) | lockstep (step when commands for t_k arrived)
    rate_hz: 10.0             # control / odometry rate [Hz] (read-only after start)
    speed_factor: 1.0         # realtime: sim seconds per wall second
    substep: 0.001            # physics step [s] (read-only after start)
    track: flat_ground        # config/tracks/<name>.yaml or a path; applied at start and on ~/reset
    mu: .nan                  # friction everywhere; .nan = the track's own
    # corner_mu: [0.45, 0.55, 0.65, 0.75, 0.85, 0.95]   # one per corner patch; omit = the track's own
    start_x: .nan             # start pose in map [m, m, rad]; .nan = the track's start pose
    start_y: .nan
    start_yaw: .nan
    start_v: 0.0              # start speed [m/s]
    vehicle_config: ""        # vehicle YAML; "" = config/vehicle.yaml
    command_timeout: 0.5      # [s sim] older commands -> the car's failsafe (msg_docs/failsafe.md)
    failsafe_decel: 3.0       # [m/s²] stale pedals: deceleration target (μ unknown: conservative), brake on measured decel
    failsafe_jerk: 6.0        # [m/s³] ramp-in of that deceleration
    failsafe_yaw_gain: 0.3    # [rad/(rad/s)] stale steering: countersteer per yaw rate beyond the path curvature held
    failsafe_steer_rate: 0.5  # [rad/s] stale steering: most change of the angle
    failsafe_hold_brake: 0.5  # brake pedal before the first command and once stopped (< 0.3 m/s)
    lockstep_timeout: 1.0     # [s wall] lockstep: step with the held command after this long
    lockstep_resend: 0.1      # [s wall] lockstep: republish the current odometry this often while waiting
    lockstep_inputs: [steering, pedals]
    publish_ground_truth: true
    publish_clock: true
    wait_for_subscribers: 0   # before t_0 wait for this many odometry subscribers (lockstep: and the inputs; realtime: the clock starts then)
    wait_for_all_outputs: false  # ... and for one subscriber on every other output
    max_duration: 0.0         # [s sim] stop and exit 0 after this; 0 = unlimited
    interface: ""             # topic contract YAML (names, QoS, frames); "" = the defaults of config/interface.yaml
    # Odometry as a car's state estimator reports it (msg_docs/sensing.md); ground_truth/* stays exact.
    # Presets in config/sensing.yaml, each with its figures and their sources (1 sigma, datasheet classes):
    #   ideal          the exact state at once (default)
    #   rtk_ins        RTK GNSS-INS: vx/vy 0.014/0.02 m/s, r 5e-4 rad/s (bias 2e-5), yaw 0.1 deg, 2 cm, ~5 ms, 0.1 % lost
    #   consumer_ins   GNSS+MEMS INS, no RTK: vx/vy 0.05 m/s (+ bias 0.02/0.05), r 1e-3 rad/s (+ bias 1e-3),
    #                  position bias 1 m, 50-100 ms, 1 % lost
    #   wheel_imu_ekf  wheel speeds + ESC yaw-rate EKF, no GNSS: vy 0.1 m/s (+ bias 0.1, tau 5 s), r 2e-3 rad/s
    #                  (+ bias 5e-3), metres of pose drift, 100-150 ms, 2 % lost
    # or file.yaml[:name] with presets of the same form.  Latency is applied on the step grid (nearest step).
    sensing: ideal
    sensing_seed: 0           # noise, bias, jitter and drops; the same seed gives the same messages
