"""Fidelity table and calibration fit: rows from replicate summaries, tolerances, the scale solve,
the in-place write of the fitted scale (ROS-free, no simulation)."""

import json
import math
import shutil

import pytest

from whisker_bringup.experiments import calibrate, fidelity
from whisker_sim.variability import default_variability_path, load_profile


def _summary(shape, position, trend=True, results=None):
    return {
        'paper_comparison': {'interrogation_min_shape_error_mm': shape, 'forced_shape_error_above_0.5_mm': position},
        'trends': {'null_rate_rises_with_threshold': trend},
        'results': results or [{'score': 0.5}, {'score': 0.6}, {'score': 0.7}],
    }


SPEC = {
    'quantities': [
        fidelity.Quantity(
            'shape', 'paper_comparison.interrogation_min_shape_error_mm', 4.0, unit='mm', tolerance=0.6, fitted=True
        ),
        fidelity.Quantity('forced', 'paper_comparison.forced_shape_error_above_0.5_mm', '> 1', range=(1.0, 3.0)),
        fidelity.Quantity('trend', 'trends.null_rate_rises_with_threshold', True, min_fraction=0.6),
        fidelity.Quantity('last score', 'results[-1].score', 0.65, tolerance=0.1),
    ]
}


def test_rows_carry_mean_spread_and_the_verdict():
    rows = fidelity.evaluate(SPEC, [_summary(4.1, 2.0), _summary(4.5, 3.5, trend=False), _summary(4.3, 2.9)])
    shape, forced, trend, score = rows
    assert shape.simulation == pytest.approx(4.3) and shape.spread == pytest.approx(0.2)
    assert shape.within and shape.fitted
    assert forced.simulation == pytest.approx(2.8) and forced.within  # mean inside the range
    assert trend.simulation == pytest.approx(2 / 3) and trend.within
    assert score.simulation == pytest.approx(0.7) and score.within
    assert fidelity.share_within(rows) == (3, 3)
    far = fidelity.evaluate(SPEC, [_summary(6.0, 0.5, trend=False)])
    assert [r.within for r in far] == [False, False, False, True]
    assert far[0].spread is None  # one replicate: no spread


def test_missing_values_do_not_count_and_lookup_handles_dotted_keys():
    assert fidelity.lookup(_summary(1, 2), 'paper_comparison.forced_shape_error_above_0.5_mm') == 2
    assert fidelity.lookup(_summary(1, 2), 'results[1].score') == 0.6
    assert fidelity.lookup(_summary(1, 2), 'results[7].score') is None
    rows = fidelity.evaluate(SPEC, [{'paper_comparison': {}}])
    assert rows[0].simulation is None and not rows[0].within


def test_write_gives_json_markdown_and_png(tmp_path):
    rows = fidelity.evaluate(SPEC, [_summary(4.1, 2.0), _summary(4.5, 2.5)])
    files = fidelity.write(
        rows,
        tmp_path,
        experiment='lepora2012',
        variant='full',
        seeds=[0, 1],
        code={'code_version': 'abc'},
        calibration_scale=1.2,
    )
    doc = json.loads(files['json'].read_text())
    assert doc['code_version'] == 'abc' and doc['predictions_within'] == [3, 3]
    assert {'quantity', 'paper', 'simulation', 'spread', 'tolerance', 'within', 'fitted'} <= set(doc['quantities'][0])
    assert '| shape | mm | 4 | 4.3 | 0.283 | +/- 0.6 | yes | yes |' in files['md'].read_text()
    assert files['png'].stat().st_size > 5000
    report = tmp_path / 'report.md'
    report.write_text('# Title\n\nintro\n\n## Section\n')
    fidelity.append_to_report(report, files['md'].read_text(), files['png'])
    text = report.read_text()
    assert text.index('## Fidelity') < text.index('## Section') and '![fidelity](fidelity.png)' in text


@pytest.mark.parametrize('experiment', ['lepora2012', 'evans2010'])
def test_the_committed_spec_loads_with_one_fitted_quantity(experiment):
    spec = fidelity.load_spec(experiment)
    assert sum(q.fitted for q in spec['quantities']) == 1
    assert spec['replicates']['full'] >= 3 and spec['rig'] in ('g1', 'stage')


def test_solve_scale_interpolates_in_log_scale_and_extrapolates_outside():
    scale, bracketed = calibrate.solve_scale([0.5, 1.0, 2.0], [2.0, 3.0, 5.0], 4.0)
    assert bracketed and scale == pytest.approx(math.sqrt(2.0))
    scale, bracketed = calibrate.solve_scale([0.5, 1.0], [2.0, 3.0], 4.0)
    assert not bracketed and scale == pytest.approx(2.0)
    falling, _ = calibrate.solve_scale([1.0, 2.0], [0.8, 0.6], 0.7)  # a score falls with variability
    assert falling == pytest.approx(math.sqrt(2.0))
    with pytest.raises(ValueError, match='does not change'):
        calibrate.solve_scale([1.0, 2.0], [3.0, 3.0], 4.0)


def test_write_scale_changes_only_that_rig_of_that_profile(tmp_path):
    path = tmp_path / 'variability.yaml'
    shutil.copyfile(default_variability_path(), path)
    before = path.read_text()
    stage = load_profile('realistic', path).calibration['stage']
    calibrate.write_scale(path, profile='realistic', rig='g1', scale=1.2345678, fitted_note='test fit')
    assert load_profile('realistic', path).calibration == {'g1': 1.235, 'stage': stage}
    assert load_profile('ideal', path).calibration == {'g1': 1.0, 'stage': 1.0}
    calibrate.write_scale(path, profile='realistic', rig='g1', scale=0.5, fitted_note='again')
    after = path.read_text()
    assert "fitted: 'again'" in after and "fitted: 'test fit'" not in after
    changed = [a for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(changed) == 1 and len(before.splitlines()) == len(after.splitlines())


def test_the_report_section_is_replaced_not_repeated_and_misses_are_explained(tmp_path):
    spec = {
        'quantities': [
            fidelity.Quantity(
                'shape',
                'paper_comparison.interrogation_min_shape_error_mm',
                4.0,
                tolerance=0.6,
                explanation='because of X',
            )
        ]
    }
    rows = fidelity.evaluate(spec, [_summary(9.0, 1.0)])
    files = fidelity.write(rows, tmp_path, experiment='e', variant='full', seeds=[0], code={}, calibration_scale=None)
    assert '* **shape** (paper: ): because of X' in files['md'].read_text()
    report = tmp_path / 'report.md'
    report.write_text('# Title\n\nintro\n\n## Section\n\ntext\n')
    for _ in range(2):
        fidelity.append_to_report(report, files['md'].read_text(), files['png'])
    text = report.read_text()
    assert text.count('## Fidelity') == 1 and text.count('## Section') == 1 and text.endswith('text\n')
