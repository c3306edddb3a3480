"""The Evans et al. 2010 stage rig: simulator (stage rig), XY-stage controller, MI controller.

ros2 launch xy_stage stage_rig.launch.py
ros2 launch xy_stage stage_rig.launch.py command_latency:=0.0 threshold:=0.08 real_time_factor:=2.0
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    args = [
        DeclareLaunchArgument(
            'real_time_factor',
            default_value='1.0',
            description='simulated s per wall-clock s (<= 0: as fast as possible)',
        ),
        DeclareLaunchArgument(
            'command_latency', default_value='0.3', description='[s] stage controller latency from command to effect'
        ),
        DeclareLaunchArgument(
            'threshold',
            default_value='0.05',
            description='[V] minimal-impingement threshold on the deflection magnitude',
        ),
    ]
    sim = Node(
        package='whisker_sim',
        executable='sim',
        name='sim',
        output='screen',
        parameters=[
            {
                'rig': 'stage',
                'real_time_factor': ParameterValue(LaunchConfiguration('real_time_factor'), value_type=float),
            }
        ],
    )
    stage = Node(
        package='xy_stage',
        executable='xy_stage',
        name='xy_stage',
        output='screen',
        parameters=[
            {
                'use_sim_time': True,
                'command_latency': ParameterValue(LaunchConfiguration('command_latency'), value_type=float),
            }
        ],
    )
    mi = Node(
        package='xy_stage',
        executable='mi_controller',
        name='mi_controller',
        output='screen',
        parameters=[
            {
                'use_sim_time': True,
                'threshold': ParameterValue(LaunchConfiguration('threshold'), value_type=float),
            }
        ],
    )
    return LaunchDescription([*args, sim, stage, mi])
