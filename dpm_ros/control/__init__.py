"""Controllers without ROS: the PI low-level speed controller (SMPPI arrives with issue [D])."""

from dpm_ros.control.pi import PIGains, PISpeedController, load_pi_gains

__all__ = ["PIGains", "PISpeedController", "load_pi_gains"]
