"""rclpy shells around the ROS-free core: one node per module, each with ``main(args=None)``.

* :mod:`dpm_ros.nodes.vehicle_simulator` – the simulator and clock source (realtime or lockstep).
* :mod:`dpm_ros.nodes.pi_controller` – desired speed -> throttle / brake.
* :mod:`dpm_ros.nodes.profile_driver` – a scripted steering / desired-speed profile.
* :mod:`dpm_ros.nodes.topics` – the topic contract's default names, frames and QoS (from ``dpm_ros.interface``).
* :mod:`dpm_ros.nodes.node_interface` – a node's ``interface`` file: its topics, QoS and frames by role.
* :mod:`dpm_ros.nodes.messages` – message builders and parsers (odometry, commands, actuators, ground truth).
* :mod:`dpm_ros.nodes.params` – the parameter framework: ``ParamSpec``, ``NodeParams``.
* :mod:`dpm_ros.nodes.lifecycle` – ``run_node``: start, start failures, spin, stop, exit status.
* :mod:`dpm_ros.nodes.stamp_shell` – the stamp protocol (``dpm_ros.stamps``) on a node: clock, logs, counts.
* :mod:`dpm_ros.nodes.errors` – ``CommandError``, ``ParameterError``, ``NodeConfigError``.

The topic contract is documented in ``msg_docs/``.  Importing this package does not import rclpy.
"""
