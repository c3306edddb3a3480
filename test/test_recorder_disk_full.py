"""The recorder node on a disk that fills up (a real 2 MiB tmpfs), fed by a real publisher.

It stops with exit code 1 and one error line that says what was written and how to recover,
without a traceback, and after ``bag_reindex`` (once there is space) the bag holds a gap-free
prefix of what was published.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from ros_harness import wait_until

from whisker_bringup.bag import open_bag
from whisker_bringup.bag.reindex import reindex
from whisker_common.qos import SENSOR_STREAM
from whisker_interfaces.msg import WhiskerDeflection


def test_recorder_on_a_full_disk_stops_in_one_line_and_leaves_a_readable_bag(graph, probe, small_disk, tmp_path):
    bag = small_disk / 'bag'
    recorder = graph.start(
        'whisker_bringup',
        'recorder',
        args=[str(bag)],
        params={
            'topics': ['whiskers/deflection'],
            'flush_period_s': 0.05,
            'chunk_size_bytes': 16384,
            'compression': 'none',
        },
    )
    pub = probe.publisher(WhiskerDeflection, 'whiskers/deflection', SENSOR_STREAM)
    assert wait_until(lambda: pub.get_subscription_count() >= 1, timeout=60), recorder.output()
    rng = np.random.default_rng(0)
    msg = WhiskerDeflection(whisker_names=['r0w0'], sample_period=0.001, num_samples=500)
    sent = 0
    while recorder.alive() and sent < 2000:  # 8 kB each: the 2 MiB disk fills after ~250
        msg.first_sample_index = sent
        msg.hall_x = rng.normal(size=500).tolist()
        msg.hall_y = rng.normal(size=500).tolist()
        pub.publish(msg)
        sent += 1
        if sent % 50 == 0:
            pub.wait_for_all_acked()
    assert recorder.process.wait(timeout=60) == 1, recorder.output()
    out = recorder.output()
    assert 'Traceback' not in out, out
    errors = [line for line in out.splitlines() if 'No space left on device' in line]
    assert len(errors) == 1 and f'run "bag_reindex {bag}" after freeing space' in errors[0], out

    copy = tmp_path / 'copy'
    shutil.copytree(bag, copy)
    reindex(copy, log=lambda _: None)
    got = [m.first_sample_index for m in _read(copy)]
    assert 0 < len(got) < sent and got == list(range(len(got)))


def _read(bag: Path) -> list[WhiskerDeflection]:
    from rclpy.serialization import deserialize_message

    return [deserialize_message(m.data, WhiskerDeflection) for m in open_bag(bag).messages(['/whiskers/deflection'])]
