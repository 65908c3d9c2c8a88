"""The simulated rig: ``ros2 launch ctr_rig_driver rig.launch.py``.

Starts the rig driver (node ``ctr_rig_driver``) with the rig's parameter file, installed by
ctr_model as share/ctr_model/config/rig.yaml. Arguments:

    params_file:=<path>     another parameter file (default: that rig.yaml; any tube count:
                            share/ctr_model/config/three_tubes.yaml, the joints the rig drives
                            in its /ctr_rig_driver: section as plant.joints)
    publish_rate:=<Hz>      joint states and disk readings per second (default 100.0)
    rotation_rate:=<rad/s>  speed of the simulated indexer, plant.rotation_rate (default 2.0)
    controller:=true        also start the twist controller (node ``twist_controller``) with
                            the same file, to close the loop on /ctr/twist_target
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')
    speed = {
        'publish_rate': ParameterValue(LaunchConfiguration('publish_rate'), value_type=float),
        'plant.rotation_rate': ParameterValue(LaunchConfiguration('rotation_rate'),
                                              value_type=float),
    }
    return LaunchDescription([
        DeclareLaunchArgument(
            'params_file',
            default_value=PathJoinSubstitution([FindPackageShare('ctr_model'), 'config', 'rig.yaml']),
            description='parameter file of the rig (tubes, plant.*)'),
        DeclareLaunchArgument('publish_rate', default_value='100.0',
                              description='rig driver: joint states / disk reading rate, Hz'),
        DeclareLaunchArgument('rotation_rate', default_value='2.0',
                              description='simulated indexer speed (plant.rotation_rate), rad/s'),
        DeclareLaunchArgument('controller', default_value='false',
                              description='also start the twist controller'),
        Node(package='ctr_rig_driver', executable='rig_driver', name='ctr_rig_driver',
             parameters=[params_file, speed], output='screen', emulate_tty=True),
        Node(package='ctr_rig_driver', executable='twist_controller', name='twist_controller',
             parameters=[params_file], output='screen', emulate_tty=True,
             condition=IfCondition(LaunchConfiguration('controller'))),
    ])
