"""Pose feedback the stage controller never saw, found from the gaps in its stamps.

The controller's pose subscription keeps only the newest message (``CONTROL_FEEDBACK``, depth
1): a controller that falls behind the simulation acts on the newest measurement instead of a
queue of stale ones. The price is that the duty cycles in between are never executed, so a
retraction or a move starts at the next tick the node does make. :class:`FeedbackGapMonitor`
makes that visible. It learns the feedback period as the smallest step between consecutive
stamps and reports every larger step as a gap of whole missed messages. ROS-free.
"""

from __future__ import annotations

from dataclasses import dataclass

_TOLERANCE = 1e-6  # s: stamps are whole nanoseconds of a fixed sample grid


@dataclass(frozen=True)
class FeedbackGap:
    """``missed`` feedback messages between the stamps ``after`` and ``before`` (simulated s)."""

    after: float
    before: float
    missed: int


class FeedbackGapMonitor:
    """Feed it every feedback stamp the controller processes; it returns the gaps it finds."""

    def __init__(self) -> None:
        self._last: float | None = None
        self._period: float | None = None
        self.missed_total = 0

    @property
    def period(self) -> float | None:
        """The feedback period learnt so far (the smallest step between stamps), or None."""
        return self._period

    def observe(self, stamp: float) -> FeedbackGap | None:
        """Record ``stamp``; return the gap before it, or None if nothing was missed.

        A stamp at or before the previous one (a reset of the simulation, a repeated message)
        starts afresh from it and is never a gap; the learnt period is kept.
        """
        last, self._last = self._last, stamp
        if last is None or stamp <= last + _TOLERANCE:
            return None
        step = stamp - last
        if self._period is None or step < self._period - _TOLERANCE:
            self._period = step
            return None
        missed = round(step / self._period) - 1
        if missed < 1:
            return None
        self.missed_total += missed
        return FeedbackGap(last, stamp, missed)
