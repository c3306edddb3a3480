"""Minimal-impingement contact detection (ROS-free).

Evans et al. (2010): "the robot [moves] an object into the whisker at a given speed until a
deflection threshold is crossed, at which point the robot retracts the object as fast as
possible". The detection rule, for one whisker:

* the resting output ``(x0, y0)`` is the mean of the first ``baseline_samples`` Hall samples
  (the whisker is assumed free then); no contact is detected before it is known;
* the deflection magnitude of a sample is ``m = sqrt((x - x0)^2 + (y - y0)^2)`` [V];
* ONSET: the first sample with ``m >= threshold`` while not in contact;
* during a contact the peak magnitude and its time are tracked;
* RELEASE: ``m < release_fraction * threshold`` for ``release_samples`` consecutive samples
  (hysteresis and debounce, so ringing around the threshold is one contact); the event carries
  the time of the first of those samples and the contact's peak.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ONSET = 'onset'
RELEASE = 'release'


@dataclass(frozen=True)
class ContactEventData:
    """One detected event. Times are those of the samples passed to the detector [s]."""

    kind: str  # ONSET or RELEASE
    sample_index: int  # index of the triggering sample (as counted by the caller)
    time: float
    magnitude: float  # [V] of the triggering sample
    threshold: float
    onset_index: int
    onset_time: float
    peak_magnitude: float  # [V] largest magnitude of the contact so far
    peak_index: int
    peak_time: float


class ContactDetector:
    """Threshold detector on the Hall deflection magnitude of one whisker; see the module docstring."""

    def __init__(
        self,
        *,
        threshold: float,
        baseline_samples: int = 100,
        release_fraction: float = 0.5,
        release_samples: int = 20,
        resting: tuple[float, float] | None = None,
    ) -> None:
        if not (math.isfinite(threshold) and threshold > 0.0):
            raise ValueError(f'threshold must be a finite number of volts > 0, got {threshold!r}')
        if int(baseline_samples) < 1:
            raise ValueError(f'baseline_samples must be >= 1, got {baseline_samples!r}')
        if not (0.0 < release_fraction <= 1.0):
            raise ValueError(f'release_fraction must be in (0, 1], got {release_fraction!r}')
        if int(release_samples) < 1:
            raise ValueError(f'release_samples must be >= 1, got {release_samples!r}')
        self.threshold = float(threshold)
        self.baseline_samples = int(baseline_samples)
        self.release_level = float(release_fraction) * self.threshold
        self.release_samples = int(release_samples)
        self._fixed_rest = None if resting is None else np.asarray(resting, dtype=float).reshape(2)
        self.reset()

    def reset(self) -> None:
        """Forget the resting estimate and any contact (e.g. after a simulation reset)."""
        self._sum = np.zeros(2)
        self._count = 0
        self.resting: np.ndarray | None = None if self._fixed_rest is None else self._fixed_rest.copy()
        self.in_contact = False
        self._below = 0
        self._below_index = 0
        self._below_time = 0.0
        self._onset = (0, 0.0)
        self._peak = (0.0, 0, 0.0)
        self.last_magnitude = 0.0

    def magnitude(self, hall: np.ndarray) -> np.ndarray:
        """Deflection magnitude [V] of samples ``hall`` (..., 2) relative to the resting output."""
        if self.resting is None:
            raise RuntimeError('resting output not estimated yet')
        d = np.asarray(hall, dtype=float) - self.resting
        magnitude: np.ndarray = np.hypot(d[..., 0], d[..., 1])
        return magnitude

    def update(
        self, hall: np.ndarray, *, first_index: int, first_time: float, sample_period: float
    ) -> list[ContactEventData]:
        """Process consecutive samples ``hall`` (n, 2) [V] of this whisker; return the events."""
        samples = np.asarray(hall, dtype=float).reshape(-1, 2)
        events: list[ContactEventData] = []
        for k, (hx, hy) in enumerate(samples):
            index = first_index + k
            t = first_time + k * sample_period
            if self.resting is None:
                self._sum += (hx, hy)
                self._count += 1
                if self._count >= self.baseline_samples:
                    self.resting = self._sum / self._count
                continue
            m = math.hypot(hx - self.resting[0], hy - self.resting[1])
            self.last_magnitude = m
            if not self.in_contact:
                if m >= self.threshold:
                    self.in_contact = True
                    self._onset = (index, t)
                    self._peak = (m, index, t)
                    self._below = 0
                    events.append(self._event(ONSET, index, t, m))
                continue
            if m > self._peak[0]:
                self._peak = (m, index, t)
            if m < self.release_level:
                if self._below == 0:
                    self._below_index, self._below_time = index, t
                self._below += 1
                if self._below >= self.release_samples:
                    self.in_contact = False
                    events.append(self._event(RELEASE, self._below_index, self._below_time, m))
            else:
                self._below = 0
        return events

    def _event(self, kind: str, index: int, t: float, m: float) -> ContactEventData:
        return ContactEventData(
            kind,
            index,
            t,
            m,
            self.threshold,
            self._onset[0],
            self._onset[1],
            self._peak[0],
            self._peak[1],
            self._peak[2],
        )
