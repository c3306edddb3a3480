"""Start the decision and template_classifier nodes with use_sim_time.

ros2 launch whisker_perception perception.launch.py model_path:=model.npz template_path:=templates.npz
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def generate_launch_description() -> LaunchDescription:
    defaults = PathJoinSubstitution([FindPackageShare('whisker_perception'), 'config', 'defaults.yaml'])
    args = [
        DeclareLaunchArgument('model_path', default_value=''),
        DeclareLaunchArgument('template_path', default_value=''),
        DeclareLaunchArgument('paradigm', default_value='free_response'),
        DeclareLaunchArgument('threshold', default_value='0.9'),
    ]
    decision = Node(
        package='whisker_perception',
        executable='decision',
        name='decision',
        output='screen',
        parameters=[
            defaults,
            {
                'use_sim_time': True,
                'model_path': LaunchConfiguration('model_path'),
                'paradigm': LaunchConfiguration('paradigm'),
                'threshold': LaunchConfiguration('threshold'),
            },
        ],
    )
    classifier = Node(
        package='whisker_perception',
        executable='template_classifier',
        name='template_classifier',
        output='screen',
        parameters=[defaults, {'use_sim_time': True, 'template_path': LaunchConfiguration('template_path')}],
    )
    return LaunchDescription([*args, decision, classifier])
