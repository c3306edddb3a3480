"""Whisk segmentation: which deflection samples belong to which whisk.

Times are integer nanoseconds throughout (``int64``), so the half-open intervals
``[cycle_start, cycle_end)`` of the whisk generator's EVENT_CYCLE_END events are compared
exactly, without float rounding at the boundaries.

Two sources of whisk boundaries:

* whisk cycle events (:func:`segment_by_cycles`): the samples stamped in
  ``[cycle_start, cycle_end)`` of a cycle belong to that whisk;
* the protraction angle when no events were recorded (:func:`cycles_from_protraction`):
  a cycle starts at the angle's minimum (full retraction) between a downward and the next
  upward crossing of the midline between its extremes.

:class:`SampleBuffer` accumulates the samples of WhiskerDeflection messages (several samples
per message, sample-major) for the online node and the offline readers alike.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class Cycle:
    """One whisk cycle: its index and sample interval ``[start_ns, end_ns)``."""

    index: int
    start_ns: int
    end_ns: int

    def __post_init__(self) -> None:
        if self.end_ns <= self.start_ns:
            raise ValueError(f'whisk cycle {self.index}: end {self.end_ns} ns <= start {self.start_ns} ns')


def sample_times_ns(stamp_ns: int, sample_period_s: float, num_samples: int) -> np.ndarray:
    """Times of the ``num_samples`` samples of one message whose first sample is at ``stamp_ns``."""
    if num_samples < 1:
        raise ValueError(f'num_samples must be >= 1, got {num_samples}')
    if not sample_period_s > 0:
        raise ValueError(f'sample_period must be > 0 s, got {sample_period_s}')
    period_ns = sample_period_s * NS_PER_S
    times: np.ndarray = stamp_ns + np.rint(np.arange(num_samples) * period_ns).astype(np.int64)
    return times


def unpack_samples(hall_x: np.ndarray, hall_y: np.ndarray, num_whiskers: int, num_samples: int) -> np.ndarray:
    """Turn the sample-major flat arrays of a WhiskerDeflection into ``(samples, whiskers, 2)``.

    Sample ``s`` of whisker ``w`` is at flat index ``s * num_whiskers + w``; axis 2 is (x, y).
    """
    hall_x = np.asarray(hall_x, dtype=np.float64)
    hall_y = np.asarray(hall_y, dtype=np.float64)
    expected = num_whiskers * num_samples
    if hall_x.size != expected or hall_y.size != expected:
        raise ValueError(
            f'WhiskerDeflection: hall_x/hall_y have {hall_x.size}/{hall_y.size} values, expected '
            f'{num_samples} samples x {num_whiskers} whiskers = {expected}'
        )
    return np.stack([hall_x.reshape(num_samples, num_whiskers), hall_y.reshape(num_samples, num_whiskers)], axis=2)


def segment_by_cycles(times_ns: np.ndarray, cycles: list[Cycle]) -> list[slice]:
    """Return, per cycle, the slice of the (sorted) ``times_ns`` stamped in ``[start, end)``."""
    times_ns = np.asarray(times_ns, dtype=np.int64)
    if times_ns.size > 1 and np.any(np.diff(times_ns) < 0):
        raise ValueError('sample times are not sorted')
    starts = np.searchsorted(times_ns, [c.start_ns for c in cycles], side='left')
    ends = np.searchsorted(times_ns, [c.end_ns for c in cycles], side='left')
    return [slice(int(a), int(b)) for a, b in zip(starts, ends)]


def cycles_from_protraction(times_ns: np.ndarray, angle: np.ndarray, *, first_index: int = 0) -> list[Cycle]:
    """Whisk cycles from a protraction-angle time series (used when no cycle events exist).

    The midline is halfway between the angle's 1st and 99th percentiles. Each cycle starts at
    the sample of minimum angle between a downward crossing of the midline and the next upward
    crossing (full retraction, where protraction begins) and ends where the next one starts, so
    only complete cycles are returned.
    """
    times_ns = np.asarray(times_ns, dtype=np.int64)
    angle = np.asarray(angle, dtype=np.float64)
    if times_ns.shape != angle.shape or angle.ndim != 1:
        raise ValueError(f'times {times_ns.shape} and angle {angle.shape} must be equal-length 1-D arrays')
    if angle.size < 3:
        return []
    lo, hi = np.percentile(angle, [1.0, 99.0])
    if hi <= lo:
        return []
    above = angle > 0.5 * (lo + hi)
    change = np.flatnonzero(above[1:] != above[:-1]) + 1  # first sample after each crossing
    downs = [int(i) for i in change if not above[i]]
    ups = [int(i) for i in change if above[i]]
    starts: list[int] = []
    for d in downs:
        nxt = next((u for u in ups if u > d), None)
        if nxt is None:
            break
        starts.append(d + int(np.argmin(angle[d:nxt])))
    return [
        Cycle(first_index + k, int(times_ns[a]), int(times_ns[b]))
        for k, (a, b) in enumerate(itertools.pairwise(starts))
    ]


class SampleBuffer:
    """A growing time-ordered buffer of multi-whisker samples, ``(time_ns, whiskers, 2)``.

    Chunks are appended as they arrive and concatenated lazily; :meth:`take` returns the
    samples of an interval and :meth:`drop_before` bounds the memory.
    """

    def __init__(self) -> None:
        self._times: list[np.ndarray] = []
        self._values: list[np.ndarray] = []
        self._whisker_names: tuple[str, ...] | None = None

    @property
    def whisker_names(self) -> tuple[str, ...] | None:
        return self._whisker_names

    def append(self, whisker_names: tuple[str, ...], times_ns: np.ndarray, values: np.ndarray) -> None:
        """Append samples; every chunk must carry the same whisker names, in order."""
        if self._whisker_names is None:
            self._whisker_names = tuple(whisker_names)
        elif tuple(whisker_names) != self._whisker_names:
            raise ValueError(f'whisker names changed from {list(self._whisker_names)} to {list(whisker_names)}')
        latest = self.latest_ns()
        if latest is not None and times_ns.size and times_ns[0] <= latest:
            # Out-of-order or duplicated chunk: keep the buffer sorted by merging.
            self._compact()
            times = np.concatenate([self._times[0], times_ns])
            values = np.concatenate([self._values[0], values])
            order = np.argsort(times, kind='stable')
            self._times = [times[order]]
            self._values = [values[order]]
            return
        self._times.append(np.asarray(times_ns, dtype=np.int64))
        self._values.append(np.asarray(values, dtype=np.float64))

    def _compact(self) -> None:
        if len(self._times) > 1:
            self._times = [np.concatenate(self._times)]
            self._values = [np.concatenate(self._values)]

    def __len__(self) -> int:
        return sum(t.size for t in self._times)

    def latest_ns(self) -> int | None:
        """Time of the newest sample, or None when empty."""
        for t in reversed(self._times):
            if t.size:
                return int(t[-1])
        return None

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """All samples: ``(times_ns, values)``."""
        self._compact()
        if not self._times:
            return np.zeros(0, np.int64), np.zeros((0, len(self._whisker_names or ()), 2))
        return self._times[0], self._values[0]

    def take(self, start_ns: int, end_ns: int) -> tuple[np.ndarray, np.ndarray]:
        """Samples stamped in ``[start_ns, end_ns)``."""
        times, values = self.arrays()
        (sl,) = segment_by_cycles(times, [Cycle(0, start_ns, end_ns)])
        return times[sl], values[sl]

    def drop_before(self, t_ns: int) -> None:
        """Forget samples stamped before ``t_ns``."""
        times, values = self.arrays()
        if times.size:
            keep = int(np.searchsorted(times, t_ns, side='left'))
            self._times = [times[keep:]]
            self._values = [values[keep:]]

    def clear(self) -> None:
        self._times.clear()
        self._values.clear()
