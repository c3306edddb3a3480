"""Node graphs: which nodes a job runs and with which parameters file (ROS-free).

``config/graphs.yaml`` names each graph (``demo``, ``lepora2012``, ...), its parameters file
(standard ``<node>: {ros__parameters: ...}`` layout, in ``config/``) and its nodes. Both the
launch files (for a full ROS 2 install) and the pip-based launcher read this file, so the node
list and the parameters exist once.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from whisker_common.package_files import config_file

PACKAGE = 'whisker_bringup'


@dataclass(frozen=True)
class NodeSpec:
    """One node of a graph: what ``ros2 run <package> <executable>`` starts, under ``name``."""

    package: str
    executable: str
    name: str
    arguments: tuple[str, ...] = ()
    required: bool = False


@dataclass(frozen=True)
class GraphSpec:
    """A named graph: its nodes and the parameters file they all read."""

    name: str
    params_file: Path
    nodes: tuple[NodeSpec, ...]
    description: str = ''
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)


#: The Foxglove viewer bridge that ``launcher <graph> --viewer`` and ``viewer:=true`` add to a graph.
VIEWER_NODE = NodeSpec(package=PACKAGE, executable='viewer_bridge', name='viewer_bridge')


def with_viewer(graph: GraphSpec) -> GraphSpec:
    """``graph`` with the viewer bridge beside its nodes (unchanged if it has one already).

    The bridge reads the graph's parameters file like every other node; it needs nothing there
    (its defaults serve ws://127.0.0.1:8765), so any graph can be watched.
    """
    if any(n.name == VIEWER_NODE.name for n in graph.nodes):
        return graph
    return replace(graph, nodes=(*graph.nodes, VIEWER_NODE))


def graphs_file() -> Path:
    return config_file(PACKAGE, 'graphs.yaml')


def available_graphs() -> list[str]:
    with graphs_file().open() as stream:
        return sorted((yaml.safe_load(stream) or {}).keys())


def load_graph(name: str) -> GraphSpec:
    """Return the graph ``name`` of ``config/graphs.yaml`` (KeyError listing the known ones)."""
    path = graphs_file()
    with path.open() as stream:
        data = yaml.safe_load(stream) or {}
    if name not in data:
        raise KeyError(f'{path}: no graph {name!r}; known graphs: {", ".join(sorted(data))}')
    entry = data[name]
    params_file = config_file(PACKAGE, entry['params'])
    with params_file.open() as stream:
        parameters = yaml.safe_load(stream) or {}
    nodes = []
    for item in entry['nodes']:
        unknown = set(item) - {'package', 'executable', 'name', 'arguments', 'required'}
        if unknown:
            raise ValueError(f'{path}: graph {name!r}: unknown node keys {sorted(unknown)}')
        nodes.append(
            NodeSpec(
                package=item['package'],
                executable=item['executable'],
                name=item.get('name', item['executable']),
                arguments=tuple(item.get('arguments', ())),
                required=bool(item.get('required', False)),
            )
        )
    names = [n.name for n in nodes]
    if len(set(names)) != len(names):
        raise ValueError(f'{path}: graph {name!r} has duplicate node names: {names}')
    return GraphSpec(
        name=name,
        params_file=params_file,
        nodes=tuple(nodes),
        description=entry.get('description', ''),
        parameters=parameters,
    )
