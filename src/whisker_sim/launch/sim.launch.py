"""Launch the simulator and the whisk pattern generator with the package's defaults.

    ros2 launch whisker_sim sim.launch.py
    ros2 launch whisker_sim sim.launch.py rig:=stage real_time_factor:=0 params_file:=my.yaml

``params_file`` (default: whisker_sim/config/defaults.yaml) is passed to both nodes; the
launch arguments below override single values on top of it.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    defaults = os.path.join(get_package_share_directory('whisker_sim'), 'config', 'defaults.yaml')
    params_file = LaunchConfiguration('params_file')
    args = [
        DeclareLaunchArgument(
            'params_file', default_value=defaults, description='parameters file for sim and whisk_generator'
        ),
        DeclareLaunchArgument('rig', default_value='g1', description="'g1' or 'stage'"),
        DeclareLaunchArgument('object', default_value='', description="object name; '' = the rig's default"),
        DeclareLaunchArgument(
            'real_time_factor', default_value='1.0', description='simulated s per wall s; <= 0 = as fast as possible'
        ),
        DeclareLaunchArgument('whisk', default_value='true', description='start the whisk generator'),
        DeclareLaunchArgument(
            'whisk_mode', default_value='open_loop', description="'open_loop' or 'contact_modulated'"
        ),
    ]
    sim = Node(
        package='whisker_sim',
        executable='sim',
        name='sim',
        output='screen',
        parameters=[
            params_file,
            {
                'rig': LaunchConfiguration('rig'),
                'object': LaunchConfiguration('object'),
                'real_time_factor': ParameterValue(LaunchConfiguration('real_time_factor'), value_type=float),
                'use_sim_time': False,
            },
        ],
    )
    whisk_generator = Node(
        package='whisker_sim',
        executable='whisk_generator',
        name='whisk_generator',
        output='screen',
        parameters=[params_file, {'mode': LaunchConfiguration('whisk_mode'), 'use_sim_time': True}],
        condition=IfCondition(LaunchConfiguration('whisk')),
    )
    return LaunchDescription([*args, sim, whisk_generator])
