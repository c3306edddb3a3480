"""Write rosbag2 (Jazzy) bags: a directory with ``metadata.yaml`` and ``.mcap`` files.

Each ``.mcap`` file follows the MCAP ``ros2`` profile as rosbag2's MCAP storage plugin writes
it: one ``ros2msg`` schema per message type holding the full definition text, one ``cdr``
channel per topic whose metadata carries ``offered_qos_profiles`` (YAML text) and
``topic_type_hash`` (RIHS01), messages with the receive time as log time, and a metadata
record named ``rosbag2`` whose ``serialized_metadata`` is the bag's metadata mapping.

Durability: chunks are zstd-compressed and closed at least every ``flush_period_s`` (and
whenever they reach ``chunk_size`` bytes), then handed to the operating system, so a recorder
killed with SIGKILL loses at most the chunk in progress; ``bag_reindex`` recovers the rest.
A ``rosbag2`` metadata record with the custom data is written when each file is opened and
whenever custom data is set while recording (so it survives a kill: ``bag_reindex`` takes the
file's last record), and a complete one when the file is closed.

Files are split by size (checked at chunk granularity) or by message-time duration and named
``<bag name>_<index>.mcap`` like rosbag2 names them. A path that exists is never overwritten.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Self

from mcap import __version__ as MCAP_VERSION
from mcap.writer import CompressionType, Writer

from whisker_bringup.bag.metadata import (
    METADATA_FILENAME,
    BagMetadata,
    FileInformation,
    TopicMetadata,
)
from whisker_bringup.bag.msgdef import DefinitionNotFoundError, message_definition, type_hash
from whisker_bringup.bag.qos import dump_qos_list

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
LIBRARY = f'whisker_bringup bag writer; mcap-python {MCAP_VERSION}'

COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, 'none': CompressionType.NONE}


@dataclass
class _OpenFile:
    """The .mcap file being written and its per-file statistics."""

    path: Path
    stream: BinaryIO
    writer: Writer
    channels: dict[int, int] = field(default_factory=dict)  # topic index -> channel id
    schemas: dict[str, int] = field(default_factory=dict)   # type name -> schema id
    start_ns: int | None = None
    end_ns: int = 0
    count: int = 0


class BagWriter:
    """Writes one rosbag2 bag directory. Not thread-safe: call it from one thread.

    ``path`` is the bag directory to create (it must not exist). ``max_file_size_bytes`` and
    ``max_file_duration_ns`` (0: unlimited) split the bag into several ``.mcap`` files.
    ``custom_data`` (string to string) goes to ``metadata.yaml`` and the MCAP metadata record.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        max_file_size_bytes: int = 0,
        max_file_duration_ns: int = 0,
        chunk_size: int = 256 * 1024,
        flush_period_s: float = 0.5,
        compression: str = 'zstd',
        custom_data: dict[str, str] | None = None,
        ros_distro: str = 'jazzy',
    ) -> None:
        if compression not in COMPRESSION:
            raise ValueError(f'unknown compression {compression!r}; expected one of {sorted(COMPRESSION)}')
        if max_file_size_bytes < 0 or max_file_duration_ns < 0 or chunk_size <= 0 or flush_period_s <= 0:
            raise ValueError('split limits must be >= 0 and chunk_size, flush_period_s > 0')
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            raise FileExistsError(f'bag path {self.path} already exists; refusing to overwrite it')
        self.path.mkdir(parents=True)
        self._max_size = int(max_file_size_bytes)
        self._max_duration = int(max_file_duration_ns)
        self._chunk_size = int(chunk_size)
        self._flush_period = float(flush_period_s)
        self._compression = COMPRESSION[compression]
        self._meta = BagMetadata(custom_data={str(k): str(v) for k, v in (custom_data or {}).items()},
                                 ros_distro=ros_distro)
        self._definitions: list[str] = []
        self._file: _OpenFile | None = None
        self._last_flush = time.monotonic()
        self._closed = False
        self._open_file()

    # -- public API -----------------------------------------------------------------------

    @property
    def metadata(self) -> BagMetadata:
        """The metadata so far (counts, times, files); complete after :meth:`close`."""
        return self._meta

    def add_topic(
        self,
        name: str,
        msg_type: str,
        *,
        offered_qos_profiles: list[dict[str, Any]] | tuple = (),
        type_description_hash: str | None = None,
        definition: str | None = None,
        serialization_format: str = MESSAGE_ENCODING,
    ) -> int:
        """Register a topic; returns the id to pass to :meth:`write`.

        The schema text and type hash are looked up from the installed interface files
        unless given; a type without an installed ``.msg`` gets an empty schema (as rosbag2
        does) rather than failing the recording.
        """
        if any(t.name == name for t in self._meta.topics):
            raise ValueError(f'topic {name!r} is already in bag {self.path}')
        if definition is None:
            try:
                definition = message_definition(msg_type)
            except DefinitionNotFoundError:
                definition = ''
        if type_description_hash is None:
            try:
                type_description_hash = type_hash(msg_type)
            except DefinitionNotFoundError:
                type_description_hash = ''
        self._meta.topics.append(TopicMetadata(
            name=name, type=msg_type, serialization_format=serialization_format,
            offered_qos_profiles=list(offered_qos_profiles), type_description_hash=type_description_hash,
        ))
        self._definitions.append(definition)
        topic_id = len(self._meta.topics) - 1
        self._register(self._file, topic_id)
        return topic_id

    def write(
        self, topic_id: int, log_time_ns: int, data: bytes, *,
        publish_time_ns: int | None = None, sequence: int = 0,
    ) -> None:
        """Append one serialized (CDR) message of topic ``topic_id`` received at ``log_time_ns``."""
        f = self._file
        if self._max_duration and f.start_ns is not None and log_time_ns - f.start_ns >= self._max_duration:
            self.split()
            f = self._file
        f.writer.add_message(
            f.channels[topic_id], log_time_ns, data,
            log_time_ns if publish_time_ns is None else publish_time_ns, sequence & 0xFFFFFFFF,
        )
        if f.start_ns is None or log_time_ns < f.start_ns:
            f.start_ns = log_time_ns
        f.end_ns = max(f.end_ns, log_time_ns)
        f.count += 1
        self._meta.topics[topic_id].message_count += 1
        now = time.monotonic()
        if now - self._last_flush >= self._flush_period:
            self.flush(now=now)
        if self._max_size and f.stream.tell() >= self._max_size:
            self.split()

    def flush(self, *, now: float | None = None) -> None:
        """Close the chunk in progress and hand everything to the operating system."""
        f = self._file
        if f is not None:
            f.writer.flush()
        self._last_flush = time.monotonic() if now is None else now

    def maybe_flush(self) -> None:
        """Flush if the flush period has passed (call from a timer while messages are sparse)."""
        now = time.monotonic()
        if self._file is not None and now - self._last_flush >= self._flush_period:
            self.flush(now=now)
            if self._max_size and self._file.stream.tell() >= self._max_size:
                self.split()

    def split(self) -> None:
        """Close the current ``.mcap`` file and continue in a new one."""
        self._close_file()
        self._open_file()

    def set_custom_data(self, key: str, value: str) -> None:
        """Add or replace one custom metadata entry.

        It goes into ``metadata.yaml`` at close and, at once, into a ``rosbag2`` metadata record
        of the current file handed to the operating system, so a bag whose recorder is killed
        keeps it too (``bag_reindex`` takes the last record of each file).
        """
        self._meta.custom_data[str(key)] = str(value)
        f = self._file
        if f is not None:
            f.writer.add_metadata('rosbag2', {'serialized_metadata': self._meta.dumps(inner=True)})
            f.stream.flush()

    def close(self) -> BagMetadata:
        """Finish the last file and write ``metadata.yaml``; returns the final metadata."""
        if not self._closed:
            self._closed = True
            self._close_file()
            self._meta.write(self.path)
        return self._meta

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- files ----------------------------------------------------------------------------

    def _open_file(self) -> None:
        index = len(self._meta.files)
        path = self.path / f'{self.path.name}_{index}.mcap'
        if path.exists() or path.name == METADATA_FILENAME:
            raise FileExistsError(f'{path} already exists; refusing to overwrite it')
        stream = path.open('xb')
        writer = Writer(stream, chunk_size=self._chunk_size, compression=self._compression)
        writer.start(profile=PROFILE, library=LIBRARY)
        f = _OpenFile(path=path, stream=stream, writer=writer)
        self._meta.files.append(FileInformation(path=path.name))
        # Early record: the custom data survives even if the recorder is killed.
        writer.add_metadata('rosbag2', {'serialized_metadata': self._meta.dumps(inner=True)})
        for topic_id in range(len(self._meta.topics)):
            self._register(f, topic_id)
        self._file = f
        writer.flush()

    def _register(self, f: _OpenFile, topic_id: int) -> None:
        topic = self._meta.topics[topic_id]
        schema_id = f.schemas.get(topic.type)
        if schema_id is None:
            schema_id = f.writer.register_schema(
                name=topic.type, encoding=SCHEMA_ENCODING, data=self._definitions[topic_id].encode())
            f.schemas[topic.type] = schema_id
        f.channels[topic_id] = f.writer.register_channel(
            topic=topic.name,
            message_encoding=topic.serialization_format,
            schema_id=schema_id,
            metadata={
                'offered_qos_profiles': dump_qos_list(topic.offered_qos_profiles),
                'topic_type_hash': topic.type_description_hash,
            },
        )

    def _close_file(self) -> None:
        f, self._file = self._file, None
        if f is None:
            return
        info = self._meta.files[-1]
        info.starting_time_ns = f.start_ns or 0
        info.duration_ns = (f.end_ns - f.start_ns) if f.start_ns is not None else 0
        info.message_count = f.count
        self._update_times()
        f.writer.add_metadata('rosbag2', {'serialized_metadata': self._meta.dumps(inner=True)})
        f.writer.finish()
        f.stream.close()

    def _update_times(self) -> None:
        spans = [(fi.starting_time_ns, fi.starting_time_ns + fi.duration_ns)
                 for fi in self._meta.files if fi.message_count]
        if spans:
            start = min(s for s, _ in spans)
            self._meta.starting_time_ns = start
            self._meta.duration_ns = max(e for _, e in spans) - start
