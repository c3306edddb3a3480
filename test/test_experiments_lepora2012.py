"""`experiment lepora2012 --quick` end to end: resumable runs, bags as the graph records them, the
report with the paper's trends, and the `experiment` console script.

One quick experiment (12 sweeps of 50 s simulated, all 6 objects) is shared by the tests of this
module; it is first interrupted (at most 4 runs, plus a half-written run) and then resumed.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from whisker_bringup.bag import open_bag
from whisker_bringup.experiments import lepora2012
from whisker_bringup.experiments.pipeline import run_experiment
from whisker_bringup.experiments.runner import DONE_MARKER

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1500)]

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope='module')
def quick(tmp_path_factory: pytest.TempPathFactory) -> dict:
    base = tmp_path_factory.mktemp('lepora2012')
    bags, out = base / 'bags', base / 'out'
    first = run_experiment('lepora2012', quick=True, bags=bags, out=out, jobs=2, max_runs=4, progress=False)
    unfinished = [r.name for r in lepora2012.plan_runs(first.config) if r.name not in first.execution.executed]
    partial = bags / unfinished[0]  # what a run killed mid-sweep leaves: a bag without done marker
    partial.mkdir()
    (partial / f'{partial.name}_0.mcap').write_bytes(b'\x89MCAP0\r\n')
    second = run_experiment('lepora2012', quick=True, bags=bags, out=out, jobs=2, progress=False)
    return {'first': first, 'second': second, 'bags': bags, 'out': out, 'partial': partial.name}


def test_interrupted_experiment_resumes_without_redoing_finished_runs(quick: dict) -> None:
    first, second = quick['first'].execution, quick['second'].execution
    assert len(first.executed) == 4 and quick['first'].report is None
    assert sorted(second.skipped) == sorted(first.executed)
    assert len(second.executed) == 8 and not set(second.executed) & set(first.executed)
    assert second.discarded == [quick['partial']]
    for name in first.executed:  # the finished runs were not touched: same marker as after the first call
        assert quick['second'].execution.records[name] == first.records[name]


def test_bags_have_the_graph_topics_and_provenance(quick: dict) -> None:
    config = quick['second'].config
    spec = next(r for r in lepora2012.plan_runs(config) if r.name == 'test_hemicylinder_60')
    bag = open_bag(quick['bags'] / spec.name)
    types = {t.name: t.type for t in bag.metadata.topics}
    assert types == {
        '/whiskers/deflection': 'whisker_interfaces/msg/WhiskerDeflection',
        '/whisk/cycle': 'whisker_interfaces/msg/WhiskCycle',
        '/sim/ground_truth': 'whisker_interfaces/msg/GroundTruth',
        '/arm/pose': 'geometry_msgs/msg/PoseStamped',
    }
    whisks = config['sweep']['whisks']
    counts = {t.name: t.message_count for t in bag.metadata.topics}
    assert counts['/whisk/cycle'] == 3 * whisks  # start, protraction end, end of every whisk
    assert counts['/whiskers/deflection'] == whisks * 500 // 10  # 2 Hz, 1 kHz, 10 samples per message
    custom = bag.metadata.custom_data
    assert custom['seed'] == str(spec.params['seed']) and custom['run'] == spec.name
    assert yaml.safe_load(custom['config']) == config
    assert yaml.safe_load(custom['run_params'])['start_shift'] == pytest.approx(0.0005)
    ran_in = quick['first'] if spec.name in quick['first'].execution.executed else quick['second']
    assert custom['code_version'] == ran_in.code['code_version']
    assert custom['code_commit'] == ran_in.code['code_commit']
    assert 'g1_rig' in yaml.safe_load(custom['robot_config'])
    variability = json.loads(custom['variability'])  # the test session of the realistic robot
    assert variability['profile'] == 'realistic' and variability['session_seed'] == spec.params['session_seed']
    train = next(r for r in lepora2012.plan_runs(config) if r.name == 'train_hemicylinder_60')
    assert train.params['session_seed'] != spec.params['session_seed']
    assert (quick['bags'] / spec.name / DONE_MARKER).is_file()


def test_report_shows_the_papers_trends(quick: dict) -> None:
    report = quick['second'].report
    text = report.read_text()
    for image in re.findall(r'!\[[^\]]*\]\(([^)]+)\)', text):
        assert (report.parent / image).is_file(), image
    for figure in (
        'rig.png',
        'sweep_deflections.png',
        'posteriors_vs_whisks.png',
        'errors_vs_whisks.png',
        'errors_vs_threshold.png',
        'errors_vs_reaction_time.png',
        'reaction_times.png',
        'null_rate_vs_threshold.png',
        'null_by_position_map.png',
    ):
        assert f']({figure})' in text
    summary = json.loads((report.parent / 'summary.json').read_text())
    trends = summary['trends']
    for trend in (
        'interrogation_error_falls_with_whisks',
        'forced_error_falls_with_threshold',
        'unforced_error_falls_with_threshold',
        'unforced_at_least_as_accurate_as_forced',
        'null_rate_rises_with_threshold',
        'reaction_time_rises_with_threshold',
    ):
        assert trends[trend], trend
    res = json.loads((report.parent / 'results.json').read_text())
    inter = res['interrogation']['without_replacement']
    comp = summary['paper_comparison']
    assert inter[-1]['position_error_mm'] < 0.5 * inter[0]['position_error_mm']
    # The test sweeps are another recording session of the realistic robot (its own Hall drift,
    # object placement and head mounting), so shape errors stay well above the ideal robot's.
    assert comp['interrogation_min_shape_error_mm'] < 0.6 * comp['chance_shape_error_mm']
    assert comp['interrogation_min_position_error_mm'] < 0.1 * comp['chance_position_error_mm']
    null = np.array([p['null_rate'] for p in res['free_response']['unforced']])
    assert null[0] < 0.1 and null[-1] > 0.6
    assert summary['timing']['runs_executed'] == 8 and summary['timing']['full_estimate_min'] > 0
    assert '| interrogation: minimum shape error (mm) | 4.00 |' in text


def test_console_script_reuses_the_runs(quick: dict, tmp_path: Path) -> None:
    exe = ROOT / 'ros2_ws/install/whisker_bringup/lib/whisker_bringup/experiment'
    out = tmp_path / 'again'
    proc = subprocess.run(
        [
            str(exe),
            'lepora2012',
            '--quick',
            '--bags',
            str(quick['bags']),
            '--out',
            str(out),
            '--jobs',
            '1',
            '--no-progress',
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr
    assert '0 run(s) executed, 12 already finished' in proc.stdout
    assert (out / 'report.md').is_file()
    bad = subprocess.run(
        [
            str(exe),
            'lepora2012',
            '--quick',
            '--seed',
            '5',
            '--bags',
            str(quick['bags']),
            '--out',
            str(out),
            '--no-progress',
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and 'other parameters' in bad.stderr
