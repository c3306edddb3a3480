"""The Evans et al. 2010 stage rig: simulator (stage rig), XY-stage controller, MI controller.

ros2 launch xy_stage stage_rig.launch.py
ros2 launch xy_stage stage_rig.launch.py command_latency:=0.0 threshold:=0.08 real_time_factor:=2.0
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def _controller_node(executable: str, argument: str) -> Node:
    """The xy_stage node ``executable`` (named after it) on simulated time, its parameter
    ``argument`` [float] set from the launch argument of the same name: the stage controller and
    the MI controller are started alike."""
    return Node(
        package='xy_stage',
        executable=executable,
        name=executable,
        output='screen',
        parameters=[
            {
                'use_sim_time': True,
                argument: ParameterValue(LaunchConfiguration(argument), value_type=float),
            }
        ],
    )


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
    stage = _controller_node('xy_stage', 'command_latency')
    mi = _controller_node('mi_controller', 'threshold')
    return LaunchDescription([*args, sim, stage, mi])
