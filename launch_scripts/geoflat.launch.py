"""ROS 2 launch file: robot_state_publisher with a URDF, and the geoflat node solving it.

    ros2 launch launch_scripts/geoflat.launch.py \
        urdf:=robots/planar_aerial_manipulator.urdf problem:=robots/planar_aerial_manipulator.yaml \
        geoflat:=/path/to/geoflat/target/release/geoflat

robot_state_publisher publishes /robot_description (reliable, transient_local); geoflat subscribes
to it, solves in the background and serves ~/to_flat_output and ~/lift_trajectory (node name
`geoflat`, so /geoflat/...). geoflat is a standalone binary (no ROS install needed to build it), so
it is started as a process, with the usual --ros-args.
"""
import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    urdf_path = LaunchConfiguration("urdf").perform(context)
    with open(urdf_path) as f:
        urdf = f.read()
    geoflat = LaunchConfiguration("geoflat").perform(context)
    problem = os.path.abspath(LaunchConfiguration("problem").perform(context))
    elements = LaunchConfiguration("elements").perform(context)
    node_name = LaunchConfiguration("node_name").perform(context)
    cmd = [geoflat, "node", "--ros-args", "-r", f"__node:={node_name}",
           "-p", f"problem_file:={problem}", "-p", f"world_frame:={LaunchConfiguration('world_frame').perform(context)}"]
    if elements:
        cmd += ["-p", f"elements:={elements}"]
    return [
        Node(package="robot_state_publisher", executable="robot_state_publisher",
             parameters=[{"robot_description": urdf}], output="screen"),
        ExecuteProcess(cmd=cmd, output="screen",
                       additional_env={"RUST_LOG": os.environ.get("RUST_LOG", "warn,rustdds=error")}),
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("urdf", description="robot URDF file"),
        DeclareLaunchArgument("problem", description="geoflat problem file (YAML)"),
        DeclareLaunchArgument("geoflat", default_value="geoflat", description="path to the geoflat binary"),
        DeclareLaunchArgument("elements", default_value="", description="finite elements (default: the problem file's)"),
        DeclareLaunchArgument("node_name", default_value="geoflat"),
        DeclareLaunchArgument("world_frame", default_value="world"),
        OpaqueFunction(function=_nodes),
    ])
