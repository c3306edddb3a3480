"""Fast-forward through free space agrees with the full simulation within the noise floor.

``WhiskerSimulator(fast_forward=True)`` lets MuJoCo put the resting stage-rig whisker to sleep
while the pole moves, and skips the physics of whatever part of a batch starts with everything
at rest (the Hall model samples the resting whisker). On Evans 2010 trials of the realistic
robot the aligned records (the window around the contact that the templates use) must differ
from the fully simulated ones by no more than two full simulations of the same trial differ
when only the Hall white noise is drawn afresh; the contact onset must be the same sample, and
most of each trial must have been skipped.
"""

from __future__ import annotations

import numpy as np
import pytest

from whisker_sim.simulator import WhiskerSimulator
from xy_stage.limits import load_stage_limits
from xy_stage.trial import ControlSettings, StageGeometry, TrialProtocol, TrialSpec, run_trial

pytestmark = pytest.mark.timeout(300)

# (radial distance [m], speed [m/s], direction): near and far contacts, slow and fast, both sides.
TRIALS = [(0.08, 0.036, 1), (0.15, 0.180, -1), (0.12, 0.108, 1)]


class OtherWhiteNoise(WhiskerSimulator):
    """The same robot, session and trial draws; only the Hall white noise of each trial differs."""

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.hall.reseed(self.seed + 7919)


def _trials(sim: WhiskerSimulator) -> list:
    kwargs = dict(
        settings=ControlSettings.from_defaults(),
        protocol=TrialProtocol(),
        geometry=StageGeometry.from_robot_config(),
        limits=load_stage_limits(),
    )
    return [
        run_trial(TrialSpec(i, r, v, d, 0, 300 + i, session_trial=i), sim=sim, **kwargs)
        for i, (r, v, d) in enumerate(TRIALS)
    ]


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def test_fast_forwarded_trials_agree_with_full_simulation_within_the_noise_floor():
    make = dict(rig='stage', object_name='pole', variability='realistic', session_seed=3, seed=1)
    full = _trials(WhiskerSimulator(**make))
    repeat = _trials(OtherWhiteNoise(**make))
    forwarded_sim = WhiskerSimulator(**make, fast_forward=True)
    forwarded = _trials(forwarded_sim)
    samples = sum(len(r.hall) for r in full)
    for ref, again, fast in zip(full, repeat, forwarded):
        assert ref.onset_index > 0 and fast.onset_index == ref.onset_index
        assert fast.retract_index == ref.retract_index
        floor = _rms(ref.aligned(), again.aligned())
        assert floor > 0.0
        assert _rms(ref.aligned(), fast.aligned()) <= floor
        # The whole record too, against the whole record of the repeat.
        assert _rms(ref.hall, fast.hall) <= _rms(ref.hall, again.hall)
    # Most of a trial is free space or rest: placement, settling, the tail after the retraction.
    assert forwarded_sim.skipped_samples > 0.4 * samples


def test_a_resting_head_is_skipped_and_gives_the_resting_hall_output():
    """G1: whiskers held and the head still, the batch is skipped once everything has come to
    rest: the state stays put, time advances exactly, and the Hall output is the resting
    deflection through the sensor model (the same as the full simulation within a few ADC steps)."""
    full = WhiskerSimulator(rig='g1', seed=2)
    fast = WhiskerSimulator(rig='g1', seed=2, fast_forward=True)
    a = np.concatenate([full.step_samples(500) for _ in range(4)])
    b = np.concatenate([fast.step_samples(500) for _ in range(4)])
    assert fast.skipped_samples > 1000 and full.skipped_samples == 0
    assert fast.time == full.time and fast.sample_index == full.sample_index
    quantum = float(full.config.g1_rig.hall.quantisation)
    assert np.abs(a - b).max() <= 3 * quantum
    assert np.allclose(fast.base_deflection(), full.base_deflection(), atol=1e-5)
    # A command ends it: a whisk after the rest is simulated, as in the full simulation.
    angles = 0.15 * (1.0 - np.cos(np.linspace(0.0, np.pi, 300)))
    skipped = fast.skipped_samples
    moving = fast.step_samples(300, whisk_angles=angles)
    assert fast.skipped_samples == skipped
    assert np.abs(moving - full.step_samples(300, whisk_angles=angles)).max() <= 3 * quantum
    protraction = [fast.joint_names.index(f'{w}_protraction') for w in fast.whisker_names]
    assert fast.joint_positions()[protraction] == pytest.approx(0.3, abs=0.02)
