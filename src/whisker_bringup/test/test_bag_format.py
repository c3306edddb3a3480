"""Unit tests of the ROS-free bag format pieces: QoS mapping, metadata.yaml, schema text, type hash."""

from __future__ import annotations

import json

import pytest
import yaml

from whisker_bringup.bag.metadata import BagError, BagMetadata, FileInformation, TopicMetadata
from whisker_bringup.bag.msgdef import (
    SEPARATOR,
    interface_file,
    message_definition,
    split_type_name,
    type_hash,
)
from whisker_bringup.bag.qos import (
    INFINITE_NS,
    dump_qos_list,
    duration_from_rosbag2,
    duration_to_rosbag2,
    load_qos_list,
    make_qos,
    qos_from_rosbag2,
    qos_mappings,
)
from whisker_bringup.bag.selection import TopicSelection, is_hidden


def test_infinite_duration_is_rmw_duration_infinite():
    assert duration_to_rosbag2(INFINITE_NS) == (9223372036, 854775807)
    assert duration_to_rosbag2(1_500_000_001) == (1, 500_000_001)
    assert duration_from_rosbag2({'sec': 1, 'nsec': 500_000_001}) == 1_500_000_001
    # Foxy-era Fast DDS infinity reads back as infinity.
    assert duration_from_rosbag2({'sec': 2147483647, 'nsec': 4294967295}) == INFINITE_NS
    with pytest.raises(ValueError, match='negative'):
        duration_to_rosbag2(-1)


def test_v8_integer_policies_normalise_to_v9_names():
    v8 = {
        'history': 1,
        'depth': 7,
        'reliability': 2,
        'durability': 1,
        'deadline': {'sec': 0, 'nsec': 5},
        'lifespan': {'sec': 3, 'nsec': 0},
        'liveliness': 3,
        'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
        'avoid_ros_namespace_conventions': False,
    }
    q = qos_from_rosbag2(v8)
    assert (q.history.name, q.depth, q.reliability.name, q.durability.name, q.liveliness.name) == (
        'KEEP_LAST',
        7,
        'BEST_EFFORT',
        'TRANSIENT_LOCAL',
        'MANUAL_BY_TOPIC',
    )
    assert q.deadline == (0, 5) and q.lifespan == (3, 0)
    # The v9 names of the same profile read back to the same profile.
    assert qos_from_rosbag2(qos_mappings([q])[0]) == q
    # Older recorders' infinity reads as rosbag2's.
    legacy = qos_from_rosbag2({**v8, 'lifespan': {'sec': 2147483647, 'nsec': 4294967295}})
    assert legacy.lifespan == (9223372036, 854775807)
    with pytest.raises(ValueError, match='reliability 9'):
        qos_from_rosbag2({**v8, 'reliability': 9})
    with pytest.raises(ValueError, match='unknown QoS durability'):
        make_qos(durability='sticky')


def test_channel_qos_text_is_yaml_cpp_block_style():
    text = dump_qos_list([make_qos(history='unknown', depth=0)])
    lines = text.split('\n')
    assert lines[0] == '- history: unknown'
    assert lines[1] == '  depth: 0'
    assert '  deadline:' in lines and '    sec: 9223372036' in lines and '    nsec: 854775807' in lines
    assert lines[-1] == '  avoid_ros_namespace_conventions: false'
    assert not text.endswith('\n')
    assert dump_qos_list([]) == '[]'
    assert load_qos_list(text) == [make_qos(history='unknown', depth=0)]
    assert load_qos_list('') == [] and load_qos_list(None) == []


def _metadata() -> BagMetadata:
    q = make_qos(depth=5000)
    return BagMetadata(
        topics=[
            TopicMetadata(
                '/a',
                'std_msgs/msg/String',
                offered_qos_profiles=[q],
                message_count=3,
                type_description_hash='RIHS01_' + '0' * 64,
            ),
            TopicMetadata('/b', 'std_msgs/msg/String', offered_qos_profiles=[q], message_count=4),
        ],
        files=[FileInformation('x_0.mcap', 100, 50, 5), FileInformation('x_1.mcap', 160, 40, 2)],
        starting_time_ns=100,
        duration_ns=100,
        custom_data={'seed': '1'},
    )


def test_metadata_yaml_layout_and_round_trip():
    meta = _metadata()
    data = yaml.safe_load(meta.dumps())
    info = data['rosbag2_bagfile_information']
    assert list(info) == [
        'version',
        'storage_identifier',
        'duration',
        'starting_time',
        'message_count',
        'topics_with_message_count',
        'compression_format',
        'compression_mode',
        'relative_file_paths',
        'files',
        'custom_data',
        'ros_distro',
    ]
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap' and info['ros_distro'] == 'jazzy'
    assert info['message_count'] == 7
    assert info['relative_file_paths'] == ['x_0.mcap', 'x_1.mcap']
    topic = info['topics_with_message_count'][0]
    assert topic['message_count'] == 3
    assert topic['topic_metadata']['offered_qos_profiles'][0]['depth'] == 5000
    assert info['files'][1] == {
        'path': 'x_1.mcap',
        'starting_time': {'nanoseconds_since_epoch': 160},
        'duration': {'nanoseconds': 40},
        'message_count': 2,
    }
    assert '*id' not in meta.dumps() and '&id' not in meta.dumps()  # no YAML aliases
    assert BagMetadata.from_yaml(data) == meta
    empty = BagMetadata(files=[FileInformation('x_0.mcap')])
    assert 'custom_data: ~' in empty.dumps()


def test_metadata_errors_name_the_file(tmp_path):
    with pytest.raises(BagError, match=f'{tmp_path}/metadata.yaml: no metadata.yaml'):
        BagMetadata.read(tmp_path)
    (tmp_path / 'metadata.yaml').write_text('rosbag2_bagfile_information:\n  version: 9\n')
    with pytest.raises(BagError, match='metadata.yaml: malformed rosbag2 metadata'):
        BagMetadata.read(tmp_path)
    (tmp_path / 'metadata.yaml').write_text('just: text\n')
    with pytest.raises(BagError, match='not a rosbag2 metadata file'):
        BagMetadata.read(tmp_path)
    (tmp_path / 'metadata.yaml').write_text(_metadata().dumps().replace('version: 9', 'version: 12'))
    with pytest.raises(BagError, match='version 12 is newer'):
        BagMetadata.read(tmp_path)


def test_schema_text_follows_rosbag2_layout():
    """Clock depends on builtin_interfaces/Time: root text, separator, MSG line, dependency text."""
    clock = interface_file('rosgraph_msgs/msg/Clock', '.msg').read_text()
    time = interface_file('builtin_interfaces/msg/Time', '.msg').read_text()
    assert message_definition('rosgraph_msgs/msg/Clock') == (
        clock + '\n' + SEPARATOR + 'MSG: builtin_interfaces/Time\n' + time
    )
    assert len(SEPARATOR) == 81
    # Header and Time appear once each, Header (a direct dependency) before Time (its dependency).
    text = message_definition('whisker_interfaces/msg/WhiskerDeflection')
    assert text.count('MSG: std_msgs/Header\n') == 1 and text.count('MSG: builtin_interfaces/Time\n') == 1
    assert text.index('MSG: std_msgs/Header') < text.index('MSG: builtin_interfaces/Time')
    string = interface_file('std_msgs/msg/String', '.msg').read_text()
    assert message_definition('std_msgs/msg/String') == string


def test_type_hash_comes_from_the_type_description():
    path = interface_file('std_msgs/msg/String', '.json')
    expected = json.loads(path.read_text())['type_hashes'][0]['hash_string']
    assert type_hash('std_msgs/msg/String') == expected
    assert expected.startswith('RIHS01_') and len(expected) == 7 + 64
    assert split_type_name('std_msgs/Header') == ('std_msgs', 'msg', 'Header')
    with pytest.raises(ValueError, match='not a ROS message type name'):
        split_type_name('Header')


def test_topic_selection():
    every = TopicSelection.from_parameters([''], '', '^/rosout$')
    assert every('/a') and not every('/rosout') and not every('/_hidden/x')
    some = TopicSelection.from_parameters(['/a', '/_x'], '^/whiskers/', '')
    assert some('/a') and some('/_x') and some('/whiskers/deflection') and not some('/b')
    assert is_hidden('/ns/_private') and not is_hidden('/ns/public')
    with pytest.raises(ValueError, match='parameter regex is not a valid regular expression'):
        TopicSelection.from_parameters([], '(', '')
