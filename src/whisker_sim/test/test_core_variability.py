"""Variability model: each source changes the output by its stated magnitude, seeds reproduce,
sessions differ, the ideal profile is the nominal robot, bad profiles are refused in one line."""

import copy
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from whisker_sim.simulator import WhiskerSimulator
from whisker_sim.variability import (
    MAGNITUDES,
    SensorNoise,
    Variability,
    VariabilityError,
    default_variability_path,
    load_profile,
    parse_profile,
    profile_names,
)
from whisker_sim.whisk_command import WhiskTrajectory

REFERENCE = Path(__file__).parent / 'data' / 'ideal_reference.npz'
_RAW = yaml.safe_load(default_variability_path().read_text())


def only(level: str, key: str, value: float, *, source: str = 'estimate: test', scale: float = 1.0):
    """The ideal profile with one magnitude set: isolates one variability source."""
    body = copy.deepcopy(_RAW['profiles']['ideal'])
    body[level][key] = {'value': value, 'unit': MAGNITUDES[level][key], 'source': source}
    body['calibration'] = {'g1': {'scale': scale}, 'stage': {'scale': scale}}
    return parse_profile(f'only_{key}', body, pink_band=_RAW['pink_band'])


def whisk_over_object(sim: WhiskerSimulator, n: int = 300) -> np.ndarray:
    t = np.arange(n) * sim.sample_period
    return sim.step_samples(n, whisk_angles=0.25 - 0.25 * np.cos(2 * np.pi * 4.0 * t))


def reference_g1(**kwargs) -> np.ndarray:
    sim = WhiskerSimulator(rig='g1', object_name='hemicylinder_50', seed=3, **kwargs)
    sim.set_arm_target([-0.150, 0.0, 0.129], 0.01)
    return whisk_over_object(sim)


def reference_stage(**kwargs) -> np.ndarray:
    sim = WhiskerSimulator(rig='stage', seed=5, **kwargs)
    sim.set_stage_setpoint(-0.01, 0.15, 0.1, 0.0)
    return sim.step_samples(300)


# -- profiles -----------------------------------------------------------------------------
def test_both_profiles_load_and_ideal_is_all_zero():
    assert {'ideal', 'realistic'} <= set(profile_names())
    assert load_profile('ideal').is_ideal
    realistic = load_profile('realistic')
    assert not realistic.is_ideal
    for level, keys in MAGNITUDES.items():
        for key, unit in keys.items():
            m = realistic.magnitudes[level][key]
            assert m.unit == unit and m.source, f'{level}.{key} needs a unit and a source'
            assert m.source == 'calibrated' or m.source.split(':')[0] in ('paper', 'datasheet', 'estimate')


def test_calibrated_magnitudes_scale_with_the_rig_calibration():
    p = only('session', 'hall_offset_drift', 0.002, source='calibrated', scale=1.5)
    assert p.value('session', 'hall_offset_drift', 'g1') == pytest.approx(0.003)
    q = only('session', 'hall_offset_drift', 0.002, source='estimate: fixed', scale=1.5)
    assert q.value('session', 'hall_offset_drift', 'g1') == 0.002


def test_ideal_profile_reproduces_the_nominal_robot_bit_for_bit():
    ref = np.load(REFERENCE)  # recorded from the simulator before the variability model existed
    assert np.array_equal(reference_g1(variability='ideal'), ref['g1'])
    assert np.array_equal(reference_stage(variability='ideal'), ref['stage'])


# -- reproducibility ----------------------------------------------------------------------
@pytest.mark.parametrize('trace', [reference_g1, reference_stage])
def test_same_seeds_give_bit_identical_output(trace):
    a = trace(variability='realistic', robot_seed=4, session_seed=7)
    b = trace(variability='realistic', robot_seed=4, session_seed=7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, trace(variability='realistic', robot_seed=4, session_seed=8))


def test_reset_replays_the_session_and_new_session_differs():
    sim = WhiskerSimulator(rig='g1', object_name='hemicylinder_50', variability='realistic', session_seed=1)
    first = whisk_over_object(sim)
    sim.reset()
    assert np.array_equal(whisk_over_object(sim), first)
    sim.new_session(2)
    assert not np.array_equal(whisk_over_object(sim), first)


def test_another_session_redraws_the_session_but_keeps_the_robot():
    a = Variability.create('realistic', rig='g1', robot_seed=3, session_seed=1)
    b = Variability.create('realistic', rig='g1', robot_seed=3, session_seed=2)
    c = Variability.create('realistic', rig='g1', robot_seed=4, session_seed=1)
    assert a.robot == b.robot and a.robot != c.robot
    assert a.session != b.session and a.session != c.session
    described = a.describe(4)
    assert described['robot_seed'] == 3 and described['session_seed'] == 1
    assert len(described['robot']) == 4 and len(described['session']['hall_offset']) == 4
    # describe() is all it takes to rebuild the session: the seeds and the profile
    again = Variability.create(
        described['profile'],
        rig=described['rig'],
        robot_seed=described['robot_seed'],
        session_seed=described['session_seed'],
    )
    assert again.describe(4) == described


def test_row_count_does_not_change_the_first_rows_draws():
    one = WhiskerSimulator(rig='g1', rows=1, variability='realistic', robot_seed=2).describe_variability()
    six = WhiskerSimulator(rig='g1', rows=6, variability='realistic', robot_seed=2).describe_variability()
    assert six['robot'][:4] == one['robot']


# -- each source, its magnitude -------------------------------------------------------------
def _sim(profile, rig='g1', **kwargs):
    kwargs.setdefault('object_name', 'hemicylinder_50' if rig == 'g1' else 'pole')
    return WhiskerSimulator(rig=rig, variability=profile, **kwargs)


def test_hall_gain_drift_scales_the_peak_deflection_by_its_draw():
    profile = only('session', 'hall_gain_drift', 0.02)
    sim = _sim(profile, session_seed=3)
    ideal = _sim('ideal')
    factors = np.array(sim.variability.session.hall_gain_factor[:4])[:, 0]
    sim.hall.noise_std = ideal.hall.noise_std = 0.0  # compare the signal, not the noise
    sim.hall.quantisation = ideal.hall.quantisation = 1e-9
    for s in (sim, ideal):
        s.set_arm_target([-0.150, 0.0, 0.129], 0.01)
    varied, nominal = whisk_over_object(sim), whisk_over_object(ideal)
    touched = np.ptp(nominal[:, :, 0], axis=0) > 0.05
    assert touched.sum() >= 2
    peak_v = np.max(np.abs(varied[:, :, 0] - 2.5), axis=0)[touched]
    peak_n = np.max(np.abs(nominal[:, :, 0] - 2.5), axis=0)[touched]
    assert peak_v / peak_n == pytest.approx(factors[touched], rel=0.002)
    assert np.any(np.abs(factors - 1.0) > 0.005)  # the draws are of the stated size


def test_hall_offset_drift_moves_the_resting_output_by_its_draw():
    profile = only('session', 'hall_offset_drift', 0.002)
    sim = _sim(profile, rig='stage', object_name='none', session_seed=5)
    ideal = _sim('ideal', rig='stage', object_name='none')
    shift = sim.step_samples(2000).mean(axis=0) - ideal.step_samples(2000).mean(axis=0)
    drawn = np.array(sim.variability.session.hall_offset[:1])
    assert shift == pytest.approx(drawn, abs=1e-4)  # 0.8 mV white noise / sqrt(2000) + ADC


def test_robot_hall_gain_offset_and_coupling_reach_the_sensor_model():
    profile = only('robot', 'hall_coupling', 0.02)
    sim = _sim(profile, robot_seed=1)
    c = sim.hall.coupling
    drawn = np.array([w.hall_coupling for w in sim.variability.robot.whiskers[:4]])
    assert c[:, 0, 1] == pytest.approx(0.02 + drawn[:, 0]) and c[:, 1, 0] == pytest.approx(0.02 + drawn[:, 1])
    gain = _sim(only('robot', 'hall_gain', 0.05), robot_seed=1)
    factors = np.array([w.hall_gain_factor for w in gain.variability.robot.whiskers[:4]])
    assert gain.hall.gain == pytest.approx(40.0 * factors)
    assert np.std(factors) == pytest.approx(0.05, rel=0.6)


def test_magnet_misalignment_turns_the_hall_axes():
    sim = _sim(only('robot', 'magnet_misalignment', 0.05), robot_seed=2)
    angle = sim.variability.robot.whiskers[0].magnet_angle
    theta = np.array([[0.01, 0.0]] + [[0.0, 0.0]] * 3)
    out = sim.hall.ideal(theta[None])[0, 0] - sim.hall.offset[0]
    nominal = np.array([[1.0, 0.02], [0.02, 1.0]]) @ np.array([math.cos(angle), math.sin(angle)]) * 0.4
    assert out == pytest.approx(nominal, rel=1e-9)


def _joint_stiffness(sim, joint):
    return float(sim.model.jnt_stiffness[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, joint)])


def test_module_spread_reaches_the_beams():
    nominal = _sim('ideal')
    for key, check in [
        (
            'whisker_length',
            lambda w, s, n: (
                s.built.whiskers[0].chain.spec.length / n.built.whiskers[0].chain.spec.length
                == pytest.approx(w.length_factor)
            ),
        ),
        (
            'whisker_diameter',
            lambda w, s, n: (
                s.built.whiskers[0].chain.spec.base_radius / n.built.whiskers[0].chain.spec.base_radius
                == pytest.approx(w.diameter_factor)
            ),
        ),
        (
            'youngs_modulus',
            lambda w, s, n: (
                _joint_stiffness(s, 'r0w0_s0_x') / _joint_stiffness(n, 'r0w0_s0_x') == pytest.approx(w.youngs_factor)
            ),
        ),
        (
            'follicle_stiffness',
            lambda w, s, n: (
                _joint_stiffness(s, 'r0w0_follicle_x') / _joint_stiffness(n, 'r0w0_follicle_x')
                == pytest.approx(w.follicle_factor)
            ),
        ),
    ]:
        sim = _sim(only('robot', key, 0.05), robot_seed=3)
        draw = sim.variability.robot.whiskers[0]
        assert check(draw, sim, nominal), key


def test_rest_curvature_bends_the_unloaded_whisker_as_a_circular_arc():
    kappa = 0.5
    sim = WhiskerSimulator(
        rig='stage', object_name='none', variability=only('robot', 'rest_curvature', kappa), robot_seed=1
    )
    straight = WhiskerSimulator(rig='stage', object_name='none', variability='ideal')
    for s in (sim, straight):
        s.config = copy.deepcopy(s.config)
    k = sim.variability.robot.whiskers[0].rest_curvature
    assert abs(k) > 0.05
    # compare the rest shapes without gravity sag: from the models at qpos = 0
    tips = []
    for s in (sim, straight):
        d = mujoco.MjData(s.model)
        mujoco.mj_forward(s.model, d)
        s.data = d
        tips.append(s.whisker_polylines()[0][-1])
    length = sim.built.whiskers[0].chain.spec.length
    # tip offset of an arc, measured along local x (world x on the stage rig): about k L^2 / 2
    assert tips[0][0] - tips[1][0] == pytest.approx(k * length**2 / 2.0, rel=0.1)


def test_object_placement_and_head_mounting_move_the_model():
    sim = _sim(only('session', 'object_position', 0.001), session_seed=4)
    ideal = _sim('ideal')
    body = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, 'object')
    dx, dy, _ = sim.variability.session.object_offset
    assert sim.model.body_pos[body][:2] - ideal.model.body_pos[body][:2] == pytest.approx([dx, dy])
    assert sim.ground_truth()['head_in_object'] == pytest.approx(ideal.ground_truth()['head_in_object'])
    tall = _sim(only('session', 'object_height', 0.001), session_seed=4)
    assert tall.model.body_pos[body][2] == pytest.approx(tall.variability.session.object_offset[2])
    mount = _sim(only('session', 'head_mounting', 0.001), session_seed=4)
    module = mujoco.mj_name2id(mount.model, mujoco.mjtObj.mjOBJ_BODY, 'r0w2_module')
    assert mount.model.body_pos[module] - ideal.model.body_pos[module] == pytest.approx(
        mount.variability.session.mounting_offset
    )


def test_arm_repeatability_offsets_the_true_head_but_not_the_reported_one():
    sim = _sim(only('trial', 'arm_repeatability', 0.0005), session_seed=2)
    target = np.array([-0.146, 0.0, 0.130])
    sim.set_arm_target(target, 0.05)
    error = sim._arm_error[1]
    while sim._tracker.moving:
        sim.step_samples(10)
    sim.step_samples(10)
    assert sim.head_position == pytest.approx(target)
    assert sim.data.mocap_pos[sim._head_mocap] - target == pytest.approx(error, abs=1e-12)
    assert np.linalg.norm(error) > 1e-5


def test_whisk_jitter_scales_the_cycle_and_shifts_it_in_time():
    sim = _sim(only('trial', 'whisk_amplitude', 0.02))
    traj = WhiskTrajectory(
        (0, 1, 2, 3), np.array([0, 250_000_000, 500_000_000]), np.array([[0.0] * 4, [0.5] * 4, [0.0] * 4])
    )
    state = copy.deepcopy(sim.variability._whisk_rng.bit_generator.state)
    varied = sim.vary_whisk(traj)
    sim.variability._whisk_rng.bit_generator.state = state
    factor, _ = sim.variability.whisk_jitter()
    assert np.ptp(varied.angles, axis=0) == pytest.approx(0.5 * factor)
    shifted = _sim(only('trial', 'whisk_phase', 0.002)).vary_whisk(traj)
    assert np.array_equal(shifted.angles, traj.angles)
    assert len(set(shifted.times_ns - traj.times_ns)) == 1 and shifted.times_ns[0] != 0
    assert _sim('ideal').vary_whisk(traj) is traj


def test_friction_is_redrawn_per_trial():
    sim = _sim(only('trial', 'friction', 0.1), session_seed=1)
    nominal = _sim('ideal').model.geom_friction[:, 0]
    factors = [sim.begin_trial()['friction_factor'] for _ in range(200)]
    assert sim.model.geom_friction[:, 0] == pytest.approx(nominal * factors[-1])
    assert np.std(factors) == pytest.approx(0.1, rel=0.2)


def test_stage_trial_draws_repeatability_latency_and_duty_phase():
    sim = _sim(only('trial', 'stage_repeatability', 1e-4), rig='stage', session_seed=1)
    draws = sim.begin_trial()
    sim.set_stage_setpoint(-0.02, 0.15)
    assert sim.data.ctrl[sim._stage_pos_act] - np.array([-0.02, 0.15]) == pytest.approx(sim._stage_error)
    assert draws['latency_delta'] == 0.0 and draws['duty_cycle_phase'] == 0.0
    lat = _sim(only('trial', 'stage_latency', 0.02), rig='stage', session_seed=1)
    deltas = [lat.begin_trial()['latency_delta'] for _ in range(300)]
    assert np.std(deltas) == pytest.approx(0.02, rel=0.2)
    phase = _sim(only('trial', 'stage_duty_cycle_phase', 1.0), rig='stage', session_seed=1)
    phases = [phase.begin_trial()['duty_cycle_phase'] for _ in range(300)]
    assert 0.0 <= min(phases) and max(phases) < 1.0 and np.mean(phases) == pytest.approx(0.5, abs=0.06)


def test_follicle_creep_is_a_per_trial_log_normal_stiffness_factor():
    sim = _sim(only('trial', 'stage_follicle_creep', 0.1), rig='stage', session_seed=1)
    nominal = _sim('ideal', rig='stage').model.jnt_stiffness[sim._follicle_joints]
    factors = [sim.begin_trial()['follicle_factor'] for _ in range(400)]
    assert sim.model.jnt_stiffness[sim._follicle_joints] == pytest.approx(nominal * factors[-1])
    assert min(factors) > 0 and np.std(np.log(factors)) == pytest.approx(0.1, rel=0.15)
    assert _sim('ideal', rig='stage').begin_trial()['follicle_factor'] == 1.0
    assert _sim(only('trial', 'friction', 0.1), rig='g1').begin_trial()['follicle_factor'] == 1.0


def test_follicle_creep_changes_the_base_bending_by_its_factor():
    """The pole pushes the whisker a given distance: a follicle 10 % softer bends 10 % further at
    the base (the beam is the stiffer part of the whisker's compliance here)."""
    bends = []
    for factor in (1.0, 1.1):
        sim = WhiskerSimulator(rig='stage', seed=5, variability='ideal')
        sim.model.jnt_stiffness[sim._follicle_joints] *= factor
        sim.set_stage_setpoint(-0.0045, 0.15)
        sim.step_samples(600)
        bends.append(np.abs(sim.base_deflection()[0]).max())
    assert bends[0] > 5e-4
    assert bends[0] / bends[1] == pytest.approx(1.1, rel=0.03)


def test_pink_noise_has_its_stated_std_and_a_one_over_f_spectrum():
    noise = SensorNoise(
        n_whiskers=1, sample_period=1e-3, pink_std=3e-4, walk_std=0.0, band=(0.05, 500.0), rng=np.random.default_rng(1)
    )
    x = noise.sample(2**17)[:, 0, 0]
    assert x.std() == pytest.approx(3e-4, rel=0.25)  # dominated by the slowest pole over 131 s
    f = np.fft.rfftfreq(x.size, 1e-3)
    power = np.abs(np.fft.rfft(x)) ** 2
    bands = [(f >= lo) & (f < 2 * lo) for lo in (1.0, 10.0, 100.0)]
    slope = np.polyfit(np.log10([1.5, 15.0, 150.0]), np.log10([power[b].mean() for b in bands]), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.2)


def test_offset_walk_grows_with_the_square_root_of_time():
    runs = [
        SensorNoise(
            n_whiskers=50,
            sample_period=1e-3,
            pink_std=0.0,
            walk_std=1e-5,
            band=(0.05, 500.0),
            rng=np.random.default_rng(i),
        ).sample(4000)
        for i in range(4)
    ]
    end = np.concatenate([r[-1].ravel() for r in runs])
    assert end.std() == pytest.approx(1e-5 * math.sqrt(4.0), rel=0.15)


def test_noise_stream_does_not_depend_on_the_batch_size():
    def make():
        return SensorNoise(
            n_whiskers=2,
            sample_period=1e-3,
            pink_std=1e-3,
            walk_std=1e-4,
            band=(0.05, 500.0),
            rng=np.random.default_rng(0),
        )

    whole = make().sample(137)
    b = make()
    cut = np.concatenate([b.sample(10), b.sample(50), b.sample(77)])
    c = make()
    single = np.concatenate([c.sample(1) for _ in range(137)])
    # Bit for bit: a simulator stepped in batches must give the Hall samples of single steps.
    assert np.array_equal(whole, cut) and np.array_equal(whole, single)


# -- bad input ----------------------------------------------------------------------------
def _write(tmp_path, mutate):
    raw = copy.deepcopy(_RAW)
    mutate(raw)
    path = tmp_path / 'variability.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize(
    'mutate, expected',
    [
        (
            lambda raw: raw['profiles']['realistic']['session']['hall_offset_drift'].update(value=-0.001),
            'profiles.realistic.session.hall_offset_drift: must be a finite number >= 0',
        ),
        (
            lambda raw: raw['profiles']['realistic']['noise']['pink'].update(value=float('nan')),
            'profiles.realistic.noise.pink: must be a finite number >= 0',
        ),
        (lambda raw: raw['profiles']['realistic'].pop('trial'), 'profiles.realistic.trial: missing section'),
        (
            lambda raw: raw['profiles']['realistic']['robot'].pop('youngs_modulus'),
            'profiles.realistic.robot.youngs_modulus: missing',
        ),
        (
            lambda raw: raw['profiles']['realistic']['robot']['hall_gain'].update(unit='percent'),
            "profiles.realistic.robot.hall_gain: unit must be 'relative'",
        ),
        (
            lambda raw: raw['profiles']['realistic']['robot']['whisker_length'].update(value=0.5),
            'profiles.realistic.robot.whisker_length: must be a finite number 0 .. 0.2',
        ),
    ],
)
def test_bad_magnitudes_are_refused_in_one_line_naming_the_key(tmp_path, mutate, expected):
    path = _write(tmp_path, mutate)
    with pytest.raises(VariabilityError) as info:
        WhiskerSimulator(rig='g1', variability='realistic', variability_file=path)
    message = str(info.value)
    assert expected in message and str(path) in message and '\n' not in message


def test_unknown_profile_and_bad_seed_are_refused():
    with pytest.raises(
        VariabilityError,
        match=r"unknown variability profile 'realstic': expected one of "
        r"\['ideal', 'realistic'\]",
    ):
        WhiskerSimulator(variability='realstic')
    with pytest.raises(VariabilityError, match='seeds must be integers >= 0, got -1'):
        WhiskerSimulator(variability='realistic', session_seed=-1)


def test_robot_and_session_draws_have_the_profiles_spread():
    profile = load_profile('realistic')
    draws = [Variability.create(profile, rig='g1', robot_seed=i, session_seed=i) for i in range(60)]
    v = lambda level, key: profile.value(level, key, 'g1')  # noqa: E731
    robot = [w for d in draws for w in d.robot.whiskers]  # 60 robots x 24 modules
    for attr, key, centre in [
        ('length_factor', 'whisker_length', 1.0),
        ('diameter_factor', 'whisker_diameter', 1.0),
        ('youngs_factor', 'youngs_modulus', 1.0),
        ('rest_curvature', 'rest_curvature', 0.0),
        ('follicle_factor', 'follicle_stiffness', 1.0),
        ('magnet_angle', 'magnet_misalignment', 0.0),
    ]:
        values = np.array([getattr(w, attr) for w in robot])
        assert values.std() == pytest.approx(v('robot', key), rel=0.1), key
        assert values.mean() == pytest.approx(centre, abs=0.2 * v('robot', key)), key
    offsets = np.array([d.session.hall_offset for d in draws]).ravel()
    assert offsets.std() == pytest.approx(v('session', 'hall_offset_drift'), rel=0.1)
    gains = np.array([d.session.hall_gain_factor for d in draws]).ravel()
    assert gains.std() == pytest.approx(v('session', 'hall_gain_drift'), rel=0.1)
    placement = np.array([d.session.object_offset for d in draws])
    assert placement[:, :2].std() == pytest.approx(v('session', 'object_position'), rel=0.25)
    assert placement[:, 2].std() == pytest.approx(v('session', 'object_height'), rel=0.35)
