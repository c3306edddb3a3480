"""The project's one rosbags typestore: ROS 2 Jazzy's types plus every whisker_interfaces message.

Every ROS-free reader and writer of the stack's bags (perception's bag reader, the bag library's
decoder, the tests) serialises and deserialises with this store. The whisker_interfaces types
are registered from the installed ``.msg`` files (``share/whisker_interfaces/msg/*.msg`` of the
prefix the ament index gives for the package), so the store describes exactly the messages the
nodes of this workspace publish.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from whisker_common.package_files import installed_share

INTERFACES_PACKAGE = 'whisker_interfaces'


def interface_msg_dir() -> Path:
    """The installed ``share/whisker_interfaces/msg`` directory (from the ament index)."""
    d = installed_share(INTERFACES_PACKAGE) / 'msg'
    if not any(d.glob('*.msg')):
        raise FileNotFoundError(f'no {INTERFACES_PACKAGE} .msg files in {d}: is the workspace built?')
    return d


@lru_cache(maxsize=1)
def typestore() -> Any:
    """A ROS 2 Jazzy typestore with every whisker_interfaces message registered (built once)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for f in sorted(interface_msg_dir().glob('*.msg')):
        types.update(get_types_from_msg(f.read_text(), f'{INTERFACES_PACKAGE}/msg/{f.stem}'))
    store.register(types)
    return store


__all__ = ['interface_msg_dir', 'typestore']
