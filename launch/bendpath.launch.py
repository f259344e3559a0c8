"""Start ``perceive`` and ``advise`` with the parameter files in ``config/``.

Usage: ``ros2 launch bendpath_ros bendpath.launch.py namespace:=robot1 image:=/camera/image_raw``
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    """Describe the two nodes, their parameter files and the image remapping."""
    config = os.path.join(get_package_share_directory('bendpath_ros'), 'config')
    namespace = LaunchConfiguration('namespace')
    image = LaunchConfiguration('image')
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of both nodes'),
        DeclareLaunchArgument('image', default_value='image', description='camera image topic'),
        Node(package='bendpath_ros', executable='perceive', name='perceive',
             namespace=namespace, output='screen',
             parameters=[os.path.join(config, 'perceive.yaml')],
             remappings=[('image', image)]),
        Node(package='bendpath_ros', executable='advise', name='advise',
             namespace=namespace, output='screen',
             parameters=[os.path.join(config, 'advise.yaml')]),
    ])
