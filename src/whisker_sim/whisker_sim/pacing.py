"""Pacing of simulation time against the steady (monotonic) wall clock. ROS-free.

With real-time factor ``r > 0`` the simulation should have advanced ``r * wall_elapsed``
seconds; :meth:`RealTimePacer.delay` says how long to sleep to keep that. A simulation that
falls more than ``max_lag_s`` behind (a slow machine, a debugger stop) re-anchors instead of
racing to catch up, so a stall never turns into a burst. ``r <= 0`` means as fast as possible.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class RealTimePacer:
    """Tells the stepping loop how long to sleep after each batch of simulated time."""

    def __init__(
        self, real_time_factor: float, *, max_lag_s: float = 0.25, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self._clock = clock
        self.max_lag_s = max_lag_s
        self.real_time_factor = real_time_factor
        self.anchor(0.0)

    @property
    def real_time_factor(self) -> float:
        return self._rtf

    @real_time_factor.setter
    def real_time_factor(self, value: float) -> None:
        self._rtf = float(value)
        if hasattr(self, '_sim0'):
            self.anchor(self._last_sim)

    def anchor(self, sim_time: float) -> None:
        """Restart pacing from ``sim_time`` now (after a pause, reset or rate change)."""
        self._wall0 = self._clock()
        self._sim0 = sim_time
        self._last_sim = sim_time

    def delay(self, sim_time: float) -> float:
        """Seconds to sleep so that ``sim_time`` is reached no earlier than real time allows."""
        self._last_sim = sim_time
        if self._rtf <= 0.0:
            return 0.0
        due = self._wall0 + (sim_time - self._sim0) / self._rtf
        ahead = due - self._clock()
        if ahead < -self.max_lag_s:
            self.anchor(sim_time)
            return 0.0
        return max(ahead, 0.0)
