"""The simulated rig: ``ros2 launch ctr_rig_driver rig.launch.py``.

Starts the rig driver (node ``ctr_rig_driver``) with the rig's parameter file, installed by
ctr_model as share/ctr_model/config/rig.yaml. Arguments:

    params_file:=<path>     another parameter file (default: that rig.yaml)
    controller:=true        also start the twist controller (node ``twist_controller``) with
                            the same file, to close the loop on /ctr/twist_target
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    rig_yaml = os.path.join(get_package_share_directory('ctr_model'), 'config', 'rig.yaml')
    params_file = LaunchConfiguration('params_file')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=rig_yaml,
                              description='parameter file of the rig (tubes, plant.*)'),
        DeclareLaunchArgument('controller', default_value='false',
                              description='also start the twist controller'),
        Node(package='ctr_rig_driver', executable='rig_driver', name='ctr_rig_driver',
             parameters=[params_file], output='screen', emulate_tty=True),
        Node(package='ctr_rig_driver', executable='twist_controller', name='twist_controller',
             parameters=[params_file], output='screen', emulate_tty=True,
             condition=IfCondition(LaunchConfiguration('controller'))),
    ])
