"""Build a ``ros2 launch`` description from a graph of ``config/graphs.yaml``.

The launch files in ``launch/`` are one line each on top of this, so a full ROS 2 install
(``ros2 launch whisker_bringup demo.launch.py``) and the pip-based launcher start exactly the
same nodes with exactly the same parameters files.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from whisker_bringup.graph import VIEWER_NODE, GraphSpec, load_graph, with_viewer
from whisker_common.package_files import load_defaults


@dataclass(frozen=True)
class ParameterArgument:
    """A launch argument that sets one parameter of one node of the graph (``rows:=6`` ->
    ``sim.rows``, as ``launcher <graph> --set sim.rows=6``), applied after the parameters files."""

    name: str
    node: str
    parameter: str
    value_type: type
    description: str


def argument_default(graph: GraphSpec, argument: ParameterArgument) -> Any:
    """The value the node gets without the argument: the graph's parameters file, else the package default."""
    graph_values = (graph.parameters.get(argument.node) or {}).get('ros__parameters') or {}
    if argument.parameter in graph_values:
        return graph_values[argument.parameter]
    spec = next((n for n in graph.nodes if n.name == argument.node), None)
    if spec is None:
        raise ValueError(f'graph {graph.name!r} has no node {argument.node!r} (launch argument {argument.name!r})')
    return load_defaults(spec.package, spec.executable)[argument.parameter]


def generate_graph_launch_description(graph_name: str, arguments: Sequence[ParameterArgument] = ()):
    """A LaunchDescription starting every node of ``graph_name`` with the graph's parameters file.

    Launch arguments: ``params_file`` (an extra parameters file applied after the graph's),
    ``namespace`` (pushed onto every node; topic names are relative, so the graph moves with it),
    ``viewer`` (``true``: also the Foxglove viewer bridge, ws://127.0.0.1:8765, as
    ``launcher <graph> --viewer``) and one per :class:`ParameterArgument` of ``arguments``
    (default: the value the node gets without it; it wins over both parameters files).
    """
    # Where ROS 2 launch is not installed, mypy resolves `launch` to this package's launch/ folder (mypy_path).
    from launch import LaunchDescription  # type: ignore[attr-defined]
    from launch.actions import DeclareLaunchArgument, GroupAction, Shutdown
    from launch.conditions import IfCondition
    from launch.substitutions import LaunchConfiguration, PythonExpression
    from launch_ros.actions import Node, PushRosNamespace
    from launch_ros.parameter_descriptions import ParameterValue

    graph = load_graph(graph_name)
    declared = []
    per_node: dict[str, dict[str, Any]] = {}
    for argument in arguments:
        default = argument_default(graph, argument)
        text = str(default).lower() if isinstance(default, bool) else str(default)
        declared.append(
            DeclareLaunchArgument(argument.name, default_value=text, description=f'{argument.description} ({text})')
        )
        per_node.setdefault(argument.node, {})[argument.parameter] = ParameterValue(
            LaunchConfiguration(argument.name), value_type=argument.value_type
        )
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
        set_here = [per_node[spec.name]] if spec.name in per_node else []
        for condition_, parameters in (
            (condition('==', is_viewer), [str(graph.params_file), *set_here]),
            (condition('!=', is_viewer), [str(graph.params_file), extra_params, *set_here]),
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
            *declared,
            GroupAction([PushRosNamespace(LaunchConfiguration('namespace')), *nodes]),
        ]
    )
