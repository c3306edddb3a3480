"""The experiment runs on a real Ray cluster: a head started on 127.0.0.1 for this module, joined by
address, gives the same shard data as the local process pool; the cluster is stopped afterwards,
also when a test fails."""

from __future__ import annotations

import os
import secrets
import shutil
import socket
import subprocess
from pathlib import Path

import pytest

from whisker_bringup.experiments import cli, evans2010
from whisker_bringup.experiments.engines import RayExecutor
from whisker_bringup.experiments.pipeline import run_experiment

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture(scope='module')
def ray_head():
    ray_cli = shutil.which('ray')
    if ray_cli is None:
        pytest.fail('the ray command is not installed (requirements/tools.txt)')
    port = _free_port()
    # Ray authenticates every connection with a shared token: one for this cluster, known to this
    # process (the driver) and to the head through the environment.
    previous = os.environ.get('RAY_AUTH_TOKEN')
    os.environ['RAY_AUTH_TOKEN'] = secrets.token_hex(32)
    start = [
        ray_cli,
        'start',
        '--head',
        '--node-ip-address=127.0.0.1',
        f'--port={port}',
        '--num-cpus=2',
        '--include-dashboard=false',
        '--disable-usage-stats',
    ]
    try:
        result = subprocess.run(start, capture_output=True, text=True, timeout=180)
        assert result.returncode == 0, result.stdout + result.stderr
        yield f'127.0.0.1:{port}'
    finally:
        subprocess.run([ray_cli, 'stop', '--force'], capture_output=True, timeout=120)
        if previous is None:
            os.environ.pop('RAY_AUTH_TOKEN', None)
        else:
            os.environ['RAY_AUTH_TOKEN'] = previous


def _shard_data(shard: Path) -> dict:
    """What a shard holds: every trial array (to the bit), every bag message (topic, log time and
    every field), and the provenance less its creation time (the one field that says when it was
    written)."""
    import json

    import numpy as np

    from whisker_bringup.bag import open_bag, read_all

    with np.load(shard / evans2010.SHARD_FILE, allow_pickle=False) as records:
        arrays = {k: records[k].tobytes() for k in records.files if k != 'metadata'}
        meta = json.loads(str(records['metadata']))
    meta.pop('created', None)
    from rclpy.serialization import deserialize_message

    from whisker_bringup.bag.rosqos import message_class

    bag = open_bag(shard)
    types = {t.name: message_class(t.type) for t in bag.metadata.topics}
    # Compared as messages: rclpy leaves the CDR padding bytes unspecified, so two processes
    # serialise equal messages to bytes that may differ in the padding.
    messages = [
        (m.topic, m.log_time, deserialize_message(m.data, types[m.topic])) for m in read_all(shard, list(types))
    ]
    custom = {k: v for k, v in bag.metadata.custom_data.items() if k != 'created'}
    return {'arrays': arrays, 'provenance': meta, 'messages': messages, 'custom_data': custom}


def test_ray_cluster_runs_the_same_shards_as_the_local_pool(ray_head, tmp_path):
    local = run_experiment(
        'evans2010',
        quick=True,
        bags=tmp_path / 'local',
        out=tmp_path / 'out_local',
        jobs=2,
        max_runs=2,
        analyse=False,
        progress=False,
    )
    executor = RayExecutor(address=ray_head)
    try:
        assert executor.cluster_cpus == 2
        remote = run_experiment(
            'evans2010',
            quick=True,
            bags=tmp_path / 'ray',
            out=tmp_path / 'out_ray',
            executor=executor,
            max_runs=2,
            analyse=False,
            progress=False,
        )
    finally:
        executor.shutdown()
    assert sorted(local.execution.executed) == sorted(remote.execution.executed) == ['shard_00', 'shard_01']
    for shard in ('shard_00', 'shard_01'):
        a, b = _shard_data(tmp_path / 'local' / shard), _shard_data(tmp_path / 'ray' / shard)
        assert a['messages'] and a['arrays']
        assert a == b, shard


def test_engine_options_are_checked_in_one_line(capsys):
    assert cli.main(['evans2010', '--quick', '--address', 'auto']) == 2
    assert '--address is for --engine ray' in capsys.readouterr().err
    assert cli.main(['evans2010', '--quick', '--engine', 'ray', '--executor', 'x:y']) == 2
    assert 'exclude each other' in capsys.readouterr().err
