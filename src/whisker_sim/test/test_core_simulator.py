"""WhiskerSimulator API: shapes, commands and their limits, contact signals, reproducibility."""

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from whisker_sim.config import load_robot_config
from whisker_sim.kinematics import LimitedAccelerationTracker
from whisker_sim.model_builder import build_model, g1_module_geometry, model_bytes
from whisker_sim.simulator import WhiskerSimulator

CONFIG = load_robot_config()
NOISE = CONFIG.g1_rig.hall.noise_std


@pytest.fixture(scope='module')
def g1():
    return WhiskerSimulator(CONFIG)


def test_g1_api_shapes_and_names(g1):
    g1.reset()
    assert g1.rig == 'g1' and g1.object_name == 'hemicylinder_50'
    assert g1.whisker_names == ['r0w0', 'r0w1', 'r0w2', 'r0w3']
    assert g1.sample_period == 0.001 and g1.timestep == 0.0005
    assert g1.step_sample().shape == (4, 2)
    assert g1.step_samples(9).shape == (9, 4, 2)
    assert g1.sample_index == 10 and g1.time == pytest.approx(0.01)
    assert g1.base_deflection().shape == (4, 2) and g1.in_contact().shape == (4,)
    assert len(g1.joint_names) == g1.joint_positions().size == g1.joint_velocities().size == g1.model.njnt
    lines = g1.whisker_polylines()
    assert len(lines) == 4 and all(line.shape == (g1.segments + 1, 3) for line in lines)
    lengths = [np.linalg.norm(np.diff(line, axis=0), axis=1).sum() for line in lines]
    assert lengths == pytest.approx(CONFIG.g1_rig.whisker.lengths, rel=0.01)
    assert {m['shape'] for m in g1.scene_markers()} <= {'cylinder', 'box'}
    assert '<mujoco' in g1.to_xml()


def test_resting_tips_sit_at_the_papers_radial_distances(g1):
    g1.reset()
    head = g1.head_position
    tips = np.array([line[-1] for line in g1.whisker_polylines()])
    radial = tips[:, 0] - head[0]
    assert radial == pytest.approx(CONFIG.g1_rig.head.tip_radial_distances, abs=0.002)
    depth = CONFIG.g1_rig.head.tip_plane_depth
    assert tips[:, 2] == pytest.approx(head[2] - depth, abs=0.002)  # gravity sags them a little
    _, angles = g1_module_geometry(CONFIG)
    assert np.all((angles > 0.3) & (angles < 1.0))  # all pointing out and down


def test_six_rows_are_radially_symmetric():
    sim = WhiskerSimulator(CONFIG, rows=6, object_name='none')
    assert len(sim.whisker_names) == 24 and sim.whisker_names[-1] == 'r5w3'
    head = sim.head_position
    tips = np.array([line[-1] for line in sim.whisker_polylines()]).reshape(6, 4, 3) - head
    radius = np.hypot(tips[..., 0], tips[..., 1])
    assert np.allclose(radius, radius[0], atol=1e-6)
    azimuth = np.arctan2(tips[:, 0, 1], tips[:, 0, 0])
    expected = np.radians([0, 60, 120, 180, 240, 300])
    assert np.allclose(np.exp(1j * azimuth), np.exp(1j * expected), atol=1e-6)


def test_lowering_the_head_onto_the_object_deflects_only_the_whiskers_over_it(g1):
    g1.reset(seed=1)
    baseline = g1.step_samples(200)
    target = g1.head_position - [0.0, 0.0, 0.012]
    g1.set_arm_target(target, 0.02)
    g1.step_samples(1500)
    assert np.allclose(g1.head_position, target) and np.allclose(g1.head_velocity, 0.0)
    pressed = g1.step_samples(200)
    change = np.abs(pressed[..., 0].mean(axis=0) - baseline[..., 0].mean(axis=0))
    touching = g1.in_contact()
    # Whiskers 1 and 2 reach the 50 mm cylinder (25 mm radius) 15 mm either side of its axis;
    # the tips of 0 and 3, 45 mm out, are over the table 100 mm lower.
    assert touching.tolist() == [False, True, True, False]
    assert np.all(change[touching] > 50 * NOISE)
    assert np.all(change[~touching] < 3 * NOISE)
    assert g1.contact_points().shape[1] == 3 and len(g1.contact_points()) >= 2
    truth = g1.ground_truth()
    assert truth['head_in_object'] == pytest.approx(target - [0.0, 0.0, 0.0])
    assert truth['object_index'] == 2 and truth['object_diameter'] == 0.05


def test_arm_motion_respects_speed_and_acceleration_limits():
    tracker = LimitedAccelerationTracker([0.0, 0.0, 0.0], max_acceleration=1.0)
    tracker.set_target([0.1, 0.0, 0.0], 0.25)
    speeds, steps = [], 0
    while tracker.moving:
        tracker.step(0.001)
        speeds.append(tracker.velocity[0])
        steps += 1
    assert np.allclose(tracker.position, [0.1, 0.0, 0.0])
    assert max(speeds) == pytest.approx(0.25)
    changes = np.abs(np.diff(speeds))
    assert changes[:-1].max() <= 1.0 * 0.001 + 1e-12  # acceleration limit on every step
    assert changes[-1] <= 2.0 * 0.001 + 1e-12  # but the landing one (a residual speed)
    assert steps * 0.001 == pytest.approx(0.1 / 0.25 + 0.25 / 1.0, abs=0.005)  # trapezoid time


def test_arm_and_whisk_command_errors(g1):
    with pytest.raises(ValueError, match='workspace'):
        g1.set_arm_target([1.0, 0.0, 0.2], 0.1)
    with pytest.raises(ValueError, match='finite'):
        g1.set_arm_target([math.nan, 0.0, 0.2], 0.1)
    with pytest.raises(ValueError, match='max_speed'):
        g1.set_arm_target([0.0, 0.0, 0.2], 0.0)
    with pytest.raises(ValueError, match='finite'):
        g1.set_whisk_angle(math.nan)
    with pytest.raises(ValueError, match='XY stage'):
        g1.set_stage_setpoint(0.0, 0.1)
    g1.set_whisk_angle(5.0)  # clipped to the servo range
    assert g1.whisk_target[0] == CONFIG.g1_rig.whisking.angle_range[1]
    g1.set_whisk_angle([0.1, 0.2, 0.3, 0.4])
    assert g1.whisk_target == pytest.approx([0.1, 0.2, 0.3, 0.4])
    g1.step_samples(100)  # the servo targets get there at the motors' pace
    assert g1.data.ctrl[:4] == pytest.approx([0.1, 0.2, 0.3, 0.4])


def test_whisking_servo_tracks_the_protraction_angle(g1):
    g1.reset()
    g1.set_whisk_angle(0.1)
    g1.step_samples(200)
    names = [f'{w}_protraction' for w in g1.whisker_names]
    angles = g1.joint_positions()[[g1.joint_names.index(n) for n in names]]
    assert angles == pytest.approx(0.1, abs=0.002)


def test_same_seed_same_data_and_different_seed_different_noise(g1):
    angles = 0.1 * (1 - np.cos(np.linspace(0, 4 * np.pi, 300)))
    g1.reset(seed=11)
    a = g1.step_samples(300, whisk_angles=angles)
    g1.reset(seed=11)
    b = g1.step_samples(300, whisk_angles=angles)
    g1.reset(seed=12)
    c = g1.step_samples(300, whisk_angles=angles)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.abs(a - c).max() < 10 * NOISE  # only the noise differs


def test_stage_pole_contact_versus_pole_beyond_the_tip():
    sim = WhiskerSimulator(CONFIG, rig='stage', seed=2)
    noise = CONFIG.stage_rig.hall.noise_std
    results = {}
    for radial in (0.12, 0.20):  # the whisker is 185 mm long
        sim.reset()
        sim.set_stage_setpoint(-0.03, radial)
        baseline = sim.step_samples(300)[:, 0, 0]
        assert sim.ground_truth()['pole_radial_distance'] == pytest.approx(radial, abs=1e-4)
        sim.set_stage_setpoint(-0.03, radial, 0.1, 0.0)
        moving = sim.step_samples(500)[:, 0, 0]
        results[radial] = np.abs(moving - baseline.mean()).max()
    assert results[0.12] > 50 * noise
    assert results[0.20] < 5 * noise


def test_stage_follows_setpoint_velocity_and_stops():
    sim = WhiskerSimulator(CONFIG, rig='stage', object_name='none')
    sim.set_stage_setpoint(0.0, 0.3)
    sim.step_samples(500)
    assert sim.stage_position == pytest.approx([0.0, 0.3], abs=1e-5)
    sim.set_stage_setpoint(0.0, 0.3, 0.2, 0.0)
    sim.step_samples(200)
    assert sim.stage_velocity == pytest.approx([0.2, 0.0], abs=0.002)
    assert sim.stage_position[0] == pytest.approx(0.04, abs=2e-4)
    sim.set_stage_setpoint(0.05, 0.3)
    sim.step_samples(300)
    assert sim.stage_position == pytest.approx([0.05, 0.3], abs=1e-5)  # within repeatability


def test_stage_setpoints_in_one_batch_are_those_given_sample_by_sample():
    """A batch carrying setpoints (``stage_setpoints``) steps bit for bit as single samples with
    each setpoint given before its sample: feed-forward, a setpoint at rest, one clipped at the
    range's edge and played past the extrapolation horizon, the trial's repeatability error
    (realistic profile); ``batch_readings`` are the readings after each of those samples."""
    schedule = [
        (0, -0.06, 0.15, 0.1, 0.0),
        (25, -0.0575, 0.15, 0.0, 0.0),
        (40, -0.0575, 0.16, 0.0, -0.2),
        (41, -0.0575, 0.1598, 0.0, -0.2),
        (100, 0.17, 0.2, 0.5, 0.0),
    ]
    batched, single = (
        WhiskerSimulator(CONFIG, rig='stage', object_name='none', variability='realistic', seed=3) for _ in range(2)
    )
    assert np.any(batched._stage_error != 0.0)
    n = 800  # the last setpoint expires at sample 600
    hall = batched.step_samples(n, stage_setpoints=schedule)
    readings = batched.batch_readings()
    given = {k: sp for k, *sp in schedule}
    expected, bend, stage, touching = [], [], [], []
    for k in range(n):
        if k in given:
            single.set_stage_setpoint(*given[k])
        expected.append(single.step_sample())
        bend.append(single.base_deflection())
        stage.append(single.stage_position)
        touching.append(single.in_contact())
    assert np.array_equal(hall, np.array(expected))
    assert np.array_equal(readings.base_deflection, np.array(bend))
    assert np.array_equal(readings.stage_position, np.array(stage))
    assert np.array_equal(readings.in_contact, np.array(touching))
    assert readings.stage_position[:, 0].max() > 0.17  # the clipped setpoint was played
    assert np.array_equal(batched.data.ctrl, single.data.ctrl) and not batched._stage_ff_active
    assert np.array_equal(batched.step_samples(50), np.array([single.step_sample() for _ in range(50)]))
    assert np.array_equal(batched.data.qpos, single.data.qpos) and batched.time == single.time
    with pytest.raises(ValueError, match='must increase'):
        batched.step_samples(10, stage_setpoints=[(3, 0.0, 0.2, 0.0, 0.0), (3, 0.0, 0.2, 0.0, 0.0)])
    with pytest.raises(ValueError, match='outside the range'):
        batched.step_samples(10, stage_setpoints=[(0, 0.0, 0.2, 0.0, 0.0), (5, 0.3, 0.2, 0.0, 0.0)])
    assert batched.time == single.time  # a bad schedule steps nothing


def test_step_samples_is_bit_identical_to_a_loop_of_mj_step():
    """The rollout per batch changes nothing in the physics: same Hall output, same final state,
    also with an external force applied (the rollout starts from a reset mjData)."""
    looped, rolled = (WhiskerSimulator(CONFIG, rig='g1', seed=4) for _ in range(2))
    angles = 0.15 * (1.0 - np.cos(np.linspace(0.0, 2.0 * np.pi, 400)))
    for sim in (looped, rolled):
        sim.data.xfrc_applied[sim.model.nbody - 1, 1] = 1e-4
    expected = []
    for k in range(0, 400, 10):
        for angle in angles[k : k + 10]:
            looped.data.ctrl[looped._whisk_act] = angle
            mujoco.mj_step(looped.model, looped.data, nstep=looped._substeps)
            expected.append(looped.data.qpos[looped._follicle_qpos].copy())
    got = np.concatenate([rolled.step_samples(10, whisk_angles=angles[k : k + 10]) for k in range(0, 400, 10)])
    assert np.array_equal(got, looped.hall(np.array(expected)))
    assert np.array_equal(rolled.data.qpos, looped.data.qpos) and np.array_equal(rolled.data.qvel, looped.data.qvel)
    assert rolled.data.xfrc_applied[rolled.model.nbody - 1, 1] == 1e-4 and rolled.time == pytest.approx(0.4)


def _assert_same_state(a, b):
    for field in ('joint_positions', 'joint_velocities', 'head_position', 'stage_position', 'in_contact'):
        assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=True), field


@pytest.mark.parametrize('rig', ['g1', 'stage'])
def test_sample_state_inside_a_batch_is_the_state_a_shorter_batch_ends_in(rig):
    """What a state topic publishes in the middle of a batch: one batch of 50 samples gives, after
    each 10th sample, the state (joints, head or pole, contacts) that batches of 10 end in."""
    coarse, fine = (WhiskerSimulator(CONFIG, rig=rig) for _ in range(2))
    for sim in (coarse, fine):
        if rig == 'g1':
            sim.set_arm_target([-0.14, 0.01, 0.13], 0.05)  # the head moves during the batches
        else:
            sim.set_stage_setpoint(0.03, 0.0, 0.05, 0.0)  # the pole moves during the batches
    angles = 0.3 * np.sin(np.linspace(0.0, np.pi, 600)) ** 2 if rig == 'g1' else np.full(600, None)
    touching = moved = 0
    for k in range(0, 600, 50):
        batch = None if rig == 'stage' else angles[k : k + 50]
        coarse.step_samples(50, whisk_angles=batch)
        for j in range(10, 51, 10):
            fine.step_samples(10, whisk_angles=None if rig == 'stage' else angles[k + j - 10 : k + j])
            _assert_same_state(coarse.sample_state(j), fine.state())
            touching += int(fine.state().in_contact.any())
        _assert_same_state(coarse.sample_state(50), coarse.state())
        moved += int(not np.array_equal(coarse.sample_state(10).joint_positions, coarse.state().joint_positions))
    assert moved == 12  # the states inside a batch differ from its end
    if rig == 'g1':
        assert 5 < touching < 60  # the sweep touches the object part of the time
    truth = coarse.ground_truth(coarse.sample_state(20))
    assert np.array_equal(truth['in_contact'], coarse.sample_state(20).in_contact)
    with pytest.raises(ValueError, match='1..50'):
        coarse.sample_state(51)


def test_stage_command_errors():
    sim = WhiskerSimulator(CONFIG, rig='stage')
    with pytest.raises(ValueError, match='outside the range'):
        sim.set_stage_setpoint(0.3, 0.1)
    with pytest.raises(ValueError, match='finite'):
        sim.set_stage_setpoint(0.0, math.inf)
    with pytest.raises(ValueError, match='max_speed'):
        sim.set_stage_setpoint(0.0, 0.1, 1.0, 0.0)
    with pytest.raises(ValueError, match='no whisking'):
        sim.set_whisk_angle(0.1)
    with pytest.raises(ValueError, match='no arm'):
        sim.set_arm_target([0.0, 0.0, 0.2], 0.1)
    assert np.isnan(sim.head_position).all()


def test_set_scene_switches_rig_and_object_without_a_new_instance():
    sim = WhiskerSimulator(CONFIG)
    sim.set_scene(object_name='hemicylinder_80')
    assert sim.ground_truth()['object_diameter'] == 0.08
    sim.set_scene(rig='stage')
    assert sim.object_name == 'pole' and sim.whisker_names == ['w0']
    sim.set_scene(rig='g1', rows=2)
    assert sim.object_name == 'hemicylinder_50' and len(sim.whisker_names) == 8
    with pytest.raises(ValueError, match='rows'):
        sim.set_scene(rows=7)


@pytest.mark.parametrize('rig', ['g1', 'stage'])
def test_composed_model_and_its_mjcf_text_are_the_same_model(rig):
    built = build_model(rig=rig, rows=2 if rig == 'g1' else 1)
    composed = built.compile()
    assert model_bytes(built.compile()) == model_bytes(composed)  # composing is deterministic
    dumped = mujoco.MjModel.from_xml_string(built.xml)  # the MJCF text: 6 significant digits
    assert bytes(dumped.names) == bytes(composed.names)
    for field in ('body_pos', 'body_mass', 'jnt_stiffness', 'dof_damping', 'geom_size', 'actuator_gainprm'):
        assert np.allclose(getattr(dumped, field), getattr(composed, field), rtol=1e-5, atol=1e-12), field
    assert composed.nu == (8 if rig == 'g1' else 4)  # 2 rows x 4 whisking motors; 2 stage axes x 2
    assert composed.joint(built.whiskers[0].beam_joints[0][0]).type == mujoco.mjtJoint.mjJNT_HINGE


def test_model_dump_from_the_command_line(tmp_path):
    out = tmp_path / 'model.xml'
    subprocess.run(
        [
            sys.executable,
            '-m',
            'whisker_sim.model_builder',
            '--rig',
            'g1',
            '--object',
            'hemicylinder_30',
            '--out',
            str(out),
        ],
        check=True,
        capture_output=True,
    )
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == 4 and model.nmocap == 1
    # Only whiskers collide with objects: no whisker-whisker or whisker-head pairs.
    whisker = model.geom_contype == 2
    assert np.all(model.geom_conaffinity[whisker] == 0)
    assert np.all(model.geom_contype[~whisker] == 0)


def _settled(sim: WhiskerSimulator) -> np.ndarray:
    """The full integration state right after a reset's settling."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(sim.model, spec))
    mujoco.mj_getState(sim.model, sim.data, state, spec)
    return state


def test_reset_reuses_the_settling_only_while_the_model_and_start_state_are_the_same():
    sim = WhiskerSimulator(rig='stage', object_name='pole')  # ideal: every reset settles alike
    sim.reset(1)
    first = _settled(sim)
    sim.reset(2)
    sim.reset(3)  # answered from the kept settling, confirmed against the model's binary
    assert sim._settle_cache is not None and sim._settle_cache[2] is not None
    assert np.array_equal(_settled(sim), first)
    assert np.array_equal(sim.data.sensordata, WhiskerSimulator(rig='stage', object_name='pole').data.sensordata)
    # A model changed behind the simulator's back settles afresh, as a new simulator with that change does.
    sim.model.opt.gravity[2] = -5.0
    sim.reset(4)
    fresh = WhiskerSimulator(rig='stage', object_name='pole')
    fresh.model.opt.gravity[2] = -5.0
    fresh.reset(4)
    assert not np.array_equal(_settled(sim), first)
    assert np.array_equal(_settled(sim), _settled(fresh))
