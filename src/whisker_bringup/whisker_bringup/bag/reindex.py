"""Rebuild a bag's ``metadata.yaml`` from its ``.mcap`` files (``bag_reindex``).

Like ``ros2 bag reindex``, but it also copes with what a killed recorder leaves: an ``.mcap``
file that ends in the middle of a chunk, with no summary section or footer. Every record up to
the last complete chunk is kept; with ``repair`` (the default) such a file is rewritten as a
complete MCAP file (same schemas, channels, messages and metadata, with a summary), so every
MCAP reader (rosbags, the mcap library, rosbag2) can open it. Custom data and the ROS
distribution come from the ``rosbag2`` metadata record the recorder writes when it opens a file.

A repair writes the new file next to the old one (``<file>.repair.tmp``, then an atomic rename),
so it needs about the file's size free on that filesystem: it checks first and refuses, naming
the file and the bytes needed and free, rather than fill a disk that is often full already (a
recorder stopped by a full disk is the usual reason to run it). Whatever stops a repair (a full
disk after all, an error, Ctrl-C), the temporary file is removed and the original is untouched.

Usage: ``ros2 run whisker_bringup bag_reindex <bag_dir> [--no-repair] [--no-space-check]``
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from whisker_bringup.bag.metadata import (
    METADATA_FILENAME,
    BagError,
    BagMetadata,
    FileInformation,
    TopicMetadata,
)
from whisker_bringup.bag.reader import McapScan, iter_records, rosbag2_record, scan_mcap, topics_from_channels
from whisker_bringup.bag.writer import LIBRARY, PROFILE, is_disk_full

REPAIR_SUFFIX = '.repair.tmp'
#: Free space a repair wants beyond the file's size: the new summary and re-chunking overhead.
REPAIR_MARGIN_BYTES = 256 * 1024


class NotEnoughSpaceError(BagError):
    """A repair would not fit on the file's filesystem; nothing was written."""

    def __init__(self, path: Path, *, needed_bytes: int, free_bytes: int) -> None:
        self.path = path
        self.needed_bytes = needed_bytes
        self.free_bytes = free_bytes
        super().__init__(
            f'{path}: not enough free space to repair it: needs {needed_bytes} bytes, {free_bytes} free '
            f'on its filesystem; free space and run bag_reindex again (the file is unchanged)'
        )


def repair_space_needed(path: str | os.PathLike[str]) -> int:
    """Bytes a repair of ``path`` wants free: its size, a sixteenth more and a fixed margin."""
    size = Path(path).stat().st_size
    return size + size // 16 + REPAIR_MARGIN_BYTES


def _file_order(path: Path) -> tuple[int, str]:
    match = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(match.group(1)) if match else sys.maxsize, path.name)


def repair_mcap(
    path: str | os.PathLike[str],
    *,
    chunk_size: int = 256 * 1024,
    check_space: bool = True,
) -> McapScan:
    """Rewrite an MCAP file, keeping every readable record, as a complete file with a summary.

    Returns the scan of the original. The new file replaces the old one atomically; if anything
    stops the rewrite, the temporary file is removed and the original is left as it was. With
    ``check_space`` (the default) a repair that needs more than the free space (see
    :func:`repair_space_needed`) raises :class:`NotEnoughSpaceError` before writing anything;
    a disk that fills up during the rewrite raises :class:`BagError`.
    """
    path = Path(path)
    if check_space:
        needed, free = repair_space_needed(path), shutil.disk_usage(path.parent).free
        if free < needed:
            raise NotEnoughSpaceError(path, needed_bytes=needed, free_bytes=free)
    tmp = path.with_name(path.name + REPAIR_SUFFIX)
    try:
        scan = _rewrite(path, tmp, chunk_size=chunk_size)
        os.replace(tmp, path)
    except OSError as exc:
        if not is_disk_full(exc):
            raise
        error = BagError(
            f'{path}: the disk filled up while repairing it ({exc.strerror}); the file is '
            f'unchanged; free space and run bag_reindex again'
        )
    else:
        return scan
    finally:
        tmp.unlink(missing_ok=True)
    raise error  # outside the handler: one message, no chained traceback


def _rewrite(path: Path, tmp: Path, *, chunk_size: int) -> McapScan:
    """Copy every readable record of ``path`` into a new complete MCAP file ``tmp`` (synced)."""
    scan = McapScan(path=path)
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    pending_channels: list[Channel] = []
    with tmp.open('wb') as out:
        writer: Writer | None = None
        for record in iter_records(path, scan):
            if isinstance(record, Header):
                scan.profile = record.profile
                writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
                writer.start(profile=record.profile or PROFILE, library=record.library or LIBRARY)
                continue
            if writer is None:
                raise BagError(f'{path}: MCAP file without a header record')
            if isinstance(record, Schema) and record.id not in schema_ids:
                scan.schemas[record.id] = record
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel) and record.id not in channel_ids:
                scan.channels[record.id] = record
                pending_channels.append(record)
            elif isinstance(record, Message):
                if record.channel_id not in channel_ids:
                    _register_pending(writer, pending_channels, schema_ids, channel_ids)
                if record.channel_id not in channel_ids:
                    raise BagError(f'{path}: message on unknown channel {record.channel_id}')
                writer.add_message(
                    channel_ids[record.channel_id], record.log_time, record.data, record.publish_time, record.sequence
                )
                scan.counts[record.channel_id] = scan.counts.get(record.channel_id, 0) + 1
                if scan.start_ns is None or record.log_time < scan.start_ns:
                    scan.start_ns = record.log_time
                scan.end_ns = max(scan.end_ns, record.log_time)
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, record.metadata)
                scan.rosbag2 = rosbag2_record(record) or scan.rosbag2
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
        if writer is None:
            raise BagError(f'{path}: MCAP file without a header record')
        _register_pending(writer, pending_channels, schema_ids, channel_ids)
        writer.finish()  # type: ignore[no-untyped-call]  # mcap: Writer.finish is unannotated
        out.flush()
        os.fsync(out.fileno())  # the bytes are on disk (and their space granted) before the rename
    return scan


def _register_pending(
    writer: Writer, pending: list[Channel], schema_ids: dict[int, int], channel_ids: dict[int, int]
) -> None:
    for channel in pending:
        channel_ids[channel.id] = writer.register_channel(
            channel.topic, channel.message_encoding, schema_ids.get(channel.schema_id, 0), channel.metadata
        )
    pending.clear()


def reindex(
    bag_dir: str | os.PathLike[str],
    *,
    repair: bool = True,
    check_space: bool = True,
    log: Callable[[str], None] = print,
) -> BagMetadata:
    """Scan every ``.mcap`` file of ``bag_dir``, repair truncated ones, write ``metadata.yaml``.

    ``check_space`` is passed to :func:`repair_mcap`. Temporary files a killed earlier run left
    (``*.repair.tmp``, ``metadata.yaml.tmp``) are removed first: nothing ever resumes them.
    """
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagError(f'{bag_dir}: not a bag directory')
    paths = sorted(bag_dir.glob('*.mcap'), key=_file_order)
    if not paths:
        raise BagError(f'{bag_dir}: no .mcap files to reindex')
    for stale in sorted([*bag_dir.glob(f'*.mcap{REPAIR_SUFFIX}'), *bag_dir.glob(f'{METADATA_FILENAME}.tmp')]):
        stale.unlink(missing_ok=True)
        log(f'{stale}: removed (left by an interrupted run)')
    meta = BagMetadata()
    topics: dict[str, TopicMetadata] = {}
    for path in paths:
        scan = scan_mcap(path)
        if not scan.complete:
            log(f'{path}: incomplete ({scan.stopped_by}); {scan.message_count} messages readable')
            if repair:
                scan = repair_mcap(path, check_space=check_space)
                log(f'{path}: rewritten as a complete MCAP file with {scan.message_count} messages')
        if scan.profile and scan.profile != PROFILE:
            raise BagError(f'{path}: MCAP profile is {scan.profile!r}, not "ros2"')
        found = topics_from_channels(scan.channels.values(), scan.schemas, scan.counts, source=str(path))
        for topic in found:
            if topic.name in topics:
                topics[topic.name].message_count += topic.message_count
            else:
                topics[topic.name] = topic
        start = scan.start_ns or 0
        meta.files.append(
            FileInformation(
                path=path.name,
                starting_time_ns=start,
                duration_ns=scan.end_ns - start if scan.message_count else 0,
                message_count=scan.message_count,
            )
        )
        if scan.rosbag2:
            custom = scan.rosbag2.get('custom_data') or {}
            if isinstance(custom, dict):
                meta.custom_data.update({str(k): str(v) for k, v in custom.items()})
            meta.ros_distro = str(scan.rosbag2.get('ros_distro') or meta.ros_distro)
    meta.topics = list(topics.values())
    spans = [(f.starting_time_ns, f.starting_time_ns + f.duration_ns) for f in meta.files if f.message_count]
    if spans:
        meta.starting_time_ns = min(s for s, _ in spans)
        meta.duration_ns = max(e for _, e in spans) - meta.starting_time_ns
    _write_metadata(meta, bag_dir)
    log(
        f'{bag_dir}: metadata.yaml written: {meta.message_count} messages on {len(meta.topics)} topics '
        f'in {len(meta.files)} file(s)'
    )
    return meta


def _write_metadata(meta: BagMetadata, bag_dir: Path) -> None:
    """Write ``metadata.yaml``; on failure remove its temporary file, a full disk in one line."""
    try:
        meta.write(bag_dir)
    except OSError as exc:
        (bag_dir / f'{METADATA_FILENAME}.tmp').unlink(missing_ok=True)
        if not is_disk_full(exc):
            raise
        error = BagError(
            f'{bag_dir / METADATA_FILENAME}: cannot write it ({exc.strerror}); free space and run bag_reindex again'
        )
    except BaseException:
        (bag_dir / f'{METADATA_FILENAME}.tmp').unlink(missing_ok=True)
        raise
    else:
        return
    raise error


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='bag_reindex',
        description='Rebuild metadata.yaml of a rosbag2 MCAP bag from its .mcap files, '
        'recovering files a killed recorder left without a summary.',
    )
    parser.add_argument('bag_dir', help='the bag directory')
    parser.add_argument(
        '--no-repair', action='store_true', help='do not rewrite truncated .mcap files (metadata.yaml is still rebuilt)'
    )
    parser.add_argument(
        '--no-space-check',
        action='store_true',
        help='repair even when the free space looks smaller than the file '
        '(a compressing filesystem); a disk that fills up still leaves the file unchanged',
    )
    args = parser.parse_args(argv)
    try:
        reindex(args.bag_dir, repair=not args.no_repair, check_space=not args.no_space_check)
    except (BagError, OSError) as exc:
        print(f'bag_reindex: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('bag_reindex: interrupted; each .mcap file is unchanged or completely repaired', file=sys.stderr)
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
