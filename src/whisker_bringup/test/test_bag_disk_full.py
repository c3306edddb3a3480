"""The bag writer and ``bag_reindex`` on a disk that fills up: a real 2 MiB tmpfs mounted per test
(the ``small_disk`` fixture of the repository's conftest.py).

Mounting needs root (the tests skip otherwise). Payloads are random, so compression cannot make
the disk last: the writer meets ENOSPC after some nine thousand 200-byte messages.
"""

from __future__ import annotations

import errno
import os
import pickle
import random
import shutil
import struct
import subprocess
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from whisker_bringup.bag import BagError, open_bag, read_all
from whisker_bringup.bag.reader import file_is_complete
from whisker_bringup.bag.reindex import main as reindex_main
from whisker_bringup.bag.reindex import repair_space_needed
from whisker_bringup.bag.writer import BagWriter, DiskFullError

DISK_SIZE = 2 * 1024 * 1024  # the small_disk fixture's (conftest.py)
T0 = 1_700_000_000_000_000_000
BLOB = 'whisker_test/msg/Blob'
NOISE = random.Random(7).randbytes(184 * 24_000)


def payload(i: int) -> bytes:
    """Message ``i``: a CDR ``uint8[] data`` of 192 bytes, its index first, then random bytes."""
    return struct.pack('<4sIQ', b'\x00\x01\x00\x00', 192, i) + NOISE[184 * i : 184 * (i + 1)]


def fill(disk: Path, *, leave: int) -> Path:
    """Write a ballast file so that about ``leave`` bytes stay free on ``disk``; returns it."""
    ballast = disk / 'ballast'
    with ballast.open('wb') as stream:
        stream.write(bytes(max(0, shutil.disk_usage(disk).free - leave)))
    return ballast


def temporary_files(root: Path) -> list[Path]:
    return [p for p in root.rglob('*') if p.name.endswith('.tmp')]


def new_writer(path: Path, **kwargs) -> tuple[BagWriter, int]:
    writer = BagWriter(path, custom_data={'seed': '7'}, **kwargs)
    topic = writer.add_topic('/whiskers/blob', BLOB, definition='uint8[] data', type_description_hash='')
    return writer, topic


def mcap_library_payloads(bag: Path) -> list[bytes]:
    """Every message of every file of ``bag``, read by the ``mcap`` package's reader."""
    data = []
    for path in sorted(bag.glob('*.mcap'), key=lambda p: int(p.stem.rsplit('_', 1)[1])):
        with path.open('rb') as stream:
            reader = make_reader(stream)
            assert reader.get_summary().statistics.message_count >= 0
            data += [message.data for _, _, message in reader.iter_messages(log_time_order=False)]
    return data


def test_writer_on_a_full_disk_raises_once_and_keeps_what_was_flushed(small_disk, tmp_path, capsys):
    ballast = small_disk / 'ballast'
    ballast.write_bytes(bytes(64 * 1024))  # freed later, so that close() finds room for metadata.yaml
    bag = small_disk / 'bag'
    writer, topic = new_writer(bag, chunk_size=8 * 1024, flush_period_s=0.002, max_file_size_bytes=600_000)
    errors: list[DiskFullError] = []
    calls = 0
    for i in range(24_000):
        try:
            writer.write(topic, T0 + i * 1_000_000, payload(i))
        except DiskFullError as exc:
            errors.append(exc)
        calls += 1
        if errors and calls >= errors[0].messages_written + errors[0].messages_dropped + 300:
            break
    assert len(errors) == 1, 'the disk never filled up' if not errors else f'{len(errors)} errors'
    error = errors[0]
    assert isinstance(error, OSError) and error.errno == errno.ENOSPC
    assert error.__cause__ is None and error.__context__ is None
    assert error.path == bag and writer.failed and writer.error is error
    kept = writer.messages_written
    assert error.messages_written == kept > 5000 and error.messages_dropped >= 1
    assert kept + writer.messages_dropped == calls
    message = str(error)
    assert f'run "bag_reindex {bag}" after freeing space' in message
    assert f'{kept} messages were written' in message and '\n' not in message

    # A failed writer drops and counts, and raises nothing more.
    writer.set_custom_data('after', 'the disk filled up')
    writer.maybe_flush()
    writer.flush()
    writer.split()
    late = writer.add_topic('/late', BLOB, definition='uint8[] data', type_description_hash='')
    writer.write(late, T0, payload(0))
    assert writer.messages_written == kept and writer.messages_dropped == calls + 1 - kept
    assert writer.free_bytes() >= 0

    ballast.unlink()
    meta = writer.close()
    assert writer.close() is meta
    assert meta.message_count == kept and meta.custom_data['after'] == 'the disk filled up'
    assert (bag / 'metadata.yaml').is_file() and not temporary_files(small_disk)
    with pytest.raises(BagError, match='bag_reindex'):
        open_bag(bag)  # the last file lacks its summary until bag_reindex writes one

    copy = tmp_path / 'copy'
    shutil.copytree(bag, copy)
    assert reindex_main([str(copy)]) == 0
    capsys.readouterr()
    expected = [payload(i) for i in range(kept)]
    assert open_bag(copy).metadata.message_count == kept
    assert [m.data for m in read_all(copy)] == expected
    assert mcap_library_payloads(copy) == expected
    assert open_bag(copy).metadata.custom_data['seed'] == '7'

    # Freeing space on the disk itself (a bigger tmpfs) lets bag_reindex repair the bag in place.
    subprocess.run(['mount', '-o', f'remount,size={4 * DISK_SIZE}', str(small_disk)], check=True, timeout=30)
    assert reindex_main([str(bag)]) == 0
    capsys.readouterr()
    assert all(file_is_complete(p) for p in bag.glob('*.mcap'))
    assert [m.data for m in read_all(bag)] == expected and not temporary_files(small_disk)


@pytest.mark.parametrize('call', ['flush', 'maybe_flush', 'set_custom_data', 'close'])
def test_each_call_that_writes_reports_a_full_disk_once(small_disk, tmp_path, call):
    """Messages wait in the open chunk (no room for it); the call that writes the chunk raises."""
    fill(small_disk, leave=64 * 1024)
    bag = small_disk / 'bag'
    writer, topic = new_writer(bag, chunk_size=1024 * 1024, flush_period_s=0.3, compression='none')
    for i in range(50):
        writer.write(topic, T0 + i * 1_000_000, payload(i))
    writer.flush()  # 50 messages on disk
    for i in range(50, 450):  # 100 kB in memory: more than the disk has left
        writer.write(topic, T0 + i * 1_000_000, payload(i))
    if call == 'maybe_flush':
        time.sleep(0.35)
    with pytest.raises(DiskFullError, match='bag_reindex') as caught:
        getattr(writer, call)(*(('late', '1') if call == 'set_custom_data' else ()))
    assert caught.value.__context__ is None
    assert (caught.value.messages_written, caught.value.messages_dropped) == (50, 400)
    writer.write(topic, T0 + 450 * 1_000_000, payload(450))
    meta = writer.close()
    assert meta.message_count == writer.messages_written == 50 and writer.messages_dropped == 401
    assert not temporary_files(small_disk)

    copy = tmp_path / 'copy'
    shutil.copytree(bag, copy)
    assert reindex_main([str(copy)]) == 0
    assert [m.data for m in read_all(copy)] == [payload(i) for i in range(50)]
    assert mcap_library_payloads(copy) == [payload(i) for i in range(50)]


def test_a_bag_that_cannot_start_leaves_nothing(small_disk):
    fill(small_disk, leave=0)
    with pytest.raises(DiskFullError, match='cannot start it') as caught:
        BagWriter(small_disk / 'bag')
    assert caught.value.messages_written == 0 and caught.value.__context__ is None
    assert not (small_disk / 'bag').exists()


def test_reindex_on_a_full_disk_refuses_in_one_line_and_changes_nothing(small_disk, tmp_path, capsys):
    writer, topic = new_writer(tmp_path / 'rec', chunk_size=16 * 1024)
    for i in range(2000):
        writer.write(topic, T0 + i * 1_000_000, payload(i))
    writer.flush()
    for i in range(2000, 2100):  # in the open chunk: lost on a kill
        writer.write(topic, T0 + i * 1_000_000, payload(i))
    bag = small_disk / 'bag'
    shutil.copytree(tmp_path / 'rec', bag)  # the state a SIGKILL leaves on disk
    writer.close()
    mcap = bag / 'rec_0.mcap'  # named after the recording directory
    original = mcap.read_bytes()
    assert not file_is_complete(mcap) and len(original) > 300_000
    ballast = fill(small_disk, leave=256 * 1024)
    capsys.readouterr()

    assert reindex_main([str(bag)]) == 1
    err = capsys.readouterr().err
    needed, free = repair_space_needed(mcap), shutil.disk_usage(small_disk).free
    assert len(err.splitlines()) == 1 and 'Traceback' not in err
    assert str(mcap) in err and f'needs {needed} bytes, {free} free' in err
    assert mcap.read_bytes() == original
    assert not temporary_files(small_disk) and not (bag / 'metadata.yaml').exists()

    # Without the check the rewrite starts, meets ENOSPC, and still leaves nothing behind.
    assert reindex_main([str(bag), '--no-space-check']) == 1
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and 'Traceback' not in err
    assert str(mcap) in err and 'disk filled up' in err and 'unchanged' in err
    assert mcap.read_bytes() == original and not temporary_files(small_disk)

    ballast.unlink()
    assert reindex_main([str(bag)]) == 0
    assert file_is_complete(mcap) and not temporary_files(small_disk)
    got = [m.data for m in read_all(bag)]  # the flushed 2000 and the open chunk's full chunks
    assert 2000 <= len(got) < 2100 and got == [payload(i) for i in range(len(got))]


def test_disk_full_error_message_and_pickling(tmp_path):
    error = DiskFullError(
        tmp_path / 'bag',
        os_errno=errno.EDQUOT,
        filename=tmp_path / 'bag' / 'bag_0.mcap',
        messages_written=12,
        messages_dropped=3,
    )
    assert isinstance(error, OSError) and error.errno == errno.EDQUOT
    assert str(error) == (
        f'bag {tmp_path}/bag: {os.strerror(errno.EDQUOT)} writing bag_0.mcap; 12 messages '
        f'were written (up to the last flush), 3 lost, later ones are dropped; '
        f'run "bag_reindex {tmp_path}/bag" after freeing space'
    )
    copy = pickle.loads(pickle.dumps(error))
    assert (str(copy), copy.path, copy.messages_written, copy.messages_dropped, copy.errno) == (
        str(error),
        error.path,
        12,
        3,
        errno.EDQUOT,
    )
