# `dpm-ros up --config <this>`: the closed-loop graph as separate processes (no ros2 launch needed).
# Node parameters come from the node files next to this one (smppi_controller.yaml, ...); this file
# picks what differs per run.  Command-line flags override it.
track: circle          # config/tracks name or YAML path (simulator and the controller's cost map)
mu: 0.5                # road friction of the simulated track (null: the track file's)
controller: dpmr       # dpmr (DPM + risk-aware v_ref) | dpm | ffnn
mode: realtime         # realtime (10 Hz wall clock) | lockstep (as fast as the nodes answer)
record: ""             # bag directory to record everything into; "" = no recording
duration: 0.0          # [s sim] stop after this long; 0 = until Ctrl-C
controller_params: {}  # extra smppi_controller parameters, e.g. {samples: 512}
external: false        # true: no simulator of ours; drive the one behind `interface` (see msg_docs/driving_your_own_simulator.md)
interface: ""          # topic contract YAML ("" = config/interface.yaml defaults)
model: ""              # controller (and estimator) model file ("" = the shipped model)
