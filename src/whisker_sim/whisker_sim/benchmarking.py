"""Speed of the simulator core: raw MuJoCo stepping and ``step_samples``, like for like with the node.

The workload is the default G1 model (one row of 4 whiskers, the 50 mm hemi-cylinder, the
head at home; ``rows`` 6 for the full head of 24) whisking at 2 Hz with a 0.3 rad peak
protraction, so that two whiskers of row 0 make and break contact every cycle, as in the
experiments. The whisk is one list of way-points
(:func:`whisk_waypoints`, every 5 ms, as ``whisk_generator`` sends them); every loop here and
the sim node (which gets the same way-points as one ``whisk/trajectory``) evaluates it the
same way, once per sample at the sample's start (:func:`sample_angles`), so all of them
simulate exactly the same motion from the same settled start.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from whisker_sim.simulator import WhiskerSimulator

WHISK_FREQUENCY = 2.0
WHISK_PEAK = 0.3
WAYPOINT_PERIOD_NS = 5_000_000
NS_PER_S = 1_000_000_000


def whisk_waypoints(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Way-point times [ns] (M,) and protraction angles [rad] (M,) of a raised-cosine 2 Hz whisk
    from 0 to ``WHISK_PEAK``, every 5 ms from t = 0 for ``seconds``."""
    times = np.arange(0, round(seconds * NS_PER_S) + 1, WAYPOINT_PERIOD_NS, dtype=np.int64)
    angles = 0.5 * WHISK_PEAK * (1.0 - np.cos(2.0 * np.pi * WHISK_FREQUENCY * times * 1e-9))
    return times, angles


def sample_angles(
    waypoints: tuple[np.ndarray, np.ndarray], first: int, n: int, sample_period_ns: int = 1_000_000
) -> np.ndarray:
    """Commanded angle of samples ``first .. first + n - 1``: the way-points interpolated linearly
    at each sample's start (what the sim node's whisk command gives)."""
    times, angles = waypoints
    commanded: np.ndarray = np.interp((first + np.arange(n)) * sample_period_ns, times, angles)
    return commanded


def whisk_angles(samples: int, sample_period: float) -> np.ndarray:
    """Protraction angles of the benchmark whisk, one per sample from t = 0."""
    waypoints = whisk_waypoints(samples * sample_period)
    return sample_angles(waypoints, 0, samples, round(sample_period * NS_PER_S))


class RawLoop:
    """Bare ``mj_step`` calls on the core's model: per sample, the whisk servo targets, then
    ``sample_period / timestep`` physics steps. No sensor reading, no Hall model: the ceiling
    any wrapper can reach."""

    def __init__(
        self,
        segments: int | None = None,
        waypoints: tuple[np.ndarray, np.ndarray] | None = None,
        *,
        rows: int = 1,
    ) -> None:
        self.sim = WhiskerSimulator(segments=segments, rows=rows)
        if self.sim.model.nu != len(self.sim.whisker_names):
            raise ValueError('the raw loop expects the G1 model: one whisk servo per whisker')
        self.waypoints = waypoints if waypoints is not None else whisk_waypoints(60.0)
        self.sample = 0
        self._period_ns = round(self.sim.sample_period * NS_PER_S)

    def run(self, samples: int) -> tuple[float, float]:
        """Step ``samples`` samples on; return (wall seconds, CPU seconds of this thread)."""
        model, data = self.sim.model, self.sim.data
        ctrl = data.ctrl
        substeps = int(round(self.sim.sample_period / self.sim.timestep))
        angles = sample_angles(self.waypoints, self.sample, samples, self._period_ns)
        wall, cpu = time.perf_counter(), time.thread_time()
        for i in range(samples):
            ctrl[:] = angles[i]
            mujoco.mj_step(model, data, nstep=substeps)
        wall, cpu = time.perf_counter() - wall, time.thread_time() - cpu
        self.sample += samples
        return wall, cpu


class CoreLoop:
    """``WhiskerSimulator.step_samples`` in blocks of ``block`` samples (Hall output included)."""

    def __init__(
        self,
        segments: int | None = None,
        waypoints: tuple[np.ndarray, np.ndarray] | None = None,
        *,
        block: int = 10,
        rows: int = 1,
    ) -> None:
        self.sim = WhiskerSimulator(segments=segments, rows=rows)
        self.waypoints = waypoints if waypoints is not None else whisk_waypoints(60.0)
        self.block = block
        self._period_ns = round(self.sim.sample_period * NS_PER_S)

    def run(self, samples: int) -> tuple[float, float]:
        """Step ``samples`` samples on; return (wall seconds, CPU seconds of this thread)."""
        sim = self.sim
        first = sim.sample_index
        angles = sample_angles(self.waypoints, first, samples, self._period_ns)
        wall, cpu = time.perf_counter(), time.thread_time()
        for start in range(0, samples, self.block):
            sim.step_samples(min(self.block, samples - start), whisk_angles=angles[start : start + self.block])
        return time.perf_counter() - wall, time.thread_time() - cpu


def raw_rtf(segments: int, seconds: float, *, warmup: float = 0.5) -> float:
    """Real-time factor of :class:`RawLoop` over ``seconds`` of simulated time after a warm-up."""
    loop = RawLoop(segments, whisk_waypoints(warmup + seconds + 1.0))
    loop.run(int(warmup / loop.sim.sample_period))
    samples = int(seconds / loop.sim.sample_period)
    wall, _ = loop.run(samples)
    return samples * loop.sim.sample_period / wall


def core_rtf(segments: int, seconds: float, *, block: int = 1000) -> float:
    """Real-time factor of :class:`CoreLoop` (``step_samples`` in blocks of ``block``)."""
    loop = CoreLoop(segments, whisk_waypoints(seconds + 1.0), block=block)
    samples = int(seconds / loop.sim.sample_period)
    wall, _ = loop.run(samples)
    return samples * loop.sim.sample_period / wall
