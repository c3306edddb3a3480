"""Offered QoS profiles as rosbag2 (metadata version 9) stores them, without ROS.

rosbag2 keeps, for every recorded topic, the QoS profiles its publishers offered. In a
version 9 ``metadata.yaml`` they are a YAML list of mappings whose policies are the rmw
policy names (``keep_last``, ``reliable``, ``volatile``, ``automatic``, ...) and whose
durations are ``{sec, nsec}``; in an MCAP channel's ``offered_qos_profiles`` metadata entry
the same list is stored as YAML text (yaml-cpp block style, no trailing newline). Version 8
and older bags stored the policies as the rmw enum integers; :func:`qos_from_rosbag2` reads
both.

Profiles are plain dicts here (the exact rosbag2 mapping), so this module needs no rclpy;
:mod:`whisker_bringup.bag.rosqos` converts to and from ``rclpy.qos.QoSProfile``.
"""

from __future__ import annotations

from typing import Any

import yaml

# rmw enum values (rmw/types.h) and their names (rmw/qos_string_conversions.c).
HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown', 4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown', 4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'}

POLICIES = {
    'history': HISTORY,
    'reliability': RELIABILITY,
    'durability': DURABILITY,
    'liveliness': LIVELINESS,
}
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')

#: RMW_DURATION_INFINITE (2**63 - 1 ns) as rmw_time_t, which is what rosbag2 writes for "no limit".
INFINITE_NS = 2**63 - 1
#: Infinity as Foxy-era recorders wrote it; read back as INFINITE_NS (rosbag2 does the same).
_LEGACY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF), (9223372036, 854775807)}


def duration_to_rosbag2(nanoseconds: int) -> dict[str, int]:
    """Split nanoseconds into rosbag2's ``{sec, nsec}`` (infinite stays 9223372036 s 854775807 ns)."""
    if nanoseconds < 0:
        raise ValueError(f'QoS duration must not be negative, got {nanoseconds} ns')
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def duration_from_rosbag2(value: dict[str, int]) -> int:
    """Inverse of :func:`duration_to_rosbag2`; legacy infinity encodings map to INFINITE_NS."""
    sec, nsec = int(value['sec']), int(value['nsec'])
    if (sec, nsec) in _LEGACY_INFINITE or sec * 1_000_000_000 + nsec >= INFINITE_NS:
        return INFINITE_NS
    return sec * 1_000_000_000 + nsec


def make_qos(
    *,
    history: str = 'keep_last',
    depth: int = 10,
    reliability: str = 'reliable',
    durability: str = 'volatile',
    deadline_ns: int = INFINITE_NS,
    lifespan_ns: int = INFINITE_NS,
    liveliness: str = 'automatic',
    liveliness_lease_duration_ns: int = INFINITE_NS,
    avoid_ros_namespace_conventions: bool = False,
) -> dict[str, Any]:
    """Return one profile as the rosbag2 v9 mapping, keys in rosbag2's order; names are checked."""
    for key, value in (
        ('history', history),
        ('reliability', reliability),
        ('durability', durability),
        ('liveliness', liveliness),
    ):
        if value not in POLICIES[key].values():
            raise ValueError(f'unknown QoS {key} {value!r}; expected one of {sorted(POLICIES[key].values())}')
    return {
        'history': history,
        'depth': int(depth),
        'reliability': reliability,
        'durability': durability,
        'deadline': duration_to_rosbag2(deadline_ns),
        'lifespan': duration_to_rosbag2(lifespan_ns),
        'liveliness': liveliness,
        'liveliness_lease_duration': duration_to_rosbag2(liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


def qos_from_rosbag2(value: dict[str, Any]) -> dict[str, Any]:
    """Normalise one stored profile (v9 names or pre-v9 integers) to the v9 mapping."""
    try:
        kwargs: dict[str, Any] = {}
        for key, names in POLICIES.items():
            raw = value[key]
            if isinstance(raw, bool) or not isinstance(raw, (int, str)):
                raise TypeError(f'{key} {raw!r} is neither a policy name nor an rmw enum value')
            if isinstance(raw, int):
                if raw not in names:
                    raise ValueError(f'{key} {raw} is not an rmw enum value')
                raw = names[raw]
            kwargs[key] = raw
        for key in DURATIONS:
            kwargs[f'{key}_ns'] = duration_from_rosbag2(value[key])
        kwargs['depth'] = int(value['depth'])
        kwargs['avoid_ros_namespace_conventions'] = bool(value.get('avoid_ros_namespace_conventions', False))
    except KeyError as exc:
        raise ValueError(f'QoS profile lacks {exc.args[0]!r}: {value!r}') from None
    return make_qos(**kwargs)


class _Rosbag2Dumper(yaml.SafeDumper):
    """Block-style YAML laid out like yaml-cpp's: nested sequences indented, no anchors."""

    def ignore_aliases(self, data: Any) -> bool:
        return True

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


_Rosbag2Dumper.add_representer(type(None), lambda dumper, _: dumper.represent_scalar('tag:yaml.org,2002:null', '~'))


def dump_yaml(data: Any) -> str:
    """YAML text in rosbag2's layout (keys in insertion order)."""
    text: str = yaml.dump(data, Dumper=_Rosbag2Dumper, default_flow_style=False, sort_keys=False)
    return text


def dump_qos_list(profiles: list[dict[str, Any]]) -> str:
    """YAML text of a profile list as rosbag2 stores it in MCAP channel metadata."""
    if not profiles:
        return '[]'
    return dump_yaml(profiles).rstrip('\n')


def load_qos_list(text: str | list | None) -> list[dict[str, Any]]:
    """Parse ``offered_qos_profiles`` (YAML text, an already parsed list, or empty)."""
    if text is None or text == '':
        return []
    data = yaml.safe_load(text) if isinstance(text, str) else text
    if data is None:
        return []
    if not isinstance(data, list):
        raise TypeError(f'offered_qos_profiles is not a list: {text!r}')
    return [qos_from_rosbag2(item) for item in data]
