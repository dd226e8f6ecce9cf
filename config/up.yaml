# `dpm-ros up --config <this>`: the closed-loop graph as separate processes (no ros2 launch needed).
# Node parameters come from the node files next to this one (smppi_controller.yaml, ...); this file
# picks what differs per run.  Command-line flags override it.
track: circle          # config/tracks name or YAML path (simulator and the controller's cost map)
mu: 0.5                # road friction of the simulated track (null: the track file's)
controller: dpmr       # dpmr (DPM + risk-aware v_ref) | dpm | ffnn
mode: realtime         # realtime (10 Hz wall clock; controller trigger timer, PI trigger odom) | lockstep (as fast as the nodes answer; odom / v_des)
record: ""             # bag directory to record everything into; "" = no recording
duration: 0.0          # [s sim] stop after this long; 0 = until Ctrl-C
controller_params: {}  # extra smppi_controller parameters, e.g. {samples: 512}
external: false        # true: no simulator of ours; drive the one behind `interface` (see msg_docs/driving_your_own_simulator.md)
interface: ""          # topic contract YAML ("" = config/interface.yaml defaults)
model: ""              # controller (and estimator) model file ("" = the shipped model)
respawn:               # a node that dies is reported (name, exit code or signal) and started again, as launch_ros's respawn
  nodes: [pi_controller, dpm_estimator, smppi_controller]   # the simulator (the car) and the recorder are never respawned
  max_restarts: 3      # per node per run; one more death stops the graph (exit 1).  `respawn: false` or --no-respawn: off
  delay: 1.0           # [s wall] before the restart; meanwhile the simulator's command_timeout brakes the car
