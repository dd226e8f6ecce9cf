"""dpm_ros: Deep Pacejka Model vehicle estimation and risk-aware SMPPI control as a ROS 2 node graph.

Core logic (``vehicle``, ``track``, ``control``) is plain Python/NumPy with no ROS import; the
``nodes`` package holds thin rclpy shells around it and ``cli`` the ``dpm-ros`` umbrella command.
"""

__version__ = "0.1.0"
