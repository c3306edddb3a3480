"""`experiment evans2010 --quick` end to end: trial shards with provenance, resume, and the report with
the paper's trends (template classification far above chance, worse with fewer templates)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml

from whisker_bringup.experiments import evans2010
from whisker_bringup.experiments.pipeline import run_experiment
from xy_stage.trial import load_records

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1500)]


@pytest.fixture(scope='module')
def quick(tmp_path_factory: pytest.TempPathFactory) -> dict:
    base = tmp_path_factory.mktemp('evans2010')
    bags, out = base / 'bags', base / 'out'
    first = run_experiment('evans2010', quick=True, bags=bags, out=out, jobs=2, max_runs=3, progress=False)
    second = run_experiment('evans2010', quick=True, bags=bags, out=out, jobs=2, progress=False)
    return {'first': first, 'second': second, 'bags': bags}


def test_resume_skips_finished_shards(quick: dict) -> None:
    first, second = quick['first'].execution, quick['second'].execution
    assert sorted(first.executed) == ['shard_00', 'shard_01', 'shard_02'] and quick['first'].report is None
    assert second.skipped == ['shard_00', 'shard_01', 'shard_02'] and len(second.executed) == 9
    assert not set(second.executed) & set(first.executed) and not second.discarded


def test_shards_hold_every_trial_with_provenance(quick: dict) -> None:
    config = quick['second'].config
    specs = evans2010.trial_specs(config)
    records, meta = load_records(quick['bags'] / 'shard_05' / evans2010.SHARD_FILE)
    first = 5 * config['trials_per_shard']
    expected = specs[first : first + len(records)]
    assert [(r.radial_distance, r.speed, r.direction, r.seed) for r in records] == [
        (s.radial_distance, s.speed, s.direction, s.seed) for s in expected
    ]
    assert records[0].hall.shape == (4000, 2)
    assert meta['seed'] == str(config['seed']) and meta['run'] == 'shard_05'
    assert yaml.safe_load(meta['config']) == config
    assert meta['code_version'] == quick['second'].code['code_version']  # shard_05 ran in the second call
    assert meta['code_commit'] == quick['second'].code['code_commit']
    assert yaml.safe_load(meta['run_params'])['trial_seeds'] == [s.seed for s in expected]
    # shard_05 is the last shard of the first session (repeat 0) of the realistic robot.
    variability = json.loads(meta['variability'])
    assert variability['profile'] == 'realistic' and {r.repeat for r in records} == {0}
    assert variability['session_seed'] == evans2010.plan_runs(config)[5].params['session_seed']
    assert variability['session_seed'] != evans2010.plan_runs(config)[6].params['session_seed']


def test_each_shard_is_a_bag_of_its_trial_windows(quick: dict) -> None:
    """An independent reader (rosbags) reads shard_05 as a rosbag2 bag: the watched whisker's
    stream of every trial (unmirrored), the pole pose, the MI onsets, the provenance."""
    from ros_harness import project_typestore
    from rosbags.highlevel import AnyReader

    from whisker_perception import templates, training
    from whisker_sim.config import load_robot_config

    shard = quick['bags'] / 'shard_05'
    records, meta = load_records(shard / evans2010.SHARD_FILE)
    typestore = project_typestore()
    with AnyReader([shard], default_typestore=typestore) as reader:
        by_topic: dict[str, list] = {}
        for connection, log_time, raw in reader.messages():
            by_topic.setdefault(connection.topic, []).append((log_time, reader.deserialize(raw, connection.msgtype)))
    assert len(by_topic['/whiskers/deflection']) == len(by_topic['/xy_stage/pose']) == 400 * len(records)
    assert len(by_topic['/mi/contact']) == sum(r.onset_index >= 0 for r in records) > 0
    bag_meta = yaml.safe_load((shard / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['custom_data']
    for key in ('seed', 'config', 'code_version', 'code_commit', 'run_params', 'variability'):
        assert bag_meta[key] == meta[key], key
    labels = json.loads(bag_meta['trials'])
    assert [(t['radial_distance'], t['speed'], t['direction']) for t in labels] == [
        (r.radial_distance, r.speed, r.direction) for r in records
    ]
    # Continuous 1 kHz samples within each trial; log time is the batch's last sample.
    msgs = [m for _, m in by_topic['/whiskers/deflection']]
    index = np.concatenate([m.first_sample_index + np.arange(m.num_samples) for m in msgs])
    assert np.all(np.diff(index) >= 1) and np.sum(np.diff(index) > 1) == len(records) - 1
    assert all(
        t == (m.first_sample_index + m.num_samples) * 1_000_000 for t, m in by_topic['/whiskers/deflection'][:50]
    )
    hall = np.column_stack([np.concatenate([m.hall_x for m in msgs]), np.concatenate([m.hall_y for m in msgs])])
    quantisation = load_robot_config().stage_rig.hall.quantisation
    ok_plus = ok_minus = 0
    for k, rec in enumerate(records):
        stream = hall[k * 4000 : (k + 1) * 4000]
        if rec.direction > 0:
            assert np.array_equal(stream, rec.hall)
            ok_plus += 1
        else:
            # The record is mirrored about the quantised resting output; the bag is not.
            rest_q = np.round(rec.resting[0] / quantisation) * quantisation
            assert np.abs(stream[:, 0] - (2 * rest_q - rec.hall[:, 0])).max() < 1e-5
            assert np.array_equal(stream[:, 1], rec.hall[:, 1])
            ok_minus += 1
    assert ok_plus and ok_minus
    # Cut at the bag's MI onsets as the template_classifier node cuts the stream, a +x trial
    # gives the record's aligned trial.
    plus = next(k for k, r in enumerate(records) if r.direction > 0 and r.onset_index >= 0)
    onset = next(
        m
        for _, m in by_topic['/mi/contact']
        if labels[plus]['start_time'] <= m.onset.sec + m.onset.nanosec * 1e-9 < labels[plus]['start_time'] + 4
    )
    times = index.astype(np.int64) * 1_000_000 + 1_000_000
    cut, _ = templates.extract_trial(times, hall, onset.onset.sec * 1_000_000_000 + onset.onset.nanosec)
    expected, _, _ = training.record_trials([records[plus]])
    assert np.abs(cut - expected[0]).max() < 1e-6


def test_report_shows_the_papers_trends(quick: dict) -> None:
    report = quick['second'].report
    text = report.read_text()
    for image in re.findall(r'!\[[^\]]*\]\(([^)]+)\)', text):
        assert (report.parent / image).is_file(), image
    summary = json.loads((report.parent / 'summary.json').read_text())
    assert summary['trials'] == 264 and summary['usable_trials'] >= 0.9 * 264
    scores = {r['name']: r for r in summary['results']}
    assert list(scores) == ['6x11', '3x6', '2x3', '3x6-em']
    for r in scores.values():
        assert r['score'] > 3 * r['chance'], r
    assert scores['6x11']['score'] >= scores['3x6']['score'] >= scores['2x3']['score']
    assert scores['6x11']['score'] > scores['2x3']['score'] + 0.1
    assert summary['trends']['every_template_set_far_above_chance']
    assert summary['trends']['accuracy_falls_as_templates_are_removed']
    assert np.isfinite(scores['3x6-em']['mean_radius_error'])
    assert '| 3x6 | 18 | 13x50 | 0.65 |' in text
    for name in (
        'template_map_6x11.png',
        'accuracy_maps.png',
        'error_by_radial_distance.png',
        'peak_deflection_map.png',
    ):
        assert (report.parent / name).is_file()
