"""Launch a skin stack: one driver for the device and an estimator and learner per segment."""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from skin_model.config import load_experiment
from skin_ros.declarations.driver_parameters import DriverParameters
from skin_ros.names import RobotNames
from skin_ros.parameter_spec import defaults


def _nodes(context):
    config = LaunchConfiguration('config').perform(context)
    backend = LaunchConfiguration('backend').perform(context)
    experiment = load_experiment(config)
    names = RobotNames(experiment.robot)
    nodes = [Node(
        package='skin_driver', executable='driver', name='driver',
        namespace=names.namespace, output='screen',
        parameters=[{'config': config, 'backend': backend,
                     'port': LaunchConfiguration('port').perform(context)}],
    )]
    for segment in experiment.segments:
        namespace = names.segment(segment.name).namespace
        for executable in ('estimator', 'learner'):
            nodes.append(Node(
                package='skin_estimation', executable=executable, name=executable,
                namespace=namespace, output='screen',
                parameters=[{'config': config, 'segment': segment.name}],
            ))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('config', default_value='',
                              description='experiment YAML; empty = the packaged default'),
        DeclareLaunchArgument('backend', default_value='sim',
                              description='driver backend: sim, serial or i2c'),
        DeclareLaunchArgument('port', default_value=defaults(DriverParameters).port,
                              description='serial port of the Arduino bridge (serial backend)'),
        OpaqueFunction(function=_nodes),
    ])
