"""Writer, reader, independent readers, splitting, truncation and reindex, on bags made in-process."""

from __future__ import annotations

import shutil
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosgraph_msgs.msg import Clock

from whisker_bringup.bag import BagError, BagWriter, open_bag, read_all, scan_mcap
from whisker_bringup.bag.qos import make_qos
from whisker_bringup.bag.reader import file_is_complete
from whisker_bringup.bag.reindex import main as reindex_main
from whisker_bringup.bag.reindex import reindex
from whisker_interfaces.msg import WhiskerDeflection

T0 = 1_700_000_000_000_000_000
DEFLECTION = 'whisker_interfaces/msg/WhiskerDeflection'
QOS = [make_qos(history='unknown', depth=0)]


@lru_cache(maxsize=None)
def deflection(i: int) -> bytes:
    """Serialized once per index: rclpy leaves CDR padding bytes unspecified, so reuse the bytes."""
    msg = WhiskerDeflection(
        whisker_names=['r0w0', 'r0w1'],
        sample_period=0.001,
        num_samples=1,
        first_sample_index=i,
        hall_x=[0.001 * i, -0.5],
        hall_y=[0.25, 0.0],
    )
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 1_000_000, 1_000_000_000)
    return serialize_message(msg)


@lru_cache(maxsize=None)
def clock(i: int) -> bytes:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(i * 1_000_000, 1_000_000_000)
    return serialize_message(msg)


def write_bag(path: Path, n: int = 500, **kwargs) -> BagWriter:
    writer = BagWriter(path, custom_data={'seed': '7', 'config': '{"rig": "g1"}'}, **kwargs)
    d = writer.add_topic('/whiskers/deflection', DEFLECTION, offered_qos_profiles=QOS)
    c = writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock', offered_qos_profiles=QOS)
    for i in range(n):
        stamp = T0 + i * 1_000_000
        writer.write(d, stamp, deflection(i), publish_time_ns=stamp - 10, sequence=i)
        writer.write(c, T0 + i * 1_000_000, clock(i))
    return writer


def test_round_trip_through_open_bag(tmp_path):
    meta = write_bag(tmp_path / 'bag').close()
    assert meta.message_count == 1000 and meta.starting_time_ns == T0 and meta.duration_ns == 499_000_000
    bag = open_bag(tmp_path / 'bag')
    assert bag.metadata == meta
    assert bag.metadata.custom_data == {'seed': '7', 'config': '{"rig": "g1"}'}
    assert bag.topics['/whiskers/deflection'].offered_qos_profiles == QOS
    assert bag.topics['/whiskers/deflection'].type_description_hash.startswith('RIHS01_')
    msgs = list(bag.messages(['/whiskers/deflection']))
    assert [m.data for m in msgs] == [deflection(i) for i in range(500)]
    assert [m.log_time for m in msgs] == [T0 + i * 1_000_000 for i in range(500)]
    assert bag.decode(msgs[3]).first_sample_index == 3
    later = list(bag.messages(start_ns=T0 + 400_000_000))
    assert len(later) == 200 and later[0].log_time == T0 + 400_000_000


def test_independent_readers_read_every_message(tmp_path):
    write_bag(tmp_path / 'bag').close()
    with AnyReader([tmp_path / 'bag'], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        seen = [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()]
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert len(seen) == 1000
    indices = [m.first_sample_index for t, m in seen if t == '/whiskers/deflection']
    assert indices == list(range(500))
    assert qos['/clock'][0].depth == 0 and qos['/clock'][0].reliability.name == 'RELIABLE'

    with (tmp_path / 'bag' / 'bag_0.mcap').open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        decoded = [(ch.topic, msg) for _, ch, _, msg in reader.iter_decoded_messages()]
        raw = [m for _, ch, m in reader.iter_messages(topics=['/whiskers/deflection'])]
        records = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    assert header.profile == 'ros2'
    assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
    assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
    keys = {'offered_qos_profiles', 'topic_type_hash'}
    assert all(set(c.metadata) == keys for c in summary.channels.values())
    assert all(c.compression == 'zstd' for c in summary.chunk_indexes)
    assert len(decoded) == 1000 and decoded[-1][1].clock.nanosec == 499_000_000
    # The writer's publish times and publisher sequence numbers, read by the mcap library.
    assert raw[3].publish_time == T0 + 3_000_000 - 10 and raw[3].sequence == 3
    final = yaml.safe_load(records[-1].metadata['serialized_metadata'])
    assert final['message_count'] == 1000 and final['custom_data']['seed'] == '7'


def test_existing_path_is_never_overwritten(tmp_path):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'keep.txt').write_text('precious')
    with pytest.raises(FileExistsError, match=f'{tmp_path}/bag already exists'):
        BagWriter(tmp_path / 'bag')
    assert (tmp_path / 'bag' / 'keep.txt').read_text() == 'precious'


def test_split_by_duration_and_size(tmp_path):
    meta = write_bag(tmp_path / 'dur', max_file_duration_ns=100_000_000).close()
    assert [f.path for f in meta.files] == [f'dur_{i}.mcap' for i in range(5)]
    assert [f.message_count for f in meta.files] == [200] * 5
    assert meta.files[1].starting_time_ns == T0 + 100_000_000 and meta.files[1].duration_ns == 99_000_000
    assert [m.data for m in read_all(tmp_path / 'dur', ['/whiskers/deflection'])] == [deflection(i) for i in range(500)]
    meta = write_bag(tmp_path / 'size', n=3000, max_file_size_bytes=40_000, chunk_size=8_000).close()
    assert len(meta.files) >= 3
    sizes = [(tmp_path / 'size' / f.path).stat().st_size for f in meta.files]
    assert max(sizes) < 40_000 + 20_000  # limit plus at most one chunk and the summary
    assert sum(f.message_count for f in meta.files) == 6000 == len(read_all(tmp_path / 'size'))


def test_killed_writer_is_recovered_by_reindex(tmp_path):
    """A writer that never closes leaves flushed chunks; reindex rebuilds metadata and repairs the file."""
    writer = write_bag(tmp_path / 'bag', n=300)
    writer.flush()  # what the flush period guarantees at least every flush_period_s
    flushed = (tmp_path / 'bag' / 'bag_0.mcap').stat().st_size
    for i in range(300, 320):  # in the open chunk only: lost on a kill
        writer.write(0, T0 + i * 1_000_000, deflection(i))
    killed = tmp_path / 'killed'
    shutil.copytree(tmp_path / 'bag', killed)  # the state a SIGKILL leaves on disk
    assert not file_is_complete(killed / 'bag_0.mcap')
    with pytest.raises(BagError, match='no metadata.yaml.*bag_reindex'):
        open_bag(killed)
    (killed / 'metadata.yaml').write_text(writer.metadata.dumps())
    with pytest.raises(BagError, match='bag_0.mcap: truncated MCAP file'):
        open_bag(killed)
    (killed / 'metadata.yaml').unlink()
    scan = scan_mcap(killed / 'bag_0.mcap')
    assert not scan.complete and scan.message_count == 600 and scan.rosbag2['custom_data']['seed'] == '7'

    meta = reindex(killed, log=lambda _: None)
    assert meta.message_count == 600 and meta.topics[0].message_count == 300
    assert meta.custom_data == {'seed': '7', 'config': '{"rig": "g1"}'}
    assert meta.starting_time_ns == T0 and meta.duration_ns == 299_000_000
    assert file_is_complete(killed / 'bag_0.mcap')
    assert [m.data for m in read_all(killed, ['/whiskers/deflection'])] == [deflection(i) for i in range(300)]
    with AnyReader([killed]) as reader:
        assert sum(1 for _ in reader.messages()) == 600
    writer.close()
    assert flushed > 0


def test_truncation_anywhere_recovers_a_prefix(tmp_path):
    """Cut a finished file at many offsets: reindex always yields a prefix of the messages, in order."""
    write_bag(tmp_path / 'bag', n=400, chunk_size=4_000).close()
    source = (tmp_path / 'bag' / 'bag_0.mcap').read_bytes()
    expected = read_all(tmp_path / 'bag')
    previous = -1
    for fraction in (0.05, 0.2, 0.45, 0.7, 0.9, 0.999):
        cut = tmp_path / f'cut{fraction}'
        cut.mkdir()
        (cut / 'cut_0.mcap').write_bytes(source[: int(len(source) * fraction)])
        meta = reindex(cut, log=lambda _: None)
        got = read_all(cut)
        assert [m.data for m in got] == [m.data for m in expected[: len(got)]]
        assert meta.message_count == len(got) >= previous
        previous = len(got)
    assert previous == 800  # cut inside the summary section: nothing lost


def test_reindex_cli_reports_errors(tmp_path, capsys):
    assert reindex_main([str(tmp_path / 'missing')]) == 1
    assert 'not a bag directory' in capsys.readouterr().err
    (tmp_path / 'empty').mkdir()
    assert reindex_main([str(tmp_path / 'empty')]) == 1
    assert 'no .mcap files' in capsys.readouterr().err


def test_open_bag_names_the_problem(tmp_path):
    with pytest.raises(BagError, match=f'{tmp_path}/nope: no such bag'):
        open_bag(tmp_path / 'nope')
    (tmp_path / 'dir').mkdir()
    with pytest.raises(BagError, match='not a rosbag2 bag directory'):
        open_bag(tmp_path / 'dir')
    (tmp_path / 'text.mcap').write_text('hello, world')
    with pytest.raises(BagError, match='text.mcap: not an MCAP file'):
        open_bag(tmp_path / 'text.mcap')
    write_bag(tmp_path / 'bag', n=10).close()
    single = open_bag(tmp_path / 'bag' / 'bag_0.mcap')
    assert single.metadata.message_count == 20 and len(list(single.messages())) == 20
    meta_path = tmp_path / 'bag' / 'metadata.yaml'
    text = meta_path.read_text()
    meta_path.write_text(text.replace('storage_identifier: mcap', 'storage_identifier: sqlite3'))
    with pytest.raises(BagError, match="storage 'sqlite3' is not supported"):
        open_bag(tmp_path / 'bag')
    meta_path.write_text(text.replace('message_count: 20', 'message_count: 21', 2))
    with pytest.raises(BagError, match='holds 20 messages but metadata.yaml says 21'):
        open_bag(tmp_path / 'bag')
    meta_path.write_text(text)
    (tmp_path / 'bag' / 'bag_0.mcap').unlink()
    with pytest.raises(BagError, match='bag_0.mcap: listed in metadata.yaml but missing'):
        open_bag(tmp_path / 'bag')


def test_decoded_payloads_match_rclpy(tmp_path):
    write_bag(tmp_path / 'bag', n=3).close()
    msg = deserialize_message(read_all(tmp_path / 'bag', ['/whiskers/deflection'])[2].data, WhiskerDeflection)
    assert msg.first_sample_index == 2 and list(msg.hall_y) == [0.25, 0.0]
    assert msg.header.stamp.nanosec == 2_000_000


def test_decode_uses_the_definitions_the_bag_recorded(tmp_path):
    """A type this workspace does not have (a message of another version or package) decodes
    from the definition its bag recorded, and the project's types still decode beside it."""
    definition = 'float64 value\nstring label\nint32[] counts\n'
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(definition, 'old_pkg/msg/Reading'))
    reading = store.types['old_pkg/msg/Reading'](value=1.5, label='left', counts=np.array([3, 4], dtype=np.int32))
    with BagWriter(tmp_path / 'bag') as writer:
        old = writer.add_topic('/reading', 'old_pkg/msg/Reading', definition=definition)
        new = writer.add_topic('/whiskers/deflection', DEFLECTION)
        writer.write(old, T0, bytes(store.serialize_cdr(reading, 'old_pkg/msg/Reading')))
        writer.write(new, T0 + 1, deflection(5))
    bag = open_bag(tmp_path / 'bag')
    first, second = bag.messages()
    decoded = bag.decode(first)
    assert (decoded.value, decoded.label, decoded.counts.tolist()) == (1.5, 'left', [3, 4])
    assert bag.decode(second).first_sample_index == 5


def test_custom_data_set_while_recording_survives_a_kill(tmp_path):
    """set_custom_data writes a rosbag2 record at once: a killed writer's bag keeps it after reindex."""
    writer = write_bag(tmp_path / 'bag', n=200)
    writer.set_custom_data('variability', '{"session_seed": 4}')
    for i in range(200, 220):  # in the open chunk only: lost on a kill
        writer.write(0, T0 + i * 1_000_000, deflection(i))
    killed = tmp_path / 'killed'
    shutil.copytree(tmp_path / 'bag', killed)  # the state a SIGKILL leaves on disk
    meta = reindex(killed, log=lambda _: None)
    assert meta.custom_data == {'seed': '7', 'config': '{"rig": "g1"}', 'variability': '{"session_seed": 4}'}
    writer.set_custom_data('variability', '{"session_seed": 5}')  # the latest value wins
    assert writer.close().custom_data['variability'] == '{"session_seed": 5}'
    assert open_bag(tmp_path / 'bag').metadata.custom_data['variability'] == '{"session_seed": 5}'
    (tmp_path / 'bag' / 'metadata.yaml').unlink()
    assert reindex(tmp_path / 'bag', log=lambda _: None).custom_data['variability'] == '{"session_seed": 5}'
