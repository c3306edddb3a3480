"""Build a ``ros2 launch`` description from a graph of ``config/graphs.yaml``.

The launch files in ``launch/`` are one line each on top of this, so a full ROS 2 install
(``ros2 launch whisker_bringup demo.launch.py``) and the pip-based launcher start exactly the
same nodes with exactly the same parameters files.
"""

from __future__ import annotations

from whisker_bringup.graph import VIEWER_NODE, load_graph, with_viewer


def generate_graph_launch_description(graph_name: str):
    """A LaunchDescription starting every node of ``graph_name`` with the graph's parameters file.

    Launch arguments: ``params_file`` (an extra parameters file applied after the graph's),
    ``namespace`` (pushed onto every node; topic names are relative, so the graph moves with it)
    and ``viewer`` (``true``: also the Foxglove viewer bridge, ws://127.0.0.1:8765, as
    ``launcher <graph> --viewer``).
    """
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, GroupAction, Shutdown
    from launch.conditions import IfCondition
    from launch.substitutions import LaunchConfiguration, PythonExpression
    from launch_ros.actions import Node, PushRosNamespace

    graph = load_graph(graph_name)
    extra_params = LaunchConfiguration('params_file')
    viewer = LaunchConfiguration('viewer')

    def condition(extra: str, spec_is_viewer: bool) -> IfCondition:
        test = ["'", extra_params, f"' {extra} ''"]
        if spec_is_viewer:
            test += [" and '", viewer, "'.lower() in ('true', '1')"]
        return IfCondition(PythonExpression(test))

    nodes = []
    for spec in with_viewer(graph).nodes:
        is_viewer = spec == VIEWER_NODE and VIEWER_NODE not in graph.nodes
        # One of each pair runs: with or without the user's extra parameters file.
        for condition_, parameters in (
            (condition('==', is_viewer), [str(graph.params_file)]),
            (condition('!=', is_viewer), [str(graph.params_file), extra_params]),
        ):
            nodes.append(
                Node(
                    package=spec.package,
                    executable=spec.executable,
                    name=spec.name,
                    arguments=list(spec.arguments),
                    parameters=parameters,
                    output='screen',
                    on_exit=Shutdown() if spec.required else None,
                    condition=condition_,
                )
            )
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'params_file', default_value='', description="extra parameters file applied after the graph's own"
            ),
            DeclareLaunchArgument('namespace', default_value='', description='namespace for every node'),
            DeclareLaunchArgument(
                'viewer',
                default_value='false',
                description='true: also the Foxglove viewer bridge (ws://127.0.0.1:8765)',
            ),
            GroupAction([PushRosNamespace(LaunchConfiguration('namespace')), *nodes]),
        ]
    )
