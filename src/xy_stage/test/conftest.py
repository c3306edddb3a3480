"""Fixtures shared by the xy_stage tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from xy_stage.trial import TrialRecord, TrialSpec, finish_record

RecordMaker = Callable[..., TrialRecord]


def _stage_record(
    spec: TrialSpec, hall: np.ndarray, *, resting: np.ndarray, deflection: np.ndarray, onset_index: int
) -> TrialRecord:
    """``finish_record`` of a stationary stage with the tests' fixed settings (1 kHz, 1 mV
    quantisation, 0.05 V threshold, 0.3 s latency, never retracted), so that a test states only
    the streams and the onset it is about."""
    return finish_record(
        spec=spec,
        hall=hall,
        resting=resting,
        stage=np.zeros((len(hall), 2)),
        deflection=deflection,
        onset_index=onset_index,
        retract_index=-1,
        sample_period=0.001,
        quantisation=0.001,
        threshold=0.05,
        command_latency=0.3,
    )


@pytest.fixture
def stage_record() -> RecordMaker:
    """A maker of trial records from given Hall streams (see :func:`_stage_record`)."""
    return _stage_record
