"""ros2 launch dpm_ros scripted_drive.launch.py [mode:=lockstep] [track:=flat_ground] [profile:=demo]

The [A] graph on a full ROS 2 install: vehicle_simulator, pi_controller and profile_driver with the
shipped parameter files (the same processes `dpm-ros demo` starts without ros2 launch).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("dpm_ros"), "config")
    mode = LaunchConfiguration("mode")
    track = LaunchConfiguration("track")
    profile = LaunchConfiguration("profile")
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value="lockstep", description="realtime | lockstep"),
        DeclareLaunchArgument("track", default_value="flat_ground", description="track name or YAML path"),
        DeclareLaunchArgument("profile", default_value="demo", description="profile name or YAML path"),
        Node(package="dpm_ros", executable="vehicle_simulator", name="vehicle_simulator", output="screen",
             parameters=[os.path.join(config, "vehicle_simulator.yaml"), {"mode": mode, "track": track}]),
        Node(package="dpm_ros", executable="pi_controller", name="pi_controller", output="screen",
             parameters=[os.path.join(config, "pi_controller.yaml")]),
        Node(package="dpm_ros", executable="profile_driver", name="profile_driver", output="screen",
             parameters=[os.path.join(config, "profile_driver.yaml"), {"profile": profile}]),
    ])
