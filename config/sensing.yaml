# Odometry sensing presets for vehicle_simulator (parameter `sensing`) and the in-process experiments
# (dpm_ros/vehicle/sensing.py, msg_docs/sensing.md).  `ideal` (built in, not listed) = the exact state,
# published at once: the default.  Per channel (x, y [m], yaw [rad], vx, vy [m/s], r [rad/s]):
#   white_std  std of the independent noise of each message
#   bias_std   stationary std of a first-order Gauss-Markov bias (slow drift), bias_tau its correlation time [s]
# latency [s] + U(0, jitter) [s]: from the state's time to the message's publication (the stamp stays the
# state's time), on the 10 Hz step grid (nearest step: under 0.05 s is 0 steps); drop_rate: messages lost.
#
# The figures are representative of a *class* of state estimator, taken as round numbers from the orders of
# magnitude that public datasheets of that class state (1 sigma); they are not the specification of one device.
# A channel an estimator of the class fuses from several sensors gets the accuracy of its output, not of a raw sensor.
presets:
  rtk_ins:
    description: >-
      survey-grade RTK GNSS-INS (dual antenna, tactical/industrial-grade IMU; the class of OxTS RT3000 and
      NovAtel SPAN): position ~0.02 m with RTK fix, velocity ~0.02 m/s (0.05 km/h RMS class), heading ~0.1 deg,
      gyro bias stability a few deg/h, output latency a few ms over Ethernet
    x: {white_std: 0.02, bias_std: 0.01, bias_tau: 60.0}        # RTK position 1-2 cm
    y: {white_std: 0.02, bias_std: 0.01, bias_tau: 60.0}
    yaw: {white_std: 0.0005, bias_std: 0.0015, bias_tau: 300.0}  # heading 0.1 deg (1.7e-3 rad)
    vx: {white_std: 0.014, bias_std: 0.005, bias_tau: 30.0}     # velocity 0.05 km/h RMS = 0.014 m/s
    vy: {white_std: 0.02, bias_std: 0.005, bias_tau: 30.0}      # lateral velocity ~0.02 m/s
    r: {white_std: 0.0005, bias_std: 0.00002, bias_tau: 600.0}  # rate noise ~0.03 deg/s; bias stability 2-4 deg/h (1-2e-5 rad/s)
    latency: 0.005                                              # ~3-5 ms output latency: 0 steps at 10 Hz
    jitter: 0.002
    drop_rate: 0.001                                            # occasional lost UDP packet
  consumer_ins:
    description: >-
      automotive/consumer GNSS-INS without RTK (single-band or dual-band GNSS with a MEMS IMU and dead
      reckoning; the class of u-blox ZED-F9R/NEO-M8L modules): position ~1.5 m CEP standalone, speed ~0.05 m/s,
      heading ~0.5 deg, MEMS gyro noise ~0.01 deg/s/sqrt(Hz) with a residual bias of a few 0.01 deg/s after
      in-run calibration, navigation output latency of tens of ms plus the bus
    x: {white_std: 0.1, bias_std: 1.0, bias_tau: 100.0}         # 1.5 m CEP: mostly a slowly wandering offset
    y: {white_std: 0.1, bias_std: 1.0, bias_tau: 100.0}
    yaw: {white_std: 0.003, bias_std: 0.008, bias_tau: 100.0}   # heading ~0.5 deg (8.7e-3 rad)
    vx: {white_std: 0.05, bias_std: 0.02, bias_tau: 20.0}       # speed accuracy 0.05 m/s
    vy: {white_std: 0.05, bias_std: 0.05, bias_tau: 10.0}       # vy weakly observable from GNSS + MEMS
    r: {white_std: 0.001, bias_std: 0.001, bias_tau: 300.0}     # 0.06 deg/s noise at 10 Hz; residual bias 0.06 deg/s
    latency: 0.05
    jitter: 0.05
    drop_rate: 0.01
  wheel_imu_ekf:
    description: >-
      production-car odometry without GNSS velocity: an EKF over wheel speeds and the ESC's yaw-rate and
      acceleration sensors with a kinematic vehicle model (vy comes from the model, not measured): wheel-speed
      scale error ~1-2 %, automotive yaw-rate sensor noise ~0.1 deg/s and offset ~0.3 deg/s after
      compensation, dead-reckoned pose drifting by metres, CAN cycle and filter delay ~0.1 s
    x: {white_std: 0.05, bias_std: 2.0, bias_tau: 200.0}        # dead-reckoning drift
    y: {white_std: 0.05, bias_std: 2.0, bias_tau: 200.0}
    yaw: {white_std: 0.002, bias_std: 0.02, bias_tau: 200.0}    # integrated gyro offset, ~1 deg
    vx: {white_std: 0.03, bias_std: 0.1, bias_tau: 30.0}        # wheel radius / slip error ~1 % of 10 m/s
    vy: {white_std: 0.1, bias_std: 0.1, bias_tau: 5.0}          # model-based lateral velocity
    r: {white_std: 0.002, bias_std: 0.005, bias_tau: 300.0}     # 0.1 deg/s noise, 0.3 deg/s offset
    latency: 0.1
    jitter: 0.05
    drop_rate: 0.02
