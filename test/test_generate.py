"""`generate`: a dataset specification -> labelled bags and their index (small specs, seconds).

The tiny specifications of config/generate/ are generated once per module (2 G1 bags of 2 whisks,
2 stage trials): the index's labels agree with what the bags hold (the G1 bags' /sim/ground_truth,
the trial bags' labels), a second call resumes without redoing anything, bad specifications stop
with one line naming the field and write nothing, and failing shards are retried, then named.
"""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import pytest
import yaml
from rclpy.serialization import deserialize_message

from whisker_bringup.bag import open_bag
from whisker_bringup.bag.rosqos import message_class
from whisker_bringup.experiments import generate
from whisker_bringup.experiments.runner import DONE_MARKER

pytestmark = pytest.mark.timeout(120)

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / 'src/whisker_bringup/config/generate'


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = generate.main([*argv, '--jobs', '1', '--no-progress'])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _index(out: Path) -> list[dict[str, str]]:
    with (out / generate.INDEX_CSV).open() as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope='module')
def g1_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('generate') / 'g1'
    assert generate.main([str(SPECS / 'tiny.yaml'), '--out', str(out), '--jobs', '1', '--no-progress']) == 0
    return out


def test_g1_index_labels_match_the_ground_truth_in_each_bag(g1_dataset: Path) -> None:
    rows = _index(g1_dataset)
    assert [r['position_index'] for r in rows] == ['0', '1']
    assert {r['object'] for r in rows} == {'hemicylinder_50'} and {r['rig'] for r in rows} == {'g1'}
    listed = json.loads((g1_dataset / generate.INDEX_JSON).read_text())
    assert [s['run'] for s in listed['shards']] == [r['run'] for r in rows]
    assert listed['spec']['whisks'] == 2
    heads = []
    for row in rows:
        bag = open_bag(g1_dataset / row['bag'])
        counts = {t.name: t.message_count for t in bag.metadata.topics}
        assert counts['/whisk/cycle'] == 3 * 2  # start, protraction end and end of each of the 2 whisks
        truth_type = message_class('whisker_interfaces/msg/GroundTruth')
        truths = [deserialize_message(m.data, truth_type) for m in bag.messages(['/sim/ground_truth'])]
        assert truths
        head = (float(row['head_in_object_x']), float(row['head_in_object_y']), float(row['head_in_object_z']))
        for msg in truths:
            assert msg.object_name == row['object'] == 'hemicylinder_50'
            assert msg.object_diameter == pytest.approx(float(row['object_diameter']))
            where = (msg.head_in_object.x, msg.head_in_object.y, msg.head_in_object.z)
            assert where == pytest.approx(head, abs=1e-6)
        heads.append(head)
        custom = bag.metadata.custom_data
        assert custom['experiment'] == 'generate' and custom['run'] == row['run']
        assert custom['seed'] == row['noise_seed']
        assert json.loads(custom['variability'])['session_seed'] == int(row['session_seed'])
        assert yaml.safe_load(custom['run_params'])['offset'] == [float(row[f'offset_{a}']) for a in 'xyz']
    # The second position is 4 mm further toward -x, and the ground truth says so.
    assert heads[1][0] - heads[0][0] == pytest.approx(-0.004, abs=1e-6)
    assert rows[0]['noise_seed'] != rows[1]['noise_seed']


def test_a_second_call_resumes_and_redoes_nothing(g1_dataset: Path, capsys: pytest.CaptureFixture[str]) -> None:
    markers = {p: p.read_text() for p in sorted(g1_dataset.glob(f'bags/*/{DONE_MARKER}'))}
    index = (g1_dataset / generate.INDEX_CSV).read_text()
    code, out, _ = _run(capsys, str(SPECS / 'tiny.yaml'), '--out', str(g1_dataset))
    assert code == 0
    assert '0 shard(s) executed, 2 already finished' in out
    assert {p: p.read_text() for p in sorted(g1_dataset.glob(f'bags/*/{DONE_MARKER}'))} == markers
    assert (g1_dataset / generate.INDEX_CSV).read_text() == index


def test_stage_spec_gives_trial_bags_with_labels(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(capsys, str(SPECS / 'tiny_stage.yaml'), '--out', str(tmp_path))
    assert code == 0, err
    rows = _index(tmp_path)
    assert [(r['direction'], r['rig'], r['object']) for r in rows] == [('1', 'stage', 'pole'), ('-1', 'stage', 'pole')]
    for row in rows:
        bag = open_bag(tmp_path / row['bag'])
        (trial,) = json.loads(bag.metadata.custom_data['trials'])
        assert trial['radial_distance'] == pytest.approx(float(row['radial_distance'])) == pytest.approx(0.12)
        assert trial['speed'] == pytest.approx(float(row['speed']))
        assert trial['direction'] == int(row['direction'])
        assert trial['onset_index'] == int(row['onset_index']) and trial['seed'] == int(row['noise_seed'])
        assert row['contact'] == 'True'  # the pole meets the whisker at 120 mm
        counts = {t.name: t.message_count for t in bag.metadata.topics}
        assert counts['/mi/contact'] == 1 and counts['/whiskers/deflection'] == 150  # 1.5 s, 10 per message
        assert float(row['object_diameter']) > 0


def _write(tmp_path: Path, **fields: object) -> Path:
    base = yaml.safe_load((SPECS / 'tiny.yaml').read_text())
    base.update(fields)
    path = tmp_path / 'spec.yaml'
    path.write_text(yaml.safe_dump(base))
    return path


@pytest.mark.parametrize(
    ('fields', 'named'),
    [
        ({'objects': ['hemicylinder_50', 'cube']}, "'objects[1]'"),
        ({'positions': {'x': [0.01, 0.0, 0.001]}}, "'positions.x'"),
        ({'positions': []}, "'positions'"),
        ({'sessions': -1}, "'sessions'"),
        ({'seeds': 0}, "'seeds'"),
        ({'whisks': -3}, "'whisks'"),
        ({'colour': 'red'}, "'colour'"),
        ({'rig': 'arm'}, "'rig'"),
        ({'protocol': {'duration': 1.0}}, "'protocol'"),  # a stage field in a G1 spec
        ({'profile': 'perfect'}, "'profile'"),
        ({'rows': 7}, "'rows'"),
    ],
)
def test_bad_specs_stop_with_one_line_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], fields: dict, named: str
) -> None:
    spec = _write(tmp_path, **fields)
    out = tmp_path / 'out'
    code, _, err = _run(capsys, str(spec), '--out', str(out))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], err
    assert not out.exists()


def test_empty_stage_grid_and_the_console_script(tmp_path: Path) -> None:
    spec = tmp_path / 'stage.yaml'
    data = yaml.safe_load((SPECS / 'tiny_stage.yaml').read_text())
    data['positions']['speed_count'] = 0
    spec.write_text(yaml.safe_dump(data))
    exe = ROOT / 'ros2_ws/install/whisker_bringup/lib/whisker_bringup/generate'
    proc = subprocess.run([str(exe), str(spec), '--out', str(tmp_path / 'out')], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count('\n') == 1 and "'positions.speed_count'" in proc.stderr
    assert not (tmp_path / 'out').exists()


def test_failing_shards_are_retried_then_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    attempts: list[str] = []

    def flaky(spec, run_dir, context):  # noqa: ANN001, ANN202 - a worker
        attempts.append(spec.name)
        Path(run_dir).mkdir()  # a half-written shard: emptied before the next attempt
        if spec.params['position_index'] == 1 or attempts.count(spec.name) == 1:
            raise RuntimeError(f'simulated failure of {spec.name}')
        return {'labels': {}}

    monkeypatch.setattr(generate, 'run_shard', flaky)
    code, _, err = _run(capsys, str(SPECS / 'tiny.yaml'), '--out', str(tmp_path), '--retries', '1')
    assert code == 1
    # The first shard failed once and then succeeded; the second failed on both attempts.
    assert attempts.count('hemicylinder_50_p0_s0_k0') == 2 and attempts.count('hemicylinder_50_p1_s0_k0') == 2
    assert 'hemicylinder_50_p1_s0_k0: RuntimeError: simulated failure of hemicylinder_50_p1_s0_k0' in err
    assert 'hemicylinder_50_p0_s0_k0:' not in err
    assert (tmp_path / 'bags/hemicylinder_50_p0_s0_k0' / DONE_MARKER).is_file()
    assert not (tmp_path / generate.INDEX_CSV).exists()
