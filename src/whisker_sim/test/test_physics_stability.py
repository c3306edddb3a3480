"""Long runs at default settings: no NaN, no blow-up, against every object of both rigs."""

import numpy as np
import pytest

from whisker_sim.config import load_robot_config
from whisker_sim.simulator import WhiskerSimulator

CONFIG = load_robot_config()
SECONDS = 60.0
BLOCK = 500


def _healthy(sim):
    assert np.all(np.isfinite(sim.data.qpos)) and np.all(np.isfinite(sim.data.qvel))
    whisker_dofs = np.abs(sim.joint_positions()[[not n.startswith('stage') for n in sim.joint_names]])
    assert whisker_dofs.max() < 1.5  # no joint folded over
    assert np.abs(sim.data.qvel).max() < 1e3
    assert sim.take_physics_warnings() == []  # MuJoCo raised no warning in any physics call


@pytest.mark.slow
@pytest.mark.parametrize('object_name', CONFIG.object_names('g1'))
def test_g1_whisking_for_a_minute_over_the_object(object_name):
    sim = WhiskerSimulator(CONFIG, rig='g1', object_name=object_name)
    home = np.array(CONFIG.g1_rig.head.home)
    # 2 Hz whisking of 0.3 rad while the head sweeps 100 mm along x and 10 mm down.
    sim.set_arm_target(home + [-0.05, 0.0, 0.0], 0.05)
    sim.step_samples(1000)
    sim.set_arm_target(home + [0.05, 0.0, -0.01], 0.1 / (SECONDS - 1.0))
    t = np.arange(BLOCK) * sim.sample_period
    total = 0
    while total < SECONDS / sim.sample_period:
        phase = 2 * np.pi * 2.0 * (t + total * sim.sample_period)
        volts = sim.step_samples(BLOCK, whisk_angles=0.15 * (1.0 - np.cos(phase)))
        total += BLOCK
        assert np.all(np.isfinite(volts))
    _healthy(sim)


@pytest.mark.slow
def test_stage_trials_for_a_minute():
    sim = WhiskerSimulator(CONFIG, rig='stage')
    stage = CONFIG.stage_rig.stage
    rng = np.random.default_rng(1)
    elapsed = 0.0
    while elapsed < SECONDS:
        radial, speed = rng.uniform(0.08, 0.18), rng.uniform(0.036, 0.216)
        side = rng.choice([-1.0, 1.0])
        sim.set_stage_setpoint(-side * 0.03, radial)
        sim.step_samples(400)
        sim.set_stage_setpoint(-side * 0.03, radial, side * speed, 0.0)
        sim.step_samples(500)  # into the whisker, then 'latency' past contact
        sim.set_stage_setpoint(-side * 0.03, radial, -side * stage.max_speed, 0.0)
        sim.step_samples(300)  # full-speed retraction
        elapsed += 1.2
        _healthy(sim)
