"""Trial protocol: grid, geometry, routing, mirroring, storage, and the direct path on a stand-in sim."""

import math
from dataclasses import fields
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from whisker_sim.config import RobotConfig
from xy_stage.limits import GoalRejected, StageLimits, load_stage_limits
from xy_stage.trial import (
    ControlSettings,
    StageGeometry,
    TrialGrid,
    TrialProtocol,
    TrialSpec,
    approach_target,
    load_records,
    route,
    run_trial,
    save_records,
    start_position,
    unmirrored_streams,
)

ROBOT_YAML = Path(__file__).resolve().parents[2] / 'whisker_sim' / 'config' / 'robot.yaml'
GEOM = StageGeometry((0.0, 0.0), 0.185, 0.004, (-0.06, 0.15))
PROTO = TrialProtocol()
LIMITS = StageLimits((-0.175, 0.175), (-0.1, 0.55), 0.72, 5.0, 1e-5)


def test_limits_from_robot_yaml():
    config = RobotConfig.from_dict(yaml.safe_load(ROBOT_YAML.read_text()))
    lim = load_stage_limits(config)
    assert lim.x_range[1] - lim.x_range[0] == pytest.approx(0.350)
    assert lim.y_range[1] - lim.y_range[0] == pytest.approx(0.650)
    assert lim.max_speed == pytest.approx(0.72) and lim.repeatability == pytest.approx(1e-5)
    assert load_stage_limits() == lim
    faster = config.with_overrides({'stage_rig.stage.max_speed': 0.5})
    assert load_stage_limits(faster).max_speed == 0.5


def test_limits_reasons():
    with pytest.raises(GoalRejected, match='x = 200.000 mm is outside the stage range'):
        LIMITS.check_goal(0.2, 0.1, 0.1)
    assert LIMITS.clip(0.3, -0.3) == (0.175, -0.1)


def test_paper_grid_size_and_values():
    grid = TrialGrid.paper()
    assert len(grid.radial_distances) == 101 and len(grid.speeds) == 26
    assert grid.radial_distances[1] - grid.radial_distances[0] == pytest.approx(0.001)
    assert grid.speeds[1] - grid.speeds[0] == pytest.approx(0.0072)
    assert len(grid) == 101 * 26 * 2 * 2 == 10504


def test_trials_are_interleaved_reproducible_and_complete():
    grid = TrialGrid((0.1, 0.12), (0.05, 0.1, 0.2), repeats=2)
    a, b = grid.trials(seed=3), grid.trials(seed=3)
    assert a == b and len(a) == 24
    combos = {(s.radial_distance, s.speed, s.direction, s.repeat) for s in a}
    assert len(combos) == 24
    assert [s.index for s in a] == list(range(24))
    assert len({s.seed for s in a}) == 24
    assert a != grid.trials(seed=4)
    plain = grid.trials(shuffle=False)
    assert [(s.radial_distance, s.direction) for s in plain[:2]] == [(0.1, 1), (0.1, -1)]


@pytest.mark.parametrize('kwargs', [{'directions': (2,)}, {'repeats': 0}, {'speeds': (-0.1,)}])
def test_bad_grid(kwargs):
    base = {'radial_distances': (0.1,), 'speeds': (0.1,)}
    with pytest.raises(ValueError):
        TrialGrid(**{**base, **kwargs})


def test_start_and_approach_positions():
    spec = TrialSpec(0, 0.12, 0.1, -1, 0, 0)
    assert start_position(spec, GEOM, PROTO) == pytest.approx((0.014, 0.12))
    assert approach_target(spec, GEOM, PROTO) == pytest.approx((-0.06, 0.12))


def test_route_goes_around_the_tip_only_when_crossing():
    assert route((-0.06, 0.15), (-0.014, 0.1), GEOM, PROTO) == [(-0.014, 0.1)]
    clear = 0.185 + 0.02 + 0.004
    wps = route((-0.014, 0.1), (0.014, 0.15), GEOM, PROTO)
    assert wps == [(-0.014, pytest.approx(clear)), (0.014, pytest.approx(clear)), (0.014, 0.15)]
    assert route((-0.014, 0.3), (0.014, 0.25), GEOM, PROTO) == [(0.014, 0.25)]


def test_mirroring_reflects_hall_x_about_quantised_rest(stage_record):
    n = 10
    hall = np.tile([2.5004, 2.6], (n, 1))
    hall[5, 0] = 2.400  # a -x trial bends the whisker toward -x
    spec = TrialSpec(0, 0.1, 0.1, -1, 0, 0)
    rest = np.array([2.5004, 2.6])
    rec = stage_record(spec, hall, resting=rest, deflection=np.tile([-0.0025, 0.0], (n, 1)), onset_index=5)
    assert rec.mirrored
    assert rec.hall[5, 0] == pytest.approx(2.6, abs=1e-6)  # 2 * 2.500 - 2.400
    assert rec.hall[0, 0] == pytest.approx(2.4996, abs=1e-6)
    assert rec.hall[5, 1] == pytest.approx(2.6)
    assert rec.peak_index == 5 and rec.peak_magnitude == pytest.approx(0.1004, abs=1e-5)
    assert rec.deflection[0, 0] == pytest.approx(0.0025)
    assert rec.aligned(3).shape == (7, 2)
    # ... and unmirrored_streams undoes it: the streams as the simulator produced them.
    raw_hall, raw_bend, raw_rest = unmirrored_streams(rec, quantisation=0.001)
    assert np.abs(raw_hall - hall).max() < 1e-6 and np.abs(raw_bend[:, 0] + 0.0025).max() < 1e-9
    assert raw_rest == pytest.approx([2.5004, 2.6], abs=1e-9)
    plus = stage_record(TrialSpec(0, 0.1, 0.1, 1, 0, 0), hall, resting=rest, deflection=np.zeros((n, 2)), onset_index=5)
    assert np.abs(unmirrored_streams(plus, quantisation=0.001)[0] - hall).max() < 1e-6


class StandInSim:
    """A kinematic stand-in for WhiskerSimulator's stage rig: the stage tracks its setpoint exactly
    and the whisker is a massless spring bent by the pole's penetration past the whisker line
    (angle = penetration / r, Hall x = 2.5 V + 40 V/rad * angle), no noise. Batches as the
    simulator's: ``step_samples(n, stage_setpoints=...)`` with the setpoints given before their
    samples, ``batch_readings()`` of every sample stepped."""

    sample_period = 0.001

    def __init__(self):
        self.reset()
        self.calls = 0

    def reset(self, seed=None):
        self.sample_index = 0
        self._sp = np.array([-0.06, 0.15])
        self._v = np.zeros(2)
        self._t_sp = 0.0
        self._side = -1.0

    @property
    def time(self):
        return self.time_after(0)

    def time_after(self, n):
        return (self.sample_index + n) * self.sample_period

    @property
    def stage_position(self):
        return self._sp + self._v * (self.time - self._t_sp)

    def set_stage_setpoint(self, x, y, vx=0.0, vy=0.0):
        self._sp, self._v, self._t_sp = np.array([x, y]), np.array([vx, vy]), self.time
        self.max_command_speed = max(getattr(self, 'max_command_speed', 0.0), math.hypot(vx, vy))

    def base_deflection(self):
        x, y = self.stage_position
        pen = 0.004 - self._side * x  # pole surface past the resting whisker line x = 0
        if y > 0.185 or not 0.0 < pen < 0.05:  # beyond the tip, not touching, or slipped past
            self._side = 1.0 if x > 0 else -1.0
            return np.zeros((1, 2))
        return np.array([[-self._side * pen / y, 0.0]])

    def in_contact(self):
        return np.abs(self.base_deflection()[:, 0]) > 0

    def step_samples(self, n, *, stage_setpoints=()):
        self.calls += 1
        setpoints = {int(k): sp for k, *sp in stage_setpoints}
        hall, bend, pos, touching = [], [], [], []
        for k in range(n):
            if k in setpoints:
                self.set_stage_setpoint(*setpoints[k])
            self.sample_index += 1
            hall.append(2.5 + 40.0 * self.base_deflection())
            bend.append(self.base_deflection())
            pos.append(self.stage_position)
            touching.append(self.in_contact())
        self._readings = SimpleNamespace(
            base_deflection=np.array(bend), stage_position=np.array(pos), in_contact=np.array(touching)
        )
        return np.array(hall)

    def batch_readings(self):
        return self._readings


SETTINGS = ControlSettings(
    duty_cycle=0.01,
    command_latency=0.3,
    settle_timeout=1.0,
    threshold=0.1,
    baseline_samples=50,
    release_fraction=0.5,
    release_samples=10,
    retract_distance=0.03,
)


def test_direct_trial_latency_and_record():
    sim = StandInSim()
    rec = run_trial(
        TrialSpec(0, 0.1, 0.1, 1, 0, 7), sim=sim, settings=SETTINGS, protocol=PROTO, geometry=GEOM, limits=LIMITS
    )
    assert rec.hall.shape == (4000, 2) and rec.stage.shape == (4000, 2)
    assert rec.onset_index > 0
    # The retraction takes effect within latency + one duty cycle of the threshold crossing.
    lag = (rec.retract_index - rec.onset_index) * 0.001
    assert 0.3 - 1e-9 <= lag <= 0.3 + 0.01 + 1e-9
    # threshold 0.1 V = 2.5 mrad = 0.25 mm penetration at r = 0.1 m; at 0.1 m/s the stage goes on for
    # 0.3 s (30 mm) plus up to one duty cycle (1 mm), then brakes in 0.1^2 / (2 * 5) = 1 mm:
    # peak 40 V/rad * (0.25 + 31 .. 32 mm) / 0.1 m = 12.5 .. 12.9 V.
    assert 12.5 - 0.01 <= rec.peak_magnitude <= 12.9 + 0.01
    # The 61 mm retraction at 5 m/s^2 is a triangle: it peaks near sqrt(5 * 0.061) = 0.55 m/s < 0.72 m/s.
    assert 0.5 < sim.max_command_speed <= 0.72 + 1e-9
    assert rec.stage[-1, 0] == pytest.approx(rec.stage[rec.onset_index, 0] - 0.03, abs=1e-5)


def test_direct_trial_zero_latency_peak_near_threshold_and_mirrored():
    sim = StandInSim()
    settings = ControlSettings(**{**SETTINGS.__dict__, 'command_latency': 0.0})
    rec = run_trial(
        TrialSpec(0, 0.1, 0.05, -1, 0, 7), sim=sim, settings=settings, protocol=PROTO, geometry=GEOM, limits=LIMITS
    )
    assert rec.mirrored
    # Overshoot past the threshold <= one duty cycle at 50 mm/s (0.5 mm) + braking 0.05^2 / (2 * 5)
    # = 0.25 mm: 0.75 mm = 0.3 V at r = 0.1 m.
    assert 0.1 <= rec.peak_magnitude <= 0.1 + 0.3 + 0.01
    assert rec.hall[rec.peak_index, 0] > rec.resting[0]  # mirrored: the -x push reads as +x bending


def assert_same_records(a, b):
    """Every field of two trial records equal (arrays bit for bit, NaN where NaN)."""
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert x == y or (x != x and y != y), f.name


@pytest.mark.parametrize('latency', [0.3, 0.0, 0.004])
@pytest.mark.parametrize('direction', [1, -1])
def test_batched_direct_path_gives_the_sample_by_sample_record(latency, direction):
    """Stepping from tick to tick and through quiet ticks changes nothing: the record is the one of
    single samples with a controller tick at each, in far fewer simulator calls."""
    settings = ControlSettings(**{**SETTINGS.__dict__, 'command_latency': latency})
    spec = TrialSpec(0, 0.12, 0.08, direction, 0, 7)
    single, batched = StandInSim(), StandInSim()
    kw = dict(settings=settings, protocol=PROTO, geometry=GEOM, limits=LIMITS)
    ref = run_trial(spec, sim=single, batched=False, **kw)
    rec = run_trial(spec, sim=batched, **kw)
    assert ref.onset_index > 0 and ref.retract_index > ref.onset_index
    assert_same_records(ref, rec)
    assert single.calls == single.sample_index and batched.sample_index == single.sample_index
    assert batched.calls < single.calls / (5 if latency < 0.01 else 50)


def test_save_and_load_roundtrip(tmp_path, stage_record):
    hall = np.tile([2.5, 2.5], (20, 1))
    spec = TrialSpec(0, 0.1, 0.2, 1, 1, 0)
    rec = stage_record(spec, hall, resting=np.array([2.5, 2.5]), deflection=np.full((20, 2), math.nan), onset_index=-1)
    path = save_records(tmp_path / 't.npz', [rec, rec], metadata={'seed': 3})
    back, meta = load_records(path)
    assert meta == {'seed': 3} and len(back) == 2
    assert back[1].speed == 0.2 and back[1].repeat == 1 and back[1].hall.shape == (20, 2)
    assert math.isnan(back[0].peak_deflection)


def test_the_readme_states_the_quick_grid_trial_count():
    import re
    from pathlib import Path

    from xy_stage.trials_cli import GRIDS

    readme = (Path(__file__).resolve().parents[1] / 'README.md').read_text()
    stated = int(re.search(r'--grid quick .*# direct path, (\d+) trials', readme).group(1))
    assert stated == len(GRIDS['quick']().trials(seed=0, shuffle=False))


@pytest.mark.parametrize('fast_forward', [True, False])
def test_a_realistic_trial_does_not_depend_on_the_trial_before_it(fast_forward):
    """Every reset settles the session's robot, not the previous trial's friction and follicle
    creep: a trial run after another gives the record it gives first on a fresh simulator of the
    same session (so shards, resumed runs and single re-runs all give the same trials)."""
    from whisker_sim.simulator import WhiskerSimulator

    def session() -> WhiskerSimulator:
        return WhiskerSimulator(
            rig='stage', object_name='pole', variability='realistic', seed=0, fast_forward=fast_forward
        )

    first, second = TrialGrid.paper().trials(seed=0)[:2]
    settings = ControlSettings.from_defaults()
    after = session()
    kw = dict(
        settings=settings,
        geometry=StageGeometry.from_robot_config(after.config),
        limits=load_stage_limits(after.config),
    )
    run_trial(first, sim=after, **kw)
    assert after.model.jnt_stiffness.tobytes() != session().model.jnt_stiffness.tobytes()  # the first trial's creep
    assert_same_records(run_trial(second, sim=after, **kw), run_trial(second, sim=session(), **kw))
