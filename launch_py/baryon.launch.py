"""ROS 2 launch file: start the baryon node on a scene with parameter overrides.

    ros2 launch launch_py/baryon.launch.py scene:=config/sb_galaxy.toml \
        overrides:="gravity.opening_angle=0.5 live.publish_every=2" namespace:=/lab

The node speaks rmw_zenoh: run ROS 2 tools with RMW_IMPLEMENTATION=rmw_zenoh_cpp
and a Zenoh config that connects to tcp/127.0.0.1:7447 (baryon's default peer
endpoint), or start `zenohd` and set live.zenoh_mode="client".
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration


def _node(context):
    scene = LaunchConfiguration("scene").perform(context)
    overrides = LaunchConfiguration("overrides").perform(context).split()
    binary = LaunchConfiguration("baryon").perform(context)
    cmd = [binary, "run", scene, "--quiet"]
    for o in overrides:
        cmd += ["--set", o]
    ns = LaunchConfiguration("namespace").perform(context)
    if ns not in ("", "/"):
        cmd += ["--ros-args", "-r", f"__ns:={ns}"]
    return [ExecuteProcess(cmd=cmd, output="screen", name="baryon")]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scene", default_value="config/sb_galaxy.toml",
                              description="scene file to run"),
        DeclareLaunchArgument("overrides", default_value="",
                              description="space-separated key=value scene overrides"),
        DeclareLaunchArgument("namespace", default_value="/",
                              description="ROS namespace of the node and its topics"),
        DeclareLaunchArgument("baryon", default_value="baryon",
                              description="path of the baryon executable"),
        OpaqueFunction(function=_node),
    ])
