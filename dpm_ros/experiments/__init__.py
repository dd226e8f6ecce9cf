"""Runs of the whole loop (simulator, low-level and high-level control), in-process or over ROS."""
