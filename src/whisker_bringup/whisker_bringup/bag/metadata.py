"""The rosbag2 ``metadata.yaml`` (version 9, as ROS 2 Jazzy writes it), read and written.

Layout (all under ``rosbag2_bagfile_information``): ``version``, ``storage_identifier``,
``duration.nanoseconds``, ``starting_time.nanoseconds_since_epoch``, ``message_count``,
``topics_with_message_count`` (each ``topic_metadata`` with ``name``, ``type``,
``serialization_format``, ``offered_qos_profiles`` (a list in v9), ``type_description_hash``,
plus ``message_count``), ``compression_format`` and ``compression_mode`` (empty: MCAP compresses
its chunks itself, which is not rosbag2 file/message compression), ``relative_file_paths``,
``files`` (per file: ``path``, ``starting_time``, ``duration``, ``message_count``),
``custom_data`` (a string-to-string map, ``~`` when empty) and ``ros_distro``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from rosbags.interfaces import Qos

from whisker_bringup.bag.qos import dump_yaml, load_qos_list, qos_mappings

METADATA_FILENAME = 'metadata.yaml'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'


class BagError(Exception):
    """A bag (directory, metadata.yaml or .mcap file) is missing, malformed or truncated."""


@dataclass
class TopicMetadata:
    """One recorded topic: name, type, serialization, offered QoS (rosbags profiles) and type hash."""

    name: str
    type: str
    serialization_format: str = 'cdr'
    offered_qos_profiles: list[Qos] = field(default_factory=list)
    type_description_hash: str = ''
    message_count: int = 0

    def to_yaml(self) -> dict[str, Any]:
        return {
            'topic_metadata': {
                'name': self.name,
                'type': self.type,
                'serialization_format': self.serialization_format,
                'offered_qos_profiles': qos_mappings(self.offered_qos_profiles),
                'type_description_hash': self.type_description_hash,
            },
            'message_count': int(self.message_count),
        }


@dataclass
class FileInformation:
    """One storage file of the bag, relative to the bag directory."""

    path: str
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0

    def to_yaml(self) -> dict[str, Any]:
        return {
            'path': self.path,
            'starting_time': {'nanoseconds_since_epoch': int(self.starting_time_ns)},
            'duration': {'nanoseconds': int(self.duration_ns)},
            'message_count': int(self.message_count),
        }


@dataclass
class BagMetadata:
    """Everything ``metadata.yaml`` says about a bag."""

    topics: list[TopicMetadata] = field(default_factory=list)
    files: list[FileInformation] = field(default_factory=list)
    starting_time_ns: int = 0
    duration_ns: int = 0
    custom_data: dict[str, str] = field(default_factory=dict)
    storage_identifier: str = 'mcap'
    version: int = METADATA_VERSION
    ros_distro: str = ROS_DISTRO
    compression_format: str = ''
    compression_mode: str = ''

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics)

    @property
    def end_time_ns(self) -> int:
        return self.starting_time_ns + self.duration_ns

    def topic(self, name: str) -> TopicMetadata:
        for topic in self.topics:
            if topic.name == name:
                return topic
        raise KeyError(f'topic {name!r} is not in the bag (topics: {[t.name for t in self.topics]})')

    def to_yaml(self) -> dict[str, Any]:
        """The inner mapping (rosbag2 also stores it as the MCAP ``rosbag2`` metadata record)."""
        return {
            'version': self.version,
            'storage_identifier': self.storage_identifier,
            'duration': {'nanoseconds': int(self.duration_ns)},
            'starting_time': {'nanoseconds_since_epoch': int(self.starting_time_ns)},
            'message_count': self.message_count,
            'topics_with_message_count': [t.to_yaml() for t in self.topics],
            'compression_format': self.compression_format,
            'compression_mode': self.compression_mode,
            'relative_file_paths': [f.path for f in self.files],
            'files': [f.to_yaml() for f in self.files],
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': self.ros_distro,
        }

    def dumps(self, *, inner: bool = False) -> str:
        """YAML text: the whole ``metadata.yaml``, or with ``inner`` just the mapping inside it."""
        data = self.to_yaml() if inner else {'rosbag2_bagfile_information': self.to_yaml()}
        return dump_yaml(data)

    def write(self, bag_dir: str | os.PathLike[str]) -> Path:
        """Write ``<bag_dir>/metadata.yaml`` atomically (temporary file, then rename)."""
        path = Path(bag_dir) / METADATA_FILENAME
        tmp = path.with_name(METADATA_FILENAME + '.tmp')
        tmp.write_text(self.dumps())
        os.replace(tmp, path)
        return path

    @classmethod
    def from_yaml(cls, data: Any, *, source: str = 'metadata') -> BagMetadata:
        """Parse the inner mapping (or the whole file's mapping); BagError names ``source``."""
        if isinstance(data, dict) and 'rosbag2_bagfile_information' in data:
            data = data['rosbag2_bagfile_information']
        if not isinstance(data, dict):
            raise BagError(f'{source}: not a rosbag2 metadata file (no rosbag2_bagfile_information mapping)')
        try:
            version = int(data['version'])
            if version > METADATA_VERSION:
                raise BagError(
                    f'{source}: rosbag2 metadata version {version} is newer than the supported {METADATA_VERSION}'
                )
            topics = []
            for entry in data.get('topics_with_message_count') or []:
                meta = entry['topic_metadata']
                topics.append(
                    TopicMetadata(
                        name=str(meta['name']),
                        type=str(meta['type']),
                        serialization_format=str(meta.get('serialization_format', 'cdr')),
                        offered_qos_profiles=load_qos_list(meta.get('offered_qos_profiles')),
                        type_description_hash=str(meta.get('type_description_hash') or ''),
                        message_count=int(entry.get('message_count', 0)),
                    )
                )
            paths = [str(p) for p in data.get('relative_file_paths') or []]
            files_data = data.get('files') or [{'path': p} for p in paths]
            files = [
                FileInformation(
                    path=str(f['path']),
                    starting_time_ns=int((f.get('starting_time') or {}).get('nanoseconds_since_epoch', 0)),
                    duration_ns=int((f.get('duration') or {}).get('nanoseconds', 0)),
                    message_count=int(f.get('message_count', 0)),
                )
                for f in files_data
            ]
            custom = data.get('custom_data') or {}
            if not isinstance(custom, dict):
                raise BagError(f'{source}: custom_data is not a mapping: {custom!r}')
            return cls(
                topics=topics,
                files=files,
                starting_time_ns=int(data['starting_time']['nanoseconds_since_epoch']),
                duration_ns=int(data['duration']['nanoseconds']),
                custom_data={str(k): str(v) for k, v in custom.items()},
                storage_identifier=str(data['storage_identifier']),
                version=version,
                ros_distro=str(data.get('ros_distro') or ''),
                compression_format=str(data.get('compression_format') or ''),
                compression_mode=str(data.get('compression_mode') or ''),
            )
        except BagError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise BagError(f'{source}: malformed rosbag2 metadata ({type(exc).__name__}: {exc})') from exc

    @classmethod
    def read(cls, bag_dir: str | os.PathLike[str]) -> BagMetadata:
        """Read ``<bag_dir>/metadata.yaml``; BagError naming the file if absent or malformed."""
        path = Path(bag_dir) / METADATA_FILENAME
        if not path.is_file():
            raise BagError(
                f'{path}: no metadata.yaml (the recording was interrupted or is still '
                f'running? `bag_reindex {bag_dir}` rebuilds it from the .mcap files)'
            )
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise BagError(f'{path}: not valid YAML ({exc})') from exc
        if not isinstance(data, dict) or 'rosbag2_bagfile_information' not in data:
            raise BagError(f'{path}: not a rosbag2 metadata file (no rosbag2_bagfile_information mapping)')
        return cls.from_yaml(data, source=str(path))
