"""Peak map aggregation and the ambiguity finder."""

import numpy as np
import pytest

from xy_stage.peak_map import ambiguous_pairs, peak_map, plot_peak_map
from xy_stage.trial import TrialSpec


@pytest.fixture
def rec(stage_record):
    """A maker of 10-sample trial records whose Hall x peaks by ``peak`` at the onset (sample 4)."""

    def make(r, v, peak, direction=1):
        hall = np.full((10, 2), 2.5)
        hall[4, 0] += peak * direction
        return stage_record(
            TrialSpec(0, r, v, direction, 0, 0),
            hall,
            resting=np.array([2.5, 2.5]),
            deflection=np.full((10, 2), np.nan),
            onset_index=4,
        )

    return make


def test_peak_map_averages_cells_and_marks_empty_ones(rec):
    recs = [rec(0.1, 0.05, 0.2), rec(0.1, 0.05, 0.4, -1), rec(0.2, 0.05, 0.1), rec(0.2, 0.1, 0.3)]
    radii, speeds, values = peak_map(recs)
    assert radii.tolist() == [0.1, 0.2] and speeds.tolist() == [0.05, 0.1]
    assert values[0, 0] == pytest.approx(0.3)  # mean of 0.2 and the mirrored 0.4
    assert values[0, 1] == pytest.approx(0.1) and values[1, 1] == pytest.approx(0.3)
    assert np.isnan(values[1, 0])
    with pytest.raises(ValueError, match='quantity'):
        peak_map(recs, quantity='nope')


def test_ambiguous_pairs_find_near_slow_equal_to_far_fast():
    radii = np.array([0.08, 0.12, 0.16])
    speeds = np.array([0.036, 0.1, 0.2])
    values = np.array(
        [
            [0.60, 0.30, 0.15],  # peak falls with radial distance ...
            [1.20, 0.61, 0.30],  # ... and grows with speed
            [2.40, 1.20, 0.62],
        ]
    )
    pairs = ambiguous_pairs(radii, speeds, values, rel_tol=0.05)
    assert (0.08, 0.036, 0.12, 0.1) in pairs and (0.08, 0.036, 0.16, 0.2) in pairs
    assert (0.08, 0.036, 0.12, 0.2) not in pairs  # 0.60 vs 1.20
    assert ambiguous_pairs(radii, speeds, np.arange(1.0, 10.0).reshape(3, 3), rel_tol=0.05) == []


def test_plot_writes_png(tmp_path, rec):
    out = plot_peak_map([rec(0.1, 0.05, 0.2), rec(0.2, 0.1, 0.3)], tmp_path / 'm.png')
    assert out.read_bytes()[:4] == b'\x89PNG'
