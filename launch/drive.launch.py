"""ros2 launch dpm_ros drive.launch.py [controller:=dpmr|dpm|ffnn] [track:=circle] [mu:=0.5] [mode:=realtime]
                                       [record:=false] [bag:=runs/drive_bag]

The closed-loop graph on a full ROS 2 install: vehicle_simulator, pi_controller, dpm_estimator,
smppi_controller (and bag_recorder with record:=true), with the shipped parameter files — the same
processes and parameters `dpm-ros up` starts without ros2 launch.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("dpm_ros"), "config")
    controller = LaunchConfiguration("controller")
    track = LaunchConfiguration("track")
    model = PythonExpression(["'ffnn' if '", controller, "' == 'ffnn' else 'dpm'"])
    risk = PythonExpression(["'", controller, "' == 'dpmr'"])
    return LaunchDescription([
        DeclareLaunchArgument("controller", default_value="dpmr", description="dpmr | dpm | ffnn"),
        DeclareLaunchArgument("track", default_value="circle", description="track name or YAML path"),
        DeclareLaunchArgument("mu", default_value="0.5", description="road friction of the simulator"),
        DeclareLaunchArgument("mode", default_value="realtime", description="realtime | lockstep"),
        DeclareLaunchArgument("record", default_value="false", description="record a bag"),
        DeclareLaunchArgument("bag", default_value="drive_bag", description="bag directory (record:=true)"),
        Node(package="dpm_ros", executable="vehicle_simulator", name="vehicle_simulator", output="screen",
             parameters=[os.path.join(config, "vehicle_simulator.yaml"),
                         {"mode": LaunchConfiguration("mode"), "track": track, "mu": LaunchConfiguration("mu")}]),
        Node(package="dpm_ros", executable="pi_controller", name="pi_controller", output="screen",
             parameters=[os.path.join(config, "pi_controller.yaml")]),
        Node(package="dpm_ros", executable="dpm_estimator", name="dpm_estimator", output="screen",
             parameters=[os.path.join(config, "dpm_estimator.yaml")]),
        Node(package="dpm_ros", executable="smppi_controller", name="smppi_controller", output="screen",
             parameters=[os.path.join(config, "smppi_controller.yaml"),
                         {"model": model, "risk_aware": risk, "track": track}]),
        Node(package="dpm_ros", executable="bag_recorder", name="bag_recorder", output="screen",
             condition=IfCondition(LaunchConfiguration("record")),
             parameters=[os.path.join(config, "bag_recorder.yaml"), {"output": LaunchConfiguration("bag")}]),
    ])
