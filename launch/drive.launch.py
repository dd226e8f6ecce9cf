"""ros2 launch dpm_ros drive.launch.py [controller:=dpmr|dpm|ffnn] [track:=circle] [mu:=0.5] [mode:=realtime]
                                       [record:=false] [bag:=drive_bag]
                                       [external:=false] [interface:=/abs/path/interface.yaml] [model:=/abs/path.pt]
                                       [respawn:=true] [respawn_delay:=1.0] [respawn_max_retries:=3]
                                       [namespace:=car1]

The closed-loop graph on a full ROS 2 install: vehicle_simulator, pi_controller, dpm_estimator,
smppi_controller (and bag_recorder with record:=true), with the shipped parameter files — the same
processes and parameters `dpm-ros up` starts without ros2 launch.  external:=true starts no
simulator: the stack drives yours over the topics, QoS and frames of `interface` (its `external`
block says sim or wall time, PI or v_des, timer or odom trigger; see config/interface.yaml).
Parameters come from dpm_ros.graph.stack, the same code `dpm-ros up` uses.  As under `dpm-ros up`,
pi_controller, dpm_estimator and smppi_controller are respawned when they die (respawn:=false: not),
after respawn_delay s, at most respawn_max_retries times; the simulator and the recorder are not.
namespace:=car1 puts every node under /car1 with its own clock /car1/clock (several cars on one
domain, as `dpm-ros up --namespace car1`; /diagnostics stays global, msg_docs/deploying.md).
"""

import os
import tempfile

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _graph(context):
    from dpm_ros.graph import stack

    config = os.path.join(get_package_share_directory("dpm_ros"), "config")
    arg = {k: LaunchConfiguration(k).perform(context) for k in
           ("controller", "track", "mu", "mode", "record", "bag", "external", "interface", "model", "namespace")}
    settings = stack.StackSettings(controller=arg["controller"], track=arg["track"], model=arg["model"],
                                   interface=arg["interface"], external=arg["external"].lower() == "true",
                                   mode=arg["mode"], namespace=arg["namespace"],
                                   record=arg["bag"] if arg["record"].lower() == "true" else "")
    iface = stack.interface_of(settings)
    stack.check_namespaced(settings, iface)
    # the car's namespace and its own clock (stack.placement: the same for `dpm-ros up --namespace`)
    at = stack.placement(settings)
    at = {"namespace": at["namespace"], "remappings": list(at["remaps"].items())} if at else {}
    scratch = tempfile.mkdtemp(prefix="dpm_ros_launch_") if settings.namespace else ""

    def params_file(name):
        """The shipped file; under a namespace a copy keyed /<ns>/<node> (rcl reads 'node:' as '/node')."""
        return str(stack.scoped_files(settings, [os.path.join(config, name)], scratch)[0])
    ctrl = stack.controller_node_params(settings, iface)
    # the nodes `dpm-ros up` respawns (graph.supervisor.RespawnPolicy), with launch_ros's own respawn
    again = {"respawn": LaunchConfiguration("respawn").perform(context).lower() == "true",
             "respawn_delay": float(LaunchConfiguration("respawn_delay").perform(context)),
             "respawn_max_retries": int(LaunchConfiguration("respawn_max_retries").perform(context))}
    nodes = []
    if not settings.external:
        sim = {"mode": arg["mode"], "track": settings.track, "mu": float(arg["mu"]),
               **stack.common_params(settings, iface)}
        nodes.append(Node(package="dpm_ros", executable="vehicle_simulator", name="vehicle_simulator",
                          output="screen", **at, parameters=[params_file("vehicle_simulator.yaml"), sim]))
    if stack.pi_needed(settings, iface):
        nodes.append(Node(package="dpm_ros", executable="pi_controller", name="pi_controller", output="screen", **again, **at,
                          parameters=[params_file("pi_controller.yaml"),
                                      stack.pi_node_params(settings, iface)]))
    if ctrl.get("risk_aware"):
        nodes.append(Node(package="dpm_ros", executable="dpm_estimator", name="dpm_estimator", output="screen", **again, **at,
                          parameters=[params_file("dpm_estimator.yaml"),
                                      stack.estimator_node_params(settings, iface)]))
    nodes.append(Node(package="dpm_ros", executable="smppi_controller", name="smppi_controller", output="screen", **again, **at,
                      parameters=[params_file("smppi_controller.yaml"), ctrl]))
    if settings.record:
        rec = {"output": settings.record, "topics": stack.recorded_topics(iface, settings.namespace)}
        if settings.external:
            rec["use_sim_time"] = iface.external.use_sim_time
        nodes.append(Node(package="dpm_ros", executable="bag_recorder", name="bag_recorder", output="screen", **at,
                          parameters=[params_file("bag_recorder.yaml"), rec]))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("controller", default_value="dpmr", description="dpmr | dpm | ffnn"),
        DeclareLaunchArgument("track", default_value="circle", description="track name or YAML path"),
        DeclareLaunchArgument("mu", default_value="0.5", description="road friction of our simulator"),
        DeclareLaunchArgument("mode", default_value="realtime", description="realtime | lockstep (our simulator)"),
        DeclareLaunchArgument("record", default_value="false", description="record a bag"),
        DeclareLaunchArgument("bag", default_value="drive_bag", description="bag directory (record:=true)"),
        DeclareLaunchArgument("external", default_value="false", description="true: drive your simulator, start none"),
        DeclareLaunchArgument("interface", default_value="", description="topic contract YAML ('' = defaults)"),
        DeclareLaunchArgument("model", default_value="", description="model file ('' = the shipped one)"),
        DeclareLaunchArgument("respawn", default_value="true", description="restart PI, estimator, controller when they die"),
        DeclareLaunchArgument("respawn_delay", default_value="1.0", description="[s] before a restart"),
        DeclareLaunchArgument("respawn_max_retries", default_value="3", description="restarts per node at most"),
        DeclareLaunchArgument("namespace", default_value="", description="ROS namespace of every node ('' = root)"),
        OpaqueFunction(function=_graph),
    ])
