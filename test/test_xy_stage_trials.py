"""The Evans 2010 trial protocol on the real (ROS-free) simulator: the direct dataset path.

The same controller and minimal-impingement logic as the nodes drive ``WhiskerSimulator``;
these tests check the physics-facing claims: latency and overshoot, the growth of the peak
deflection with speed and its fall with radial distance, the speed/distance ambiguity of the
paper's Fig. 2, mirroring, the stage's measured limits, and the peak-map figure.
"""

from __future__ import annotations

import numpy as np
import pytest

from whisker_sim.simulator import WhiskerSimulator
from xy_stage.limits import load_stage_limits
from xy_stage.peak_map import main as peak_map_main
from xy_stage.peak_map import peak_map
from xy_stage.trial import (
    ControlSettings,
    TrialGrid,
    TrialSpec,
    load_records,
    run_trial,
    run_trials,
    save_records,
)

pytestmark = pytest.mark.timeout(300)

THRESHOLD = 0.05


@pytest.fixture(scope='module')
def sim():
    return WhiskerSimulator(rig='stage', object_name='pole', seed=0)


@pytest.fixture(scope='module')
def trial(sim):
    cache = {}

    def run(r, v, direction=1, latency=0.3):
        key = (r, v, direction, latency)
        if key not in cache:
            settings = ControlSettings.from_defaults(command_latency=latency, threshold=THRESHOLD)
            cache[key] = run_trial(TrialSpec(0, r, v, direction, 0, 11), sim=sim, settings=settings)
        return cache[key]

    return run


def test_latency_sets_the_overshoot(trial):
    speeds = (0.036, 0.108, 0.18)
    fast = [trial(0.10, v, latency=0.0) for v in speeds]
    slow = [trial(0.10, v, latency=0.3) for v in speeds]
    for rec in fast + slow:
        assert rec.onset_index > 0 and rec.peak_magnitude >= THRESHOLD
    # Latency 0: the retraction takes effect at the next duty cycle; the peak stays near the threshold.
    for rec in fast:
        assert 0 <= rec.retract_index - rec.onset_index <= 10
    assert max(r.peak_magnitude for r in fast[:2]) <= 3 * THRESHOLD
    # 300 ms: the pole goes on for 0.3 s at v, so the overshoot grows with speed, and is far larger.
    for rec in slow:
        assert 300 <= rec.retract_index - rec.onset_index <= 311
    over = [r.peak_magnitude - THRESHOLD for r in slow]
    assert over[0] < over[1] < over[2]
    for f, s in zip(fast, slow, strict=True):
        assert (s.peak_magnitude - THRESHOLD) > 4 * (f.peak_magnitude - THRESHOLD)


def test_peak_grows_with_speed_and_falls_with_radial_distance(trial):
    by_speed = [trial(0.10, v).peak_magnitude for v in (0.036, 0.072, 0.108, 0.144, 0.18)]
    assert np.all(np.diff(by_speed) > 0), by_speed
    by_radius = [trial(r, 0.108).peak_magnitude for r in (0.08, 0.10, 0.12, 0.14, 0.16)]
    assert np.all(np.diff(by_radius) < 0), by_radius


def test_fig2_ambiguity_near_slow_equals_far_fast(trial):
    near_slow = trial(0.08, 0.036).peak_magnitude
    far_slow = trial(0.12, 0.036).peak_magnitude
    far_fast = trial(0.12, 0.18).peak_magnitude
    # A near, slow contact peaks between a far contact's slow and fast peaks: some speed at 120 mm
    # gives the same peak as 36 mm/s at 80 mm, so the peak alone cannot tell distance.
    assert far_slow * 1.2 < near_slow < far_fast / 1.2, (far_slow, near_slow, far_fast)


def test_mirrored_minus_x_trial_matches_plus_x(trial):
    plus, minus = trial(0.10, 0.108, 1), trial(0.10, 0.108, -1)
    assert minus.mirrored and not plus.mirrored
    assert minus.peak_magnitude == pytest.approx(plus.peak_magnitude, rel=0.05)
    assert abs(minus.peak_index - plus.peak_index) <= 5
    a, b = plus.aligned()[:, 0], minus.aligned()[:, 0]
    assert np.corrcoef(a, b)[0, 1] > 0.98


def test_measured_stage_motion_within_limits(trial):
    limits = load_stage_limits()
    for rec in (trial(0.10, 0.18), trial(0.10, 0.036, latency=0.0)):
        xy = rec.stage.astype(float)
        assert np.all((xy[:, 0] >= limits.x_range[0]) & (xy[:, 0] <= limits.x_range[1]))
        v = np.diff(xy[::10], axis=0) / 0.01
        a = np.diff(v, axis=0) / 0.01
        assert np.hypot(v[:, 0], v[:, 1]).max() <= limits.max_speed * 1.02
        assert np.abs(a).max() <= limits.max_accel * 1.05
        # The approach runs at the trial speed (the servo tracks it to 2 %).
        assert np.abs(v[:, 0]).max() >= rec.speed * 0.98


def test_run_trials_save_and_plot_peak_map(sim, tmp_path):
    grid = TrialGrid((0.09, 0.15), (0.05, 0.15), directions=(1,), repeats=1)
    records = run_trials(grid, sim=sim, seed=2, settings=ControlSettings.from_defaults(threshold=THRESHOLD))
    assert len(records) == 4
    path = save_records(tmp_path / 'trials.npz', records, metadata={'grid': 'test'})
    back, meta = load_records(path)
    assert meta == {'grid': 'test'}
    radii, speeds, values = peak_map(back)
    assert radii.tolist() == [0.09, 0.15] and speeds.tolist() == [0.05, 0.15]
    assert values[1, 0] > values[0, 0] and values[0, 0] > values[0, 1]  # faster: larger; farther: smaller
    png, csv = tmp_path / 'fig2.png', tmp_path / 'fig2.csv'
    assert peak_map_main([str(path), '-o', str(png), '--csv', str(csv)]) == 0
    assert png.stat().st_size > 5000 and png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    table = np.loadtxt(csv, delimiter=',', skiprows=1)
    np.testing.assert_allclose(table[:, 1:], values, rtol=1e-5)
