"""Whisker-object contact: smooth, graded G1 deflections; no pole tunnelling or early slip on the stage.

The G1 checks whisk at 2 Hz (raised cosine, 0.5 rad peak to peak around 0, the whisk generator's
default) over the 50 mm hemi-cylinder, as in the Lepora et al. (2012) sweep. ``chatter`` is the
RMS of the Hall x signal minus its 5 ms moving average while touching (content above about
200 Hz), ``bump`` the largest excursion of that average: a pressed whisker gives a smooth bump
(Lepora 2012, Fig. 2), so chatter must stay near the sensor noise (0.8 mV plus the 1 mV ADC
step), far below the bump. Before the contact fix (explicit joint stiffness, pyramidal friction
cone) the 50 mm whisker at +50 mm chattered at 0.36 V RMS on a 0.86 V bump.

The stage checks run the Evans et al. (2010) minimal-impingement protocol (``validation.
stage_push_and_retract``: 300 ms latency, 30 mm retraction at 720 mm/s).
"""

import numpy as np
import pytest

from whisker_sim.config import load_robot_config
from whisker_sim.simulator import WhiskerSimulator
from whisker_sim.validation import contact_smoothness, g1_whisk_at, stage_push_and_retract

CONFIG = load_robot_config()
REST = CONFIG.g1_rig.hall.offset[0]
RAILS = CONFIG.g1_rig.hall.rails


@pytest.fixture(scope='module')
def g1():
    return WhiskerSimulator(CONFIG, rig='g1', object_name='hemicylinder_50')


@pytest.mark.parametrize('dx', [-0.05, 0.0, 0.05])
def test_pressed_whiskers_give_smooth_bumps_within_the_rails(g1, dx):
    volts, touching = g1_whisk_at(g1, [dx, 0.0, 0.0], seconds=1.0)
    hall_x = volts[:, :, 0]
    # The default sweep never reaches the rails (0-5 V).
    assert hall_x.min() > RAILS[0] + 0.5 and hall_x.max() < RAILS[1] - 0.5
    pressed = 0
    for w in range(hall_x.shape[1]):
        bump, chatter = contact_smoothness(hall_x[:, w], touching[:, w], resting=REST)
        if bump > 0.15:
            pressed += 1
            assert chatter < 0.04 * bump, (w, bump, chatter)
    assert pressed >= 1  # every position has at least one whisker on the object


def test_deeper_press_gives_a_larger_smooth_bump(g1):
    # Lower the head at the home pose: whiskers 2 and 3 (115, 160 mm) press harder on the object.
    bumps = []
    for dz in (0.0, -0.004, -0.008, -0.012):
        volts, touching = g1_whisk_at(g1, [0.0, 0.0, dz], seconds=0.5)
        row = []
        for w in (2, 3):
            bump, chatter = contact_smoothness(volts[:, w, 0], touching[:, w], resting=REST)
            assert chatter < 0.01, (dz, w, chatter)
            row.append(bump)
        bumps.append(row)
    bumps = np.array(bumps)
    assert np.all(np.diff(bumps, axis=0) > 0.02), bumps  # strictly growing with depth
    # About linear in depth (small deflections): 12 mm more press at least doubles the 160 mm bump.
    assert bumps[-1, 1] > 2.0 * bumps[0, 1]


@pytest.fixture(scope='module')
def stage():
    return WhiskerSimulator(CONFIG, rig='stage', seed=1)


def test_fast_retraction_leaves_the_whisker_on_its_side_of_the_pole(stage):
    # r = 130 mm, 144 mm/s: the whisker used to pass through the 4 mm pole on the 720 mm/s
    # retraction and stay bent the wrong way (base angle -0.023 rad at the end).
    out = stage_push_and_retract(stage, radial_distance=0.130, speed=0.144)
    assert out['onset'] >= 0 and not out['slipped']
    radius = CONFIG.stage_rig.pole.radius
    assert out['max_penetration'] < 0.25 * radius
    assert abs(out['deflection'][-1, 0]) < 1e-3  # back at rest, not hooked
    assert out['deflection'][:, 0].max() > 0.02  # it was pushed (+x)


@pytest.mark.parametrize('radial_distance', [0.080, 0.120, 0.150])
def test_no_slip_at_the_papers_top_speed_away_from_the_tip(stage, radial_distance):
    # Evans et al. (2010): up to 216 mm/s the pole pushes the whisker, which bends, and the stage
    # retracts. (Within about 25 mm of the 185 mm tip the whisker may slip at that speed.)
    out = stage_push_and_retract(stage, radial_distance=radial_distance, speed=0.216)
    assert out['onset'] >= 0
    assert not out['slipped']
    assert abs(out['deflection'][-1, 0]) < 1e-3
