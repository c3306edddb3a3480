"""The direct Evans 2010 trial path steps the simulator in batches without changing a trial.

``run_trial`` steps ``WhiskerSimulator`` from one stage-controller tick that changes something to
the next (quiet ticks' setpoints carried in the batch); ``batched=False`` steps it one sample at a
time with a controller tick at every sample, as the path did before. Both must give the same
record, field for field and bit for bit (Hall, stage, base deflection, onset, retraction, peak,
slip, draws), on the realistic robot (stage error, latency change, duty-cycle phase, friction,
1/f noise and offset walk) and on the ideal one, in both directions, at several speeds and radial
distances, with the default latency and none.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from whisker_sim.simulator import WhiskerSimulator
from xy_stage.trial import ControlSettings, TrialRecord, TrialSpec, run_trial

pytestmark = pytest.mark.timeout(300)

# (radial distance [m], speed [m/s], direction, command latency [s] or None for the default)
TRIALS = {
    'realistic': [
        (0.10, 0.108, 1, None),
        (0.15, 0.180, -1, None),
        (0.08, 0.036, -1, None),
        (0.18, 0.216, 1, None),
        (0.12, 0.072, 1, 0.0),
    ],
    'ideal': [(0.10, 0.108, -1, None), (0.17, 0.216, 1, None), (0.13, 0.144, -1, 0.0)],
}


class CountingSim(WhiskerSimulator):
    """The simulator, counting its ``step_samples`` calls."""

    calls = 0

    def step_samples(self, n, **kwargs):
        self.calls += 1
        return super().step_samples(n, **kwargs)


def assert_same_record(a: TrialRecord, b: TrialRecord) -> None:
    for f in fields(TrialRecord):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert x == y or (x != x and y != y), f.name


@pytest.mark.parametrize('profile', sorted(TRIALS))
def test_batched_trials_are_the_sample_by_sample_trials(profile):
    single, batched = (CountingSim(rig='stage', object_name='pole', variability=profile, seed=5) for _ in range(2))
    phases = []
    for i, (r, v, direction, latency) in enumerate(TRIALS[profile]):
        spec = TrialSpec(i, r, v, direction, 0, 100 + i, session_trial=i)
        settings = ControlSettings.from_defaults(**({} if latency is None else {'command_latency': latency}))
        calls = (single.calls, batched.calls)
        ref = run_trial(spec, sim=single, settings=settings, batched=False)
        rec = run_trial(spec, sim=batched, settings=settings)
        assert ref.onset_index > 0 and ref.retract_index > ref.onset_index
        assert_same_record(ref, rec)
        assert np.array_equal(single.data.qpos, batched.data.qpos) and single.time == batched.time
        samples, steps = single.calls - calls[0], batched.calls - calls[1]
        assert steps < samples / (5 if latency == 0.0 else 50)  # the batches are long
        phases.append(rec.duty_cycle_phase)
    if profile == 'realistic':  # the draws did vary
        assert len(set(phases)) == len(phases) and min(phases) > 0.0
