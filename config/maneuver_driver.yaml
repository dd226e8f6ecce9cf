# maneuver_driver parameters (training-data driver, issue [B]).  It answers each odometry stamp, so it
# needs no timer; use_sim_time makes its log stamps follow the simulator's /clock.  All read-only.
maneuver_driver:
  ros__parameters:
    use_sim_time: true
    maneuver: zigzag          # zigzag | high_speed (on a track) | slide | random (flat ground)
    track: six_corner         # centre line for zigzag / high_speed: config/tracks/<name>.yaml or a path;
                              # must be the simulator's track (slide / random ignore it)
    seed: 0                   # random generator seed, integer in [0, 2^32 - 1]
    v_max: 11.11111111111111  # [m/s] highest v_des (40 km/h, the paper's v_max), in (0, 40]
    vehicle_config: ""        # vehicle YAML for steering limit and wheelbase; "" = config/vehicle.yaml
    stamp_window: 1.0         # [s sim] stamps further ahead of the clock are refused; further back = time jump (msg_docs/stamps.md)
    interface: ""             # topic contract YAML (names, QoS, frames); "" = the defaults of config/interface.yaml
