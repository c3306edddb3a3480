"""The simulator's publication plan, without ROS: which messages one batch of samples makes.

A batch of ``n`` 1 kHz samples, stepped in one :meth:`WhiskerSimulator.step_samples` call, is
published as messages of ``samples_per_message`` samples each (:func:`message_slots`): per
message the ``whiskers/deflection`` block, stamped with its first sample's time, then the state
topics whose rate falls due within its samples (:class:`RateGate`), carrying the state after its
last sample. The sim node (``sim_node.SimNode._advance``) and the experiments' direct path
(``whisker_bringup.experiments.drive.GraphStepper``) both follow this plan, so a bag recorded
either way holds the same messages at the same stamps.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ['RIG_FRAMES', 'MessageSlot', 'RateGate', 'message_slots']

#: The frame of each rig's ``whiskers/deflection`` messages (the parent of the whisker frames).
RIG_FRAMES = {'g1': 'head', 'stage': 'table'}


class RateGate:
    """Due every ``period`` samples of simulated time, from a rate [Hz] (0 or less: never).

    Simulated time, not wall-clock time: a topic at 100 Hz carries every tenth sample's state
    whatever the real-time factor, so recordings do not depend on how fast the host is.
    """

    def __init__(self, rate_hz: float, sample_period: float) -> None:
        self.period = 0 if rate_hz <= 0.0 else max(1, round(1.0 / (rate_hz * sample_period)))

    def due(self, first: int, end: int) -> bool:
        """True if a multiple of the period lies in the samples (first, end]."""
        return self.period > 0 and end // self.period > first // self.period


@dataclass(frozen=True)
class MessageSlot:
    """One message's share of a batch: samples ``first .. end - 1`` (sample indices since the
    reset), ``offset`` of them into the batch; ``stamp_ns`` is the deflection message's stamp
    (the end of its first sample) and ``end_ns`` the time after its last sample (the stamp of
    the state topics and the clock published with it)."""

    offset: int
    first: int
    end: int
    stamp_ns: int
    end_ns: int

    @property
    def count(self) -> int:
        return self.end - self.first


def message_slots(first: int, n: int, *, samples_per_message: int, period_ns: int) -> list[MessageSlot]:
    """The messages of a batch of ``n`` samples starting at sample index ``first`` (the last one
    shorter if ``n`` is not a multiple of ``samples_per_message``)."""
    if samples_per_message < 1:
        raise ValueError(f'samples_per_message must be >= 1, got {samples_per_message}')
    slots = []
    for offset in range(0, int(n), samples_per_message):
        start = first + offset
        end = min(first + int(n), start + samples_per_message)
        slots.append(MessageSlot(offset, start, end, (start + 1) * period_ns, end * period_ns))
    return slots
