"""Foxglove layouts of the whisker stack, written as the JSON files the Foxglove app imports.

    python -m whisker_bringup.viewer_layouts           # (re)write src/whisker_bringup/config/foxglove/
    python -m whisker_bringup.viewer_layouts --check   # exit 1 if a committed file differs

The files are generated here, so the channel names and paths they use stay those the
``viewer_bridge`` serves and the bags hold (a unit test compares the committed files with
this module). Three layouts, in Foxglove's layout file format (``configById`` + ``layout``):

* ``live_demo.json``: the G1 demo through the bridge (``make view``): 3D scene
  (``/viewer/scene``), Hall x and y of the four whiskers (``/viewer/hall``), the posterior over
  the percept classes and the percepts;
* ``live_stage.json``: the stage rig (``launcher stage --viewer``): scene, Hall output of the
  whisker with its envelope, stage position, the pole's radial distance, contacts and contact
  percepts;
* ``bag.json``: a recorded bag opened directly (the project's MCAP bags carry their message
  definitions): Hall output from ``/whiskers/deflection`` (the first sample of each message),
  arm pose, posterior and percepts, and ``/whiskers/markers`` in 3D when the bag recorded them.

ROS-free (no import of rclpy or the SDK).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

G1_WHISKERS = ('r0w0', 'r0w1', 'r0w2', 'r0w3')
STAGE_WHISKER = 'w0'
SCENE = '/viewer/scene'
HALL = '/viewer/hall'


def three_d(
    topics: dict[str, dict[str, Any]],
    *,
    target: tuple[float, float, float],
    distance: float,
    phi: float = 55.0,
    theta: float = 40.0,
) -> dict[str, Any]:
    """A 3D panel in the ``world`` frame looking at ``target`` [m] from ``distance`` [m]."""
    return {
        'cameraState': {
            'perspective': True,
            'distance': distance,
            'phi': phi,
            'thetaOffset': theta,
            'targetOffset': list(target),
            'target': [0, 0, 0],
            'targetOrientation': [0, 0, 0, 1],
            'fovy': 45,
            'near': 0.001,
            'far': 50,
        },
        'followMode': 'follow-none',
        'followTf': 'world',
        'scene': {'enableStats': False, 'transforms': {'visible': False}},
        'transforms': {},
        'topics': {topic: {'visible': True, **settings} for topic, settings in topics.items()},
        'layers': {
            'grid': {
                'visible': True,
                'frameLocked': True,
                'label': 'Grid (1 cm)',
                'instanceId': 'grid',
                'layerId': 'foxglove.Grid',
                'frameId': 'world',
                'size': 0.4,
                'divisions': 40,
                'lineWidth': 1,
                'color': '#248eff40',
                'position': [0, 0, 0],
                'rotation': [0, 0, 0],
                'order': 1,
            }
        },
        'publish': {
            'type': 'point',
            'poseTopic': '/move_base_simple/goal',
            'pointTopic': '/clicked_point',
            'poseEstimateTopic': '/initialpose',
            'poseEstimateXDeviation': 0.5,
            'poseEstimateYDeviation': 0.5,
            'poseEstimateThetaDeviation': 0.26179939,
        },
        'imageMode': {},
    }


def plot(
    title: str, series: list[tuple[str, str]], *, x_axis: str = 'timestamp', window_s: float | None = 10.0
) -> dict[str, Any]:
    """A Plot panel of ``(message path, label)`` series against log time (the simulation time)
    or, with ``x_axis='index'``, the newest message's array against its index."""
    config: dict[str, Any] = {
        'title': title,
        'paths': [
            {'value': path, 'label': label, 'enabled': True, 'timestampMethod': 'receiveTime'} for path, label in series
        ],
        'showXAxisLabels': True,
        'showYAxisLabels': True,
        'showLegend': True,
        'legendDisplay': 'floating',
        'showPlotValuesInLegend': False,
        'isSynced': True,
        'xAxisVal': x_axis,
        'sidebarDimension': 240,
    }
    if window_s is not None and x_axis == 'timestamp':
        config['followingViewWidth'] = window_s
    return config


def raw(topic_path: str) -> dict[str, Any]:
    """A Raw Messages panel of the newest message on ``topic_path``."""
    return {
        'topicPath': topic_path,
        'diffTopicPath': '',
        'diffMethod': 'custom',
        'diffEnabled': False,
        'showFullMessageForDiff': False,
        'expansion': 'all',
    }


def split(direction: str, first: Any, second: Any, percent: float = 50.0) -> dict[str, Any]:
    return {'direction': direction, 'first': first, 'second': second, 'splitPercentage': percent}


def layout_file(panels: dict[str, dict[str, Any]], tree: Any) -> dict[str, Any]:
    """A Foxglove layout file: every panel's configuration by id, and the panel tree."""

    def ids(node: Any) -> set[str]:
        return {node} if isinstance(node, str) else ids(node['first']) | ids(node['second'])

    if ids(tree) != set(panels):
        raise ValueError(f'layout tree {sorted(ids(tree))} and panels {sorted(panels)} differ')
    return {
        'configById': panels,
        'globalVariables': {},
        'userNodes': {},
        'playbackConfig': {'speed': 1.0},
        'layout': tree,
    }


def posterior_plot() -> dict[str, Any]:
    """The posterior over the percept classes against the class index (the live demo and the bag
    layout both show it, from the same topic)."""
    return plot(
        'Posterior over percept classes (class index)',
        [('/perception/posterior.probabilities', 'posterior')],
        x_axis='index',
    )


def g1_tree(upper: str, lower: str, *, scene_percent: float) -> dict[str, Any]:
    """The panel tree of the G1 layouts: the 3D scene left (``scene_percent`` of the width); right,
    Hall x over Hall y above the ``upper`` over ``lower`` plots beside the raw percepts.

    One arrangement for the live demo and the recorded bag, so the two look alike.
    """
    return split(
        'row',
        '3D!scene',
        split(
            'column',
            split('column', 'Plot!hall_x', 'Plot!hall_y'),
            split('row', split('column', upper, lower), 'RawMessages!percept', 60.0),
            55.0,
        ),
        scene_percent,
    )


def live_demo() -> dict[str, Any]:
    panels = {
        '3D!scene': three_d({SCENE: {}}, target=(-0.11, 0.0, 0.1), distance=0.45),
        'Plot!hall_x': plot('Hall x [V] (block mean)', [(f'{HALL}.whiskers.{w}.x', f'{w} x') for w in G1_WHISKERS]),
        'Plot!hall_y': plot('Hall y [V] (block mean)', [(f'{HALL}.whiskers.{w}.y', f'{w} y') for w in G1_WHISKERS]),
        'Plot!posterior': posterior_plot(),
        'Plot!percept': plot(
            'Percepts',
            [
                ('/perception/percept.position_mean', 'position [m]'),
                ('/perception/percept.shape_probability', 'shape probability'),
            ],
            window_s=60.0,
        ),
        'RawMessages!percept': raw('/perception/percept'),
    }
    tree = g1_tree('Plot!posterior', 'Plot!percept', scene_percent=55.0)
    return layout_file(panels, tree)


def live_stage() -> dict[str, Any]:
    w = STAGE_WHISKER
    panels = {
        '3D!scene': three_d({SCENE: {}}, target=(-0.02, 0.1, 0.06), distance=0.35, phi=40.0, theta=-30.0),
        'Plot!hall': plot(
            f'Hall {w} [V]: block mean and envelope',
            [
                (f'{HALL}.whiskers.{w}.x', 'x'),
                (f'{HALL}.whiskers.{w}.x_min', 'x min'),
                (f'{HALL}.whiskers.{w}.x_max', 'x max'),
                (f'{HALL}.whiskers.{w}.y', 'y'),
                (f'{HALL}.whiskers.{w}.y_min', 'y min'),
                (f'{HALL}.whiskers.{w}.y_max', 'y max'),
            ],
        ),
        'Plot!stage': plot(
            'Stage and pole [m]',
            [
                ('/xy_stage/state.x', 'stage x'),
                ('/xy_stage/state.y', 'stage y'),
                ('/sim/ground_truth.pole_radial_distance', 'radial distance'),
            ],
            window_s=30.0,
        ),
        'Plot!contact': plot(
            'Contacts (mi/contact) [V]',
            [('/mi/contact.magnitude', 'onset magnitude'), ('/mi/contact.peak_magnitude', 'peak')],
            window_s=30.0,
        ),
        'RawMessages!contact_percept': raw('/perception/contact_percept'),
    }
    tree = split(
        'row',
        '3D!scene',
        split(
            'column',
            'Plot!hall',
            split('column', 'Plot!stage', split('row', 'Plot!contact', 'RawMessages!contact_percept')),
            45.0,
        ),
        50.0,
    )
    return layout_file(panels, tree)


def bag() -> dict[str, Any]:
    # WhiskerDeflection arrays are sample-major: hall_x[w] is whisker w's first sample of a message.
    panels = {
        '3D!scene': three_d({'/whiskers/markers': {}}, target=(-0.11, 0.0, 0.1), distance=0.45),
        'Plot!hall_x': plot(
            'Hall x [V] (first sample of each message)',
            [(f'/whiskers/deflection.hall_x[{i}]', f'{w} x') for i, w in enumerate(G1_WHISKERS)],
        ),
        'Plot!hall_y': plot(
            'Hall y [V] (first sample of each message)',
            [(f'/whiskers/deflection.hall_y[{i}]', f'{w} y') for i, w in enumerate(G1_WHISKERS)],
        ),
        'Plot!head': plot(
            'Head position [m]', [('/arm/pose.pose.position.x', 'x'), ('/arm/pose.pose.position.z', 'z')], window_s=None
        ),
        'Plot!posterior': posterior_plot(),
        'RawMessages!percept': raw('/perception/percept'),
    }
    tree = g1_tree('Plot!head', 'Plot!posterior', scene_percent=45.0)
    return layout_file(panels, tree)


LAYOUTS = {'live_demo': live_demo, 'live_stage': live_stage, 'bag': bag}


def layout_text(name: str) -> str:
    """The file content of layout ``name`` (stable: sorted keys, two-space indent, final newline)."""
    return json.dumps(LAYOUTS[name](), indent=2, sort_keys=True) + '\n'


def source_directory() -> Path:
    """``config/foxglove`` of this package's source tree."""
    return Path(__file__).resolve().parents[1] / 'config' / 'foxglove'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        'directory',
        nargs='?',
        type=Path,
        default=None,
        help="where to write the files (default: the package's config/foxglove)",
    )
    parser.add_argument('--check', action='store_true', help='compare instead of writing; exit 1 on a difference')
    args = parser.parse_args(argv)
    directory = args.directory or source_directory()
    stale = []
    for name in LAYOUTS:
        path = directory / f'{name}.json'
        text = layout_text(name)
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
            continue
        directory.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f'wrote {path}')
    if stale:
        print('out of date (run python -m whisker_bringup.viewer_layouts): ' + ', '.join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
