"""The experiments' robot and sessions: session seeds, run plans, the simulated -x trials, the trial
draws reaching the stage controller, reproducible shards and the variability in the bag metadata."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from whisker_bringup.bag import open_bag
from whisker_bringup.experiments import evans2010, lepora2012, provenance, sessions
from whisker_bringup.experiments.config import ConfigError, load_experiment_config
from whisker_bringup.experiments.drive import GraphRates, GraphStepper, whisk_parameters
from whisker_bringup.experiments.runner import RunSpec
from whisker_sim.simulator import WhiskerSimulator
from xy_stage.trial import (
    ControlSettings,
    TrialGrid,
    TrialSpec,
    load_records,
    run_trial,
    unmirrored_streams,
)

THRESHOLD = 0.05


# ------------------------------------------------------------------------- session seeds
def test_session_seeds_are_distinct_across_roles_indices_and_experiment_seeds() -> None:
    seeds = [
        sessions.session_seed(seed, role, k)
        for seed in range(4)
        for role in sessions.ROLE_OFFSETS
        for k in range(sessions.MAX_SESSIONS_PER_ROLE)
    ]
    assert len(set(seeds)) == len(seeds) and min(seeds) >= 0
    assert sessions.session_seed(0, 'train', 0) != sessions.session_seed(0, 'test', 0)
    assert sessions.session_seed(3, 'test', 1) == sessions.session_seed(3, 'test', 1)  # deterministic
    with pytest.raises(ValueError, match='session index'):
        sessions.session_seed(0, 'train', sessions.MAX_SESSIONS_PER_ROLE)
    with pytest.raises(ValueError, match='unknown session role'):
        sessions.session_seed(0, 'calibration', 0)


def test_lepora_plan_has_separate_training_and_test_sessions() -> None:
    config = load_experiment_config('lepora2012', 'quick', overrides={'sessions': {'train': 3}})
    runs = lepora2012.plan_runs(config)
    objects = config['objects']
    assert len(runs) == (3 + 1) * len(objects)
    by_role: dict[str, set[int]] = {}
    for r in runs:
        by_role.setdefault(r.params['role'], set()).add(r.params['session_seed'])
        assert r.params['variability'] == 'realistic' and r.params['robot_seed'] == 0
    assert len(by_role['train']) == 3 and len(by_role['test']) == 1
    assert not by_role['train'] & by_role['test']
    assert len({r.params['seed'] for r in runs}) == len(runs)  # every sweep its own noise seed
    names = [r.name for r in runs]
    assert 'train_hemicylinder_30' in names and 'train_s2_hemicylinder_30' in names
    assert 'test_hemicylinder_30' in names and 'test_s1_hemicylinder_30' not in names
    # Training reads every training session's bags, the test the test session's.
    train = lepora2012.run_bags(Path('b'), config, 'train')
    assert [p.name for p in train] == [n for n in names if n.startswith('train')]
    assert len(train) == 3 * len(objects) and len(lepora2012.run_bags(Path('b'), config, 'test')) == len(objects)
    # The default: one session of each role, the first sessions' names as before.
    default = lepora2012.plan_runs(load_experiment_config('lepora2012', 'quick'))
    assert [r.name for r in default] == [f'{role}_{o}' for role in ('train', 'test') for o in objects]
    other_seed = lepora2012.plan_runs(load_experiment_config('lepora2012', 'quick', overrides={'seed': 1}))
    assert not {r.params['session_seed'] for r in other_seed} & {r.params['session_seed'] for r in default}


def test_evans_repeats_are_sessions_of_interleaved_trials() -> None:
    config = load_experiment_config('evans2010', 'quick')
    specs = evans2010.trial_specs(config)
    half = len(specs) // 2
    assert {s.repeat for s in specs[:half]} == {0} and {s.repeat for s in specs[half:]} == {1}
    for block in (specs[:half], specs[half:]):
        assert [s.session_trial for s in block] == list(range(half))
        cells = [(s.radial_distance, s.speed, s.direction) for s in block]
        assert len(set(cells)) == half and cells != sorted(cells)  # every cell once, randomly interleaved
    runs = evans2010.plan_runs(config)
    seeds = {r.params['session']: r.params['session_seed'] for r in runs}
    assert list(seeds) == ['repeat_0', 'repeat_1'] and len(set(seeds.values())) == 2
    for r in runs:  # a shard never spans two sessions
        block = specs[r.params['first'] : r.params['first'] + r.params['count']]
        assert {f'repeat_{s.repeat}' for s in block} == {r.params['session']}
    odd = evans2010.plan_runs({**config, 'trials_per_shard': 50})  # 132 trials per session: 50, 50, 32
    assert [r.params['count'] for r in odd] == [50, 50, 32] * 2 and odd[3].params['first'] == 132


def test_bad_variability_configuration_is_one_line() -> None:
    for name in ('lepora2012', 'evans2010'):
        module = lepora2012 if name == 'lepora2012' else evans2010
        config = load_experiment_config(name, 'quick', overrides={'variability': {'profile': 'realistc'}})
        with pytest.raises(
            ConfigError,
            match=r"'variability.profile' is 'realistc': expected one of \['ideal', "
            r"'realistic'\]",
        ) as err:
            module.plan_runs(config)
        assert '\n' not in str(err.value)
        config = load_experiment_config(name, 'quick', overrides={'variability': {'robot_seed': -1}})
        with pytest.raises(ConfigError, match='robot_seed'):
            module.plan_runs(config)
    with pytest.raises(ConfigError, match="'split' is 'halves'"):
        evans2010.plan_runs(load_experiment_config('evans2010', 'quick', overrides={'split': 'halves'}))
    with pytest.raises(ConfigError, match="'sessions.train'"):
        lepora2012.plan_runs(load_experiment_config('lepora2012', 'quick', overrides={'sessions': {'train': 0}}))


def test_evans_split_by_sessions_trains_on_the_first_repeat() -> None:
    class Rec:
        def __init__(self, repeat: int) -> None:
            self.repeat = repeat

    records = [Rec(0), Rec(1), Rec(0), Rec(1)]
    index = np.array([0, 1, 3])
    mask = evans2010.training_mask(
        {'split': 'sessions'}, records, index, np.zeros(3), np.zeros(3), rng=np.random.default_rng(0)
    )
    assert mask.tolist() == [True, False, False]


# ------------------------------------------------------------------- trials on the stage rig
@pytest.fixture(scope='module')
def realistic_trials() -> dict:
    """A +x and a -x trial at the same radial distance and speed, one session of a realistic robot."""
    sim = WhiskerSimulator(
        rig='stage',
        object_name='pole',
        variability='realistic',
        robot_seed=0,
        session_seed=sessions.session_seed(0, 'repeat', 0),
    )
    settings = ControlSettings.from_defaults(threshold=THRESHOLD)
    plus = run_trial(TrialSpec(0, 0.10, 0.108, 1, 0, 11, session_trial=0), sim=sim, settings=settings)
    minus = run_trial(TrialSpec(1, 0.10, 0.108, -1, 0, 12, session_trial=1), sim=sim, settings=settings)
    return {'plus': plus, 'minus': minus, 'sim': sim, 'settings': settings}


def test_minus_x_trials_are_simulated_then_converted(realistic_trials: dict) -> None:
    plus, minus = realistic_trials['plus'], realistic_trials['minus']
    quantisation = realistic_trials['sim'].config.stage_rig.hall.quantisation
    assert minus.mirrored and not plus.mirrored
    # As simulated: the -x push bends the whisker toward -x, the +x push toward +x.
    raw_plus, _, rest_plus = unmirrored_streams(plus, quantisation=quantisation)
    raw_minus, bend_minus, rest_minus = unmirrored_streams(minus, quantisation=quantisation)
    assert raw_plus[plus.peak_index, 0] - rest_plus[0] > 10 * THRESHOLD
    assert raw_minus[minus.peak_index, 0] - rest_minus[0] < -10 * THRESHOLD
    assert bend_minus[minus.peak_index, 0] < 0 < plus.deflection[plus.peak_index, 0]
    # The pole of the -x trial started on the +x side and moved toward -x (the +x trial's: mirrored).
    assert minus.stage[0, 0] > 0 > plus.stage[0, 0]
    assert minus.stage[minus.onset_index, 0] < minus.stage[0, 0]
    assert plus.stage[plus.onset_index, 0] > plus.stage[0, 0]
    # Converted, the two trials are equivalent samples ...
    assert minus.hall[minus.peak_index, 0] - minus.resting[0] > 10 * THRESHOLD
    assert minus.peak_magnitude == pytest.approx(plus.peak_magnitude, rel=0.25)
    assert np.corrcoef(plus.aligned()[:, 0], minus.aligned()[:, 0])[0, 1] > 0.95
    # ... but not copies: each was simulated (its own draws, noise and physics).
    assert not np.allclose(plus.aligned(), minus.aligned(), atol=2e-3)
    assert plus.command_latency != minus.command_latency


class FixedDrawSim(WhiskerSimulator):
    """The ideal stage rig whose trial draws are set by the test (latency change, duty-cycle phase)."""

    draws = {'friction_factor': 1.0, 'latency_delta': 0.0, 'duty_cycle_phase': 0.0}

    def begin_trial(self) -> dict[str, float]:
        super().begin_trial()
        return dict(self.draws)


@pytest.fixture(scope='module')
def fixed_draw_sim() -> FixedDrawSim:
    return FixedDrawSim(rig='stage', object_name='pole', variability='ideal')


def _trial_with(sim: FixedDrawSim, **draws: float):
    sim.draws = {**FixedDrawSim.draws, **draws}
    settings = ControlSettings.from_defaults(threshold=THRESHOLD)
    return run_trial(TrialSpec(0, 0.10, 0.108, 1, 0, 11), sim=sim, settings=settings)


def _first_motion(rec) -> int:
    """Record index at which the pole starts its approach."""
    return int(np.argmax(np.abs(rec.stage[:, 0] - rec.stage[0, 0]) > 1e-6))


def test_latency_delta_delays_approach_and_retraction(fixed_draw_sim: FixedDrawSim) -> None:
    base = _trial_with(fixed_draw_sim)
    late = _trial_with(fixed_draw_sim, latency_delta=0.05)
    assert base.command_latency == pytest.approx(0.3) and late.command_latency == pytest.approx(0.35)
    assert late.latency_delta == pytest.approx(0.05)
    # Both commands go through the latency: the approach starts 50 ms later, and the retraction
    # comes 50 ms later after the contact (each within the duty cycle's 10 ms grid).
    assert _first_motion(late) - _first_motion(base) == 50
    lag_base = base.retract_index - base.onset_index
    lag_late = late.retract_index - late.onset_index
    assert 300 <= lag_base <= 311 and 350 <= lag_late <= 361
    assert abs((lag_late - lag_base) - 50) <= 10
    # Never below zero: a latency change of -1 s leaves no latency at all.
    none = _trial_with(fixed_draw_sim, latency_delta=-1.0)
    assert none.command_latency == 0.0 and 0 <= none.retract_index - none.onset_index <= 11


def test_duty_cycle_phase_delays_the_controllers_ticks(fixed_draw_sim: FixedDrawSim) -> None:
    base = _trial_with(fixed_draw_sim)
    half = _trial_with(fixed_draw_sim, duty_cycle_phase=0.5)
    assert half.duty_cycle_phase == 0.5
    # The first tick of the trial's controller is 5 ms late, so is every later one: the approach
    # (a latency of whole duty cycles after a command issued on the sample clock) starts 5 ms later.
    assert _first_motion(half) - _first_motion(base) == 5


def test_a_trial_is_the_same_whichever_trials_ran_before() -> None:
    """Resume and shards: the draws of a trial depend on its position in the session, not on the
    trials this simulator ran before."""
    grid = TrialGrid.from_ranges((0.09, 0.15), 2, (0.072, 0.144), 2)
    specs = grid.trials(seed=4)[:3]
    settings = ControlSettings.from_defaults(threshold=THRESHOLD)

    def sim() -> WhiskerSimulator:
        return WhiskerSimulator(rig='stage', object_name='pole', variability='realistic', session_seed=601)

    shared = sim()
    after_others = [run_trial(s, sim=shared, settings=settings) for s in specs]
    alone = run_trial(specs[2], sim=sim(), settings=settings)
    assert np.array_equal(alone.hall, after_others[2].hall)
    assert alone.command_latency == after_others[2].command_latency
    assert len({r.command_latency for r in after_others}) == 3  # each trial its own draw


# ----------------------------------------------------------------------- runs and metadata
def _tiny_evans_config() -> dict:
    config = load_experiment_config('evans2010', 'quick')
    config = copy.deepcopy(config)
    config['grid'].update(radial_count=1, speed_count=2, directions=[1])
    config['trials_per_shard'] = 2
    return config


def test_evans_shard_metadata_regenerates_its_session(tmp_path: Path) -> None:
    config = _tiny_evans_config()
    runs = evans2010.plan_runs(config)
    assert [r.params['session'] for r in runs] == ['repeat_0', 'repeat_1']
    context = provenance.RunContext(config=config, code=provenance.code_version())
    out = {}
    for name in ('a', 'b'):
        evans2010.run_shard(runs[1], str(tmp_path / name), context)
        out[name] = load_records(tmp_path / name / evans2010.SHARD_FILE)
    (recs_a, meta), (recs_b, _) = out['a'], out['b']
    for a, b in zip(recs_a, recs_b, strict=True):  # same seeds, same shard: the same data
        assert np.array_equal(a.hall, b.hall) and a.command_latency == b.command_latency
    custom = open_bag(tmp_path / 'a').metadata.custom_data
    described = json.loads(custom['variability'])
    assert json.loads(meta['variability']) == described
    assert described['profile'] == 'realistic' and described['rig'] == 'stage'
    assert described['session_seed'] == runs[1].params['session_seed'] and described['robot_seed'] == 0
    assert described['noise_seed'] == yaml.safe_load(meta['run_params'])['trial_seeds'][0]
    again = WhiskerSimulator(
        rig='stage',
        object_name='pole',
        variability=described['profile'],
        robot_seed=described['robot_seed'],
        session_seed=described['session_seed'],
        seed=described['noise_seed'],
    )
    assert again.describe_variability() == described
    labels = json.loads(custom['trials'])
    assert [t['command_latency'] for t in labels] == [r.command_latency for r in recs_a]
    assert all(t['command_latency'] != 0.3 for t in labels)


def test_evans_ideal_profile_still_runs(tmp_path: Path) -> None:
    config = _tiny_evans_config()
    config['variability'] = {'profile': 'ideal', 'robot_seed': 0}
    spec = evans2010.plan_runs(config)[0]
    stats = evans2010.run_shard(spec, str(tmp_path / 's'), provenance.RunContext(config, provenance.code_version()))
    records, meta = load_records(tmp_path / 's' / evans2010.SHARD_FILE)
    assert stats['contacts'] == 2 and all(r.command_latency == 0.3 and r.duty_cycle_phase == 0.0 for r in records)
    assert json.loads(meta['variability'])['profile'] == 'ideal'


def test_lepora_sweep_bag_carries_the_session(tmp_path: Path) -> None:
    config = load_experiment_config('lepora2012', 'quick', overrides={'sweep': {'whisks': 2, 'speed': 0.01}})
    spec = next(r for r in lepora2012.plan_runs(config) if r.name == 'test_hemicylinder_50')
    lepora2012.record_sweep(spec, str(tmp_path / spec.name), provenance.RunContext(config, provenance.code_version()))
    custom = open_bag(tmp_path / spec.name).metadata.custom_data
    described = json.loads(custom['variability'])
    assert described['profile'] == 'realistic' and described['rig'] == 'g1'
    assert described['session_seed'] == sessions.session_seed(0, 'test', 0)
    assert described['noise_seed'] == spec.params['seed']
    assert yaml.safe_load(custom['run_params'])['session'] == 'test_0'


def test_run_metadata_stores_the_variability_as_json() -> None:
    meta = provenance.run_metadata(
        experiment='x',
        variant='quick',
        run='r',
        seed=1,
        config={},
        run_params={},
        variability={'profile': 'ideal', 'robot_seed': 0},
    )
    assert json.loads(meta['variability']) == {'profile': 'ideal', 'robot_seed': 0}
    assert 'variability' not in provenance.run_metadata(
        experiment='x', variant='quick', run='r', seed=1, config={}, run_params={}
    )


def test_graph_stepper_plays_each_whisk_with_the_robots_jitter() -> None:
    """The direct path passes every parsed cycle through vary_whisk, as the sim node does."""
    angles = {}
    for profile in ('ideal', 'realistic'):
        sim = WhiskerSimulator(rig='g1', object_name='hemicylinder_50', seed=3, variability=profile)
        stepper = GraphStepper(sim, rates=GraphRates.sim_defaults(), sink=None, angle_limits=(-0.8, 0.8))
        stepper.start_whisking(whisk_parameters(), cycles=3, point_period_ns=5_000_000)
        track = []
        while stepper.cycles_ended < 2:
            t = stepper.now_ns + np.arange(10) * 1_000_000
            track.append(stepper.command.angles(t)[:, 0])
            stepper.advance()
        angles[profile] = np.concatenate(track)
    ideal, real = angles['ideal'], angles['realistic']
    n = min(len(ideal), len(real))
    span = ideal.max() - ideal.min()
    diff = np.abs(ideal[:n] - real[:n]).max()
    assert 0 < diff < 0.2 * span  # jittered, by a few per cent of the whisk


def test_run_spec_params_record_robot_and_session() -> None:
    robot = sessions.robot_variability({'variability': {'profile': 'ideal', 'robot_seed': 2}})
    params = sessions.run_params(robot, sessions.Session('train', 1, 7))
    digest = params.pop('variability_digest')
    assert params == {'variability': 'ideal', 'robot_seed': 2, 'session': 'train_1', 'session_seed': 7}
    assert len(digest) == 12 and digest != sessions.profile_digest(sessions.RobotVariability('realistic', 2))
    params['variability_digest'] = digest
    assert sessions.simulator_kwargs(params) == {
        'variability': 'ideal',
        'robot_seed': 2,
        'session_seed': 7,
        'variability_file': None,
    }
    RunSpec('x', params)  # JSON-serialisable parameters


def test_a_variability_file_of_the_configuration_is_used(tmp_path: Path) -> None:
    from whisker_sim.variability import default_variability_path

    data = yaml.safe_load(default_variability_path().read_text())
    data['profiles']['wobbly'] = data['profiles']['realistic']
    path = tmp_path / 'variability.yaml'
    path.write_text(yaml.safe_dump(data))
    config = load_experiment_config(
        'evans2010', 'quick', overrides={'variability': {'profile': 'wobbly', 'file': str(path)}}
    )
    spec = evans2010.plan_runs(config)[0]
    assert spec.params['variability'] == 'wobbly' and spec.params['variability_file'] == str(path)
    sim = WhiskerSimulator(rig='stage', object_name='pole', **sessions.simulator_kwargs(spec.params))
    assert sim.describe_variability()['profile'] == 'wobbly'
    missing = load_experiment_config('evans2010', 'quick', overrides={'variability': {'file': str(tmp_path / 'no')}})
    with pytest.raises(ConfigError, match="'variability.file': variability file not found"):
        evans2010.plan_runs(missing)


def test_the_stage_reports_its_nominal_position_under_a_repeatability_error() -> None:
    """The trial's repeatability error moves the pole, not the encoders' reading: the controller's
    goals reach their targets (within the stage's 0.01 mm repeatability) on the realistic robot."""
    sim = WhiskerSimulator(rig='stage', object_name='pole', variability='realistic', session_seed=5)
    errors = []
    for _ in range(5):
        sim.begin_trial()
        sim.set_stage_setpoint(-0.02, 0.15)
        sim.step_samples(300)
        errors.append(np.abs(sim.stage_position - [-0.02, 0.15]).max())
        assert np.array_equal(sim.state().stage_position, sim.stage_position)
    assert max(errors) < 1e-6
