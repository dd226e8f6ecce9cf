"""ros2 launch dpm_ros scripted_drive.launch.py [mode:=lockstep] [track:=flat_ground] [profile:=demo]
                                               [exit_when_done:=true]

The [A] graph on a full ROS 2 install: vehicle_simulator, pi_controller and profile_driver with the
shipped parameter files (the same processes `dpm-ros demo` starts without ros2 launch).
exit_when_done:=true (default): profile_driver exits once it has answered the profile's last
odometry, and its exit shuts the whole launch down (OnProcessExit -> Shutdown), so a scripted drive
ends with its profile instead of holding the last command forever; false keeps the graph running.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory("dpm_ros"), "config")
    mode = LaunchConfiguration("mode")
    track = LaunchConfiguration("track")
    profile = LaunchConfiguration("profile")
    exit_when_done = LaunchConfiguration("exit_when_done")
    driver = Node(package="dpm_ros", executable="profile_driver", name="profile_driver", output="screen",
                  parameters=[os.path.join(config, "profile_driver.yaml"),
                              {"profile": profile, "exit_when_done": exit_when_done}])
    return LaunchDescription([
        DeclareLaunchArgument("mode", default_value="lockstep", description="realtime | lockstep"),
        DeclareLaunchArgument("track", default_value="flat_ground", description="track name or YAML path"),
        DeclareLaunchArgument("profile", default_value="demo", description="profile name or YAML path"),
        DeclareLaunchArgument("exit_when_done", default_value="true",
                              description="true: end the launch when the profile is done"),
        Node(package="dpm_ros", executable="vehicle_simulator", name="vehicle_simulator", output="screen",
             parameters=[os.path.join(config, "vehicle_simulator.yaml"), {"mode": mode, "track": track}]),
        Node(package="dpm_ros", executable="pi_controller", name="pi_controller", output="screen",
             parameters=[os.path.join(config, "pi_controller.yaml")]),
        driver,
        RegisterEventHandler(
            OnProcessExit(target_action=driver,
                          on_exit=[EmitEvent(event=Shutdown(reason="profile_driver finished its profile"))]),
            condition=IfCondition(exit_when_done)),
    ])
