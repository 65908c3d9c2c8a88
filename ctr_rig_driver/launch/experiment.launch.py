"""Bring up the model node and the simulated rig driver together (ROS 2 Jazzy).

    ros2 launch ctr_rig_driver experiment.launch.py
    ros2 launch ctr_rig_driver experiment.launch.py config:=/path/rig.yaml \
        publish_rate:=500.0 rotation_rate:=20.0
    ros2 launch ctr_rig_driver experiment.launch.py rig:=false   # a real rig's driver runs elsewhere

then, in another terminal, run the protocol against them (the runner starts the recorder):

    experiment --no-bringup

It includes ctr_model's model.launch.py and this package's rig.launch.py with the same
parameter file (default share/ctr_model/config/rig.yaml); ``publish_rate`` and
``rotation_rate`` go to the rig driver. Any other plant parameter goes into the parameter
file (a ``/ctr_rig_driver:`` section).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.conditions import IfCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare


def _include(package, launch_file, arguments, condition=None):
    path = PathJoinSubstitution([FindPackageShare(package), 'launch', launch_file])
    return IncludeLaunchDescription(PythonLaunchDescriptionSource(path),
                                    launch_arguments=arguments.items(), condition=condition)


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
        _include('ctr_model', 'model.launch.py', {'params_file': config}),
        _include('ctr_rig_driver', 'rig.launch.py',
                 {'params_file': config, 'publish_rate': LaunchConfiguration('publish_rate'),
                  'rotation_rate': LaunchConfiguration('rotation_rate')},
                 condition=IfCondition(LaunchConfiguration('rig'))),
    ])
