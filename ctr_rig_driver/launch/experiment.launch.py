"""Bring up the model node and the simulated rig driver together (ROS 2 Jazzy).

    ros2 launch ctr_rig_driver experiment.launch.py
    ros2 launch ctr_rig_driver experiment.launch.py config:=/path/rig.yaml publish_rate:=500.0 rotation_rate:=20.0
    ros2 launch ctr_rig_driver experiment.launch.py rig:=false     # model only: a real rig's driver runs elsewhere

then, in another terminal, run the protocol against them (the runner starts the recorder):

    experiment --no-bringup

Both nodes read the rig's parameter file, by default share/ctr_model/config/rig.yaml.
``publish_rate`` (Hz) and ``rotation_rate`` (plant.rotation_rate, rad/s) are the rig
driver's speed settings (defaults: the driver's own, 100 Hz and 2 rad/s); any other plant
parameter goes into the parameter file (a ``/ctr_rig_driver:`` section).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    config = LaunchConfiguration('config')
    return LaunchDescription([
        DeclareLaunchArgument(
            'config',
            default_value=PathJoinSubstitution([FindPackageShare('ctr_model'), 'config', 'rig.yaml']),
            description='ROS 2 parameter file with the tubes (and node sections)'),
        DeclareLaunchArgument('rig', default_value='true',
                              description='start the simulated rig driver (false: a real rig)'),
        DeclareLaunchArgument('publish_rate', default_value='100.0',
                              description='rig driver: joint states / disk reading rate, Hz'),
        DeclareLaunchArgument('rotation_rate', default_value='2.0',
                              description='simulated indexer speed (plant.rotation_rate), rad/s'),
        Node(package='ctr_model', executable='model_node', name='ctr_model',
             parameters=[config], output='screen', emulate_tty=True),
        Node(package='ctr_rig_driver', executable='rig_driver', name='ctr_rig_driver',
             parameters=[config, {
                 'publish_rate': ParameterValue(LaunchConfiguration('publish_rate'),
                                                value_type=float),
                 'plant.rotation_rate': ParameterValue(LaunchConfiguration('rotation_rate'),
                                                       value_type=float),
             }],
             output='screen', emulate_tty=True, condition=IfCondition(LaunchConfiguration('rig'))),
    ])
