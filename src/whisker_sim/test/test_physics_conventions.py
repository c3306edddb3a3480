"""Sign and axis conventions of the Hall outputs (documented in the package README)."""

import numpy as np
import pytest

from whisker_sim.config import load_robot_config
from whisker_sim.simulator import WhiskerSimulator
from whisker_sim.validation import set_tip_force

CONFIG = load_robot_config()
QUIET = {'stage_rig.hall.noise_std': 0.0, 'g1_rig.hall.noise_std': 0.0}


def _hall_change(sim, force, samples=400):
    before = sim.step_samples(50).mean(axis=0)
    for _ in range(samples // 50):
        set_tip_force(sim, force)
        volts = sim.step_samples(50)
    return (volts[-1] - before)[0]


@pytest.mark.parametrize('axis', [0, 1])
def test_stage_whisker_push_along_world_axes(axis):
    # Stage rig: shaft along world +y; Hall x positive for a push toward world +x,
    # Hall y positive for a push toward world -z.
    sim = WhiskerSimulator(CONFIG.with_overrides(QUIET), rig='stage', object_name='none')
    direction = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])[axis]
    change = _hall_change(sim, 5e-3 * direction)
    assert change[axis] > 0.05
    coupling = CONFIG.stage_rig.hall.coupling
    other = 1 - axis
    assert change[other] == pytest.approx(coupling[other][axis] * change[axis], abs=0.0025)


def test_stage_pole_moving_in_plus_x_gives_positive_hall_x():
    sim = WhiskerSimulator(CONFIG.with_overrides(QUIET), rig='stage')
    rest = sim.step_samples(20).mean(axis=0)
    sim.set_stage_setpoint(-0.01, 0.12, 0.1, 0.0)
    volts = sim.step_samples(300)
    assert sim.in_contact()[0]
    assert volts[:, 0, 0].max() - rest[0, 0] > 0.1
    assert volts[:, 0, 0].min() - rest[0, 0] > -0.003


@pytest.mark.parametrize('axis', [0, 1])
def test_g1_whisker_push_along_follicle_axes(axis):
    # G1: follicle-frame +x is the retraction direction, +y = +z x (+x); a push along either
    # gives a positive change of that Hall axis.
    sim = WhiskerSimulator(CONFIG.with_overrides(QUIET), rig='g1', object_name='none')
    direction = sim.built.whiskers[3].axes[axis]  # the head body is not rotated
    before = sim.step_samples(50).mean(axis=0)
    for _ in range(8):
        set_tip_force(sim, 1e-3 * direction, whisker=3)
        volts = sim.step_samples(50)
    change = volts[-1] - before
    assert change[3, axis] > 0.05
    assert np.all(np.abs(change[:3]) < 0.005)  # the other whiskers feel nothing


def test_g1_protraction_against_object_gives_positive_hall_x():
    sim = WhiskerSimulator(CONFIG.with_overrides(QUIET), rig='g1', object_name='hemicylinder_50')
    rest = sim.step_samples(20).mean(axis=0)
    volts = sim.step_samples(400, whisk_angles=np.linspace(0.0, 0.2, 400))
    contacted = sim.in_contact()
    assert contacted.any()
    peak = volts[:, :, 0].max(axis=0) - rest[:, 0]
    assert np.all(peak[contacted] > 0.05)  # bent backward by the object: Hall x up
