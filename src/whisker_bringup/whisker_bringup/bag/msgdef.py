"""Message definitions and type hashes of installed ROS interfaces, found without rclpy.

A rosbag2 MCAP schema (encoding ``ros2msg``) holds the full text of a message type: its own
``.msg`` file, then, for every type it depends on (depth first, each type once, the
dependencies of one file in sorted order), a line of 80 ``=``, a line ``MSG: pkg/Type`` and
that type's ``.msg`` text. This module builds that text exactly as rosbag2's MCAP storage
plugin does, from ``share/<pkg>/msg/<Type>.msg`` of the prefix the ament index gives for ``pkg``,
and reads the RIHS01 type hash from the ``share/<pkg>/msg/<Type>.json`` type description
that rosidl installs next to it.
"""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path

from whisker_common.package_files import installed_share

SEPARATOR = '=' * 80 + '\n'

_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$')
# A field line's type (``pkg/Type`` in ``pkg/Type[] name``), as rosbag2 finds dependencies.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset(
    {
        'bool',
        'byte',
        'char',
        'float32',
        'float64',
        'int8',
        'uint8',
        'int16',
        'uint16',
        'int32',
        'uint32',
        'int64',
        'uint64',
        'string',
    }
)


class DefinitionNotFoundError(LookupError):
    """No installed interface file for a message type."""


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``'std_msgs/msg/Header'`` or ``'std_msgs/Header'`` -> ``('std_msgs', 'msg', 'Header')``."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise ValueError(f'not a ROS message type name: {type_name!r} (expected pkg/msg/Type)')
    return match.group(1), (match.group(2) or 'msg/').rstrip('/'), match.group(3)


def interface_file(type_name: str, suffix: str) -> Path:
    """Path of ``share/<pkg>/<msg|srv>/<Type><suffix>`` for ``type_name``."""
    package, namespace, name = split_type_name(type_name)
    try:
        path = installed_share(package) / namespace / f'{name}{suffix}'
    except FileNotFoundError:
        path = None
    if path is not None and path.is_file():
        return path
    raise DefinitionNotFoundError(
        f'no {namespace}/{name}{suffix} of package {package!r} in the ament index (AMENT_PREFIX_PATH) '
        f'({type_name}); is the package built and the workspace sourced?'
    )


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


@lru_cache(maxsize=256)
def _msg_text(type_name: str) -> str:
    return interface_file(type_name, '.msg').read_text()


@lru_cache(maxsize=256)
def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``type_name`` (e.g. ``'std_msgs/msg/Header'``), as rosbag2 writes it."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f'message definition of {type_name} nests deeper than 50 levels')
        package = split_type_name(name)[0]
        text = _msg_text(name)
        result = text
        for dep in _dependencies(text, package):
            if dep not in seen:
                seen.add(dep)
                result += '\n' + SEPARATOR + f'MSG: {dep}\n' + append(dep, depth - 1)
        return result

    return append(type_name, 50)


@lru_cache(maxsize=256)
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` hash of ``type_name`` from its installed type description JSON."""
    package, namespace, name = split_type_name(type_name)
    path = interface_file(type_name, '.json')
    full = f'{package}/{namespace}/{name}'
    try:
        hashes = json.loads(path.read_text())['type_hashes']
        for entry in hashes:
            if entry['type_name'] == full:
                return str(entry['hash_string'])
    except (KeyError, TypeError, ValueError) as exc:
        raise DefinitionNotFoundError(f'{path}: not a rosidl type description ({exc})') from exc
    raise DefinitionNotFoundError(f'{path}: no type hash for {full}')
