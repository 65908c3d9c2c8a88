"""Start the model node with the rig's parameter file, and RViz with the model's view if asked.

    ros2 launch ctr_model model.launch.py
    ros2 launch ctr_model model.launch.py params_file:=/path/to/my_rig.yaml model:=rigid log_level:=debug
    ros2 launch ctr_model model.launch.py rviz:=true
    ros2 launch ctr_model model.launch.py params_file:=$SHARE/config/three_tubes.yaml   # three tubes

Starts ``model_node`` (node name ``ctr_model``) of package ``ctr_model`` with
``share/ctr_model/config/rig.yaml`` (the repository's ``config/rig.yaml``, installed by
setup.py). ``model`` and ``log_level`` are optional overrides. ``rviz:=true`` (default
``false``) also starts ``rviz2`` with ``share/ctr_model/rviz/ctr_model.rviz``: the tube
bodies, the centerline and the frames in ``ctr_base``. Any tube count: a two-tube file or an
N-tube one (``tubes.names``, e.g. the installed ``config/three_tubes.yaml``) takes the same
launch and RViz files (the markers carry one body per tube); ``$SHARE`` above is
``$(ros2 pkg prefix ctr_model)/share/ctr_model``.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'ctr_model'
EXECUTABLE = 'model_node'
NODE_NAME = 'ctr_model'
CONFIG_FILE = os.path.join('config', 'rig.yaml')
RVIZ_PACKAGE = 'rviz2'
RVIZ_EXECUTABLE = 'rviz2'
RVIZ_FILE = os.path.join('rviz', 'ctr_model.rviz')


def generate_launch_description():
    share = get_package_share_directory(PACKAGE)
    params_file = LaunchConfiguration('params_file')
    model = LaunchConfiguration('model')
    log_level = LaunchConfiguration('log_level')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=os.path.join(share, CONFIG_FILE),
                              description='ROS 2 parameter file with the tube set and limits'),
        DeclareLaunchArgument('model', default_value='torsion',
                              description='mechanics model: torsion, rigid or in_plane'),
        DeclareLaunchArgument('log_level', default_value='info',
                              description='logging level of the node'),
        DeclareLaunchArgument('rviz', default_value='false', choices=['true', 'false'],
                              description='also start rviz2 with the model view '
                                          '(share/ctr_model/rviz/ctr_model.rviz)'),
        Node(
            package=PACKAGE,
            executable=EXECUTABLE,
            name=NODE_NAME,
            output='screen',
            emulate_tty=True,
            parameters=[params_file, {'model': model}],
            arguments=['--ros-args', '--log-level', log_level],
        ),
        Node(
            package=RVIZ_PACKAGE,
            executable=RVIZ_EXECUTABLE,
            name='rviz2',
            output='screen',
            arguments=['-d', os.path.join(share, RVIZ_FILE)],
            condition=IfCondition(LaunchConfiguration('rviz')),
        ),
    ])
