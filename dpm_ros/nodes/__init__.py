"""rclpy shells around the ROS-free core: one node per module, each with ``main(args=None)``.

* :mod:`dpm_ros.nodes.vehicle_simulator` – the simulator and clock source (realtime or lockstep).
* :mod:`dpm_ros.nodes.pi_controller` – desired speed -> throttle / brake.
* :mod:`dpm_ros.nodes.profile_driver` – a scripted steering / desired-speed profile.
* :mod:`dpm_ros.nodes.common` – topic names, QoS, message conversion, parameters, ``run_node``.

The topic contract is documented in ``msg_docs/``.  Importing this package does not import rclpy.
"""
