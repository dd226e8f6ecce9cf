# profile_driver parameters.  It answers each odometry stamp, so it needs no timer; use_sim_time makes
# its log stamps (and anything clock-based) follow the simulator's /clock.
profile_driver:
  ros__parameters:
    use_sim_time: true
    profile: demo             # config/profiles/<name>.yaml or a path
    exit_when_done: false
    stamp_window: 1.0         # [s sim] stamps further ahead of the clock are refused; further back = time jump (msg_docs/stamps.md)
    interface: ""             # topic contract YAML (names, QoS, frames); "" = the defaults of config/interface.yaml
