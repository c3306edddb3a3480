"""The template tools end to end: ``train_templates`` and ``evaluate_templates`` executables on
stage-rig trial records (``.npz``, as ``run_trials`` and the ``trial_runner`` node write them).

Records come from the direct path on the real simulator: a 2 x 2 grid (radial distance x speed),
both directions, two repeats; repeat 0 trains, repeat 1 tests.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from whisker_common.package_files import package_executable
from whisker_perception import templates, training
from xy_stage.trial import TrialGrid, run_trials, save_records

pytestmark = pytest.mark.timeout(180)

RADII = (0.09, 0.16)
SPEEDS = (0.05, 0.15)


@pytest.fixture(scope='module')
def record_files(tmp_path_factory):
    out = tmp_path_factory.mktemp('records')
    records = run_trials(TrialGrid(RADII, SPEEDS, directions=(1, -1), repeats=2), seed=3)
    train = save_records(out / 'train.npz', [r for r in records if r.repeat == 0], metadata={'seed': 3})
    test = save_records(out / 'test.npz', [r for r in records if r.repeat == 1], metadata={'seed': 3})
    return train, test, records


def _run(exe: str, *args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(package_executable('whisker_perception', exe)), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_train_and_evaluate_templates_on_trial_records(record_files, tmp_path):
    train, test, records = record_files
    out = tmp_path / 'stage_2x2.npz'
    res = _run('train_templates', train, '-o', out)
    assert res.returncode == 0, res.stderr
    assert 'template set 2x2 from 8 trials' in res.stdout
    ts = templates.TemplateSet.load(out)
    assert ts.templates.shape == (4, 651, 2)
    np.testing.assert_allclose(ts.speed_levels, SPEEDS)
    np.testing.assert_allclose(ts.radius_levels, RADII)
    # Each template is the mean of its two training trials (+x and mirrored -x), cut as the node cuts them.
    trials, speeds, radii = training.record_trials([r for r in records if r.repeat == 0])
    k = 1 * len(RADII) + 0  # speed 0.15, radial distance 0.09
    sel = (speeds == SPEEDS[1]) & (radii == RADII[0])
    assert sel.sum() == 2
    np.testing.assert_allclose(ts.templates[k], trials[sel].mean(axis=0), atol=1e-9)
    # Mirrored: the x deflection at the peak is positive in both directions' trials.
    assert np.all(trials[:, 325, 0] > 0)

    res = _run('evaluate_templates', out, test, '-o', tmp_path / 'eval')
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary['n_trials'] == 8 and summary['template_set'] == '2x2'
    # Levels 70 mm and 100 mm/s apart: every test trial within the paper's 10 mm / 50 mm/s.
    assert summary['score'] == 1.0
    rows = (tmp_path / 'eval' / 'template_trials.csv').read_text().splitlines()
    assert len(rows) == 1 + 8
    results = json.loads((tmp_path / 'eval' / 'template_results.json').read_text())
    assert results['mean_radius_error'] == 0.0 and results['mean_speed_error'] == 0.0
    assert all((tmp_path / 'eval' / f).is_file() for f in ('template_error_by_radius.csv',))


def test_tools_report_bad_input_by_name(record_files, tmp_path):
    train, _, _ = record_files
    res = _run('train_templates', tmp_path / 'missing.npz', '-o', tmp_path / 't.npz')
    assert res.returncode == 1 and 'missing.npz' in res.stderr and 'not found' in res.stderr
    other = tmp_path / 'other.npz'
    np.savez(other, x=np.zeros(3))
    res = _run('train_templates', other, '-o', tmp_path / 't.npz')
    assert res.returncode == 1 and 'other.npz' in res.stderr and 'not a trial record file' in res.stderr
    res = _run('evaluate_templates', train, train, '-o', tmp_path / 'e')
    assert res.returncode == 1 and 'train.npz' in res.stderr and 'template' in res.stderr
