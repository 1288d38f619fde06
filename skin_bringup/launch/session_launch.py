"""Launch every node the session command starts for an experiment file (a ROS 2 Jazzy install)."""

# The node list is skin_bringup.session.plan, the one the session command starts: this file only
# hands it to launch_ros. Learning and tracking are then driven by you (the services and actions
# in the README) or by `ros2 run skin_bringup session`, which also sequences them and reports.
# `launch` is not installed where the stack is tested: test_session_launch.py checks this file
# against plan() with stand-ins for launch and launch_ros.

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from skin_bringup.session import default_experiment, plan, session_folder
from skin_bringup.session_config import load_session


def _nodes(context):
    experiment = LaunchConfiguration('experiment').perform(context) or str(default_experiment())
    overrides = LaunchConfiguration('overrides').perform(context).split()
    config = load_session(experiment, overrides)
    bag = None
    if config.record:
        given = LaunchConfiguration('bag').perform(context)
        bag = Path(given) if given else session_folder(config.output, config.name) / 'bag'
    return [Node(package=launch.package, executable=launch.executable,
                 name=launch.node_name or None, namespace=launch.namespace, output='screen',
                 parameters=[dict(launch.parameters)], arguments=list(launch.arguments))
            for _, launch in plan(config, bag)]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('experiment', default_value='',
                              description='experiment YAML; empty = the packaged demo.yaml'),
        DeclareLaunchArgument('overrides', default_value='',
                              description='space-separated session overrides, e.g. '
                              '"driver.seed=3 backend=serial driver.port=/dev/ttyACM0"'),
        DeclareLaunchArgument('bag', default_value='',
                              description='bag directory (record: true); empty = a new '
                              'session folder under the session output'),
        OpaqueFunction(function=_nodes),
    ])
