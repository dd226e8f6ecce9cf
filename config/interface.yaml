# The topic contract of one deployment: every topic name, frame id and QoS the dpm_ros nodes use,
# plus how `dpm-ros up --external` / `dpm-ros collect --external` drive a simulator that is not ours.
# Copy this file, edit it for your simulator, and pass it everywhere:
#   dpm-ros up --external --interface my_sim.yaml
#   dpm-ros collect --external --interface my_sim.yaml --out bags/my_car
#   ros2 launch dpm_ros drive.launch.py external:=true interface:=/abs/path/my_sim.yaml
#   ros2 run dpm_ros smppi_controller --ros-args -p interface:=/abs/path/my_sim.yaml
# A node started without `interface` uses exactly these defaults.  Names are relative (they resolve
# under the node's namespace; `-r from:=to` still applies on top) unless you write them absolute.
# Each topic: a name, or {name, reliability: reliable|best_effort, durability: volatile|transient_local,
# depth}.  Our subscriptions use the QoS given here: if your simulator publishes odometry best-effort,
# say so (a reliable reader does not match a best-effort writer).  See msg_docs/ for each topic.
topics:
  odom:                  {name: vehicle/odom, reliability: reliable, depth: 100}   # nav_msgs/Odometry in, 10 Hz
  steering_cmd:          {name: vehicle/steering_cmd}      # sensor_msgs/JointState out (joint "steering" [rad])
  v_des:                 {name: vehicle/v_des}             # geometry_msgs/TwistStamped out (linear.x [m/s])
  pedal_cmd:             {name: vehicle/pedal_cmd}         # sensor_msgs/JointState out (throttle, brake in [0, 1])
  actuators:             {name: vehicle/actuators}         # optional: applied steering/throttle/brake/gear
  front_axle_force:      {name: estimator/front_axle_force}
  rear_axle_force:       {name: estimator/rear_axle_force}
  estimator_slip_angles: {name: estimator/slip_angles}
  cornering_stiffness:   {name: estimator/cornering_stiffness}
  predicted_path:        {name: controller/predicted_path}
  diagnostics:           {name: controller/diagnostics}
  rollouts:              {name: controller/rollouts}
  track:                 {name: controller/track, durability: transient_local, depth: 1}
  controller_status:     {name: controller/status, durability: transient_local, depth: 1}  # latched "ready" report
  front_axle_wrench:     {name: ground_truth/front_axle_wrench}   # ground truth: evaluation only, optional
  rear_axle_wrench:      {name: ground_truth/rear_axle_wrench}
  slip_angles:           {name: ground_truth/slip_angles}
  wheels:                {name: ground_truth/wheels}
  vehicle_status:        {name: ground_truth/vehicle_status}
frames:
  map: map                # odometry header.frame_id, the predicted path and the track markers
  base_link: base_link    # odometry child_frame_id; header.frame_id of every command (steering_cmd, pedal_cmd, v_des)
  front_axle: front_axle  # estimator/front_axle_force frame
  rear_axle: rear_axle    # estimator/rear_axle_force frame
external:
  speed_command: pedals      # pedals: pi_controller turns v_des into throttle/brake; v_des: your sim has a speed loop
  use_sim_time: true         # true: your simulator publishes /clock (up --duration counts its seconds); false: wall time only
  controller_trigger: timer  # timer: the controller's own 10 Hz clock, publishes on time even when a plan overruns;
                             # odom: answer each odometry message (a simulator's synchronous mode, speaking the lockstep
                             # protocol: msg_docs/driving_your_own_simulator.md)
  reset_service: ""          # std_srvs/Trigger service called between collected episodes ("" = drive on)
  vehicle: ""                # vehicle YAML (chassis + steering blocks) for the DPM and the controller; "" = config/vehicle.yaml
