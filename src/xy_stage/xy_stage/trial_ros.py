"""The trial protocol over ROS topics, against the real ``sim``, ``xy_stage`` and ``mi_controller`` nodes.

:class:`RosTrialRunner` places the pole through the ``xy_stage/move_to`` action (around the
whisker tip when it changes sides), lets the whisker settle, starts the approach with a
``move_to`` goal at the trial speed, and records ``duration`` s of ``whiskers/deflection``
by sample index; the ``mi_controller`` node detects the contact and retracts the stage
through ``xy_stage/retract``, so the controller's latency applies exactly as on the real rig.
Onset and retraction times come from ``mi/contact`` and ``xy_stage/state``; the record is
built by :func:`xy_stage.trial.finish_record` like the direct path's (``deflection`` is NaN:
the noise-free base angle is not on a topic).

All waiting is on simulation time carried by the messages, bounded by wall-clock timeouts
only to fail cleanly when a node is missing. Where the trial starts is taken from ``/clock``,
read with a depth-1 QoS, not from the deflection stream: a runner whose process falls behind
the 1 kHz stream still starts its record when it sends the approach goal (the deflection
samples of the window arrive later, none lost), instead of seconds before.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from whisker_common.qos import COMMAND, CONTROL_FEEDBACK, SENSOR_STREAM
from whisker_common.stamps import time_ns
from whisker_interfaces.action import MoveTo
from whisker_interfaces.msg import ContactEvent, StageState, WhiskerDeflection
from xy_stage.action_client import ThreadSafeActionClient
from xy_stage.limits import StageLimits
from xy_stage.trial import (
    ControlSettings,
    StageGeometry,
    TrialProtocol,
    TrialRecord,
    TrialSpec,
    approach_target,
    finish_record,
    route,
    start_position,
)


def _sec(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


class RosTrialRunner:
    """Runs trials over ROS on ``node`` (which must be spun by an executor on another thread)."""

    def __init__(
        self,
        node: Node,
        *,
        limits: StageLimits,
        settings: ControlSettings,
        geometry: StageGeometry,
        protocol: TrialProtocol | None = None,
        whisker: int = 0,
        quantisation: float = 0.001,
        timeout: float = 60.0,
    ) -> None:
        self.node = node
        self.limits, self.settings, self.geometry = limits, settings, geometry
        self.protocol = protocol or TrialProtocol()
        self.whisker = whisker
        self.quantisation = quantisation
        self.timeout = timeout
        self._lock = threading.Lock()
        self._samples: dict[int, np.ndarray] = {}
        self._sample_period = 0.001
        self._t0: float | None = None  # sim time of sample index 0
        self._latest_index = -1
        self._clock_ns = -1  # newest /clock: the end of the last stepped sample
        self._pose: list[tuple[float, float, float]] = []
        self._state: list[tuple[float, int]] = []
        self._contacts: list[ContactEvent] = []
        self._client = ThreadSafeActionClient(node, MoveTo, 'xy_stage/move_to')
        node.create_subscription(WhiskerDeflection, 'whiskers/deflection', self._on_deflection, SENSOR_STREAM)
        node.create_subscription(PoseStamped, 'xy_stage/pose', self._on_pose, SENSOR_STREAM)
        node.create_subscription(StageState, 'xy_stage/state', self._on_state, SENSOR_STREAM)
        self._contact_sub = node.create_subscription(ContactEvent, 'mi/contact', self._on_contact, COMMAND)
        node.create_subscription(Clock, '/clock', self._on_clock, CONTROL_FEEDBACK)

    # -------------------------------------------------------------- subscriptions
    def _on_deflection(self, msg: WhiskerDeflection) -> None:
        w = len(msg.whisker_names)
        hx = np.asarray(msg.hall_x, dtype=float)[self.whisker :: w]
        hy = np.asarray(msg.hall_y, dtype=float)[self.whisker :: w]
        first = int(msg.first_sample_index)
        with self._lock:
            self._sample_period = float(msg.sample_period)
            self._t0 = _sec(msg.header.stamp) - first * self._sample_period
            for k in range(int(msg.num_samples)):
                self._samples[first + k] = np.array([hx[k], hy[k]])
            self._latest_index = max(self._latest_index, first + int(msg.num_samples) - 1)

    def _on_clock(self, msg: Clock) -> None:
        with self._lock:
            self._clock_ns = time_ns(msg.clock)

    def _last_stepped_index(self) -> int:
        """Index of the newest sample the sim has stepped (by /clock), at least the newest received."""
        with self._lock:
            by_clock = round(self._clock_ns * 1e-9 / self._sample_period) - 1 if self._clock_ns >= 0 else -1
            return max(by_clock, self._latest_index)

    def _on_pose(self, msg: PoseStamped) -> None:
        with self._lock:
            self._pose.append((_sec(msg.header.stamp), msg.pose.position.x, msg.pose.position.y))

    def _on_state(self, msg: StageState) -> None:
        with self._lock:
            self._state.append((_sec(msg.header.stamp), int(msg.state)))

    def _on_contact(self, msg: ContactEvent) -> None:
        with self._lock:
            self._contacts.append(msg)

    # ---------------------------------------------------------------- helpers
    def _wait(self, what: str, predicate: Any, timeout: float | None = None) -> None:
        deadline = time.monotonic() + (timeout or self.timeout)
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f'trial runner: {what} not within {timeout or self.timeout:.0f} s (wall)')
            time.sleep(0.005)

    def _position(self) -> tuple[float, float]:
        self._wait('an xy_stage/pose', lambda: bool(self._pose))
        with self._lock:
            _, x, y = self._pose[-1]
        return x, y

    def move_to(self, x: float, y: float, speed: float) -> MoveTo.Result:
        """Send a move_to goal and wait for its result; RuntimeError with the reason if not reached."""
        if not self._client.wait_for_server(timeout_sec=self.timeout):
            raise TimeoutError('action server xy_stage/move_to not available')
        goal = MoveTo.Goal(x=float(x), y=float(y), speed=float(speed))
        send = self._client.send_goal_async(goal)
        self._wait('the move_to goal response', send.done)
        handle = send.result()
        if not handle.accepted:
            raise RuntimeError(f'move_to ({x:.4f}, {y:.4f}) not accepted')
        res = handle.get_result_async()
        self._wait('the move_to result', res.done)
        result = res.result().result
        if not result.reached:
            raise RuntimeError(f'move_to ({x:.4f}, {y:.4f}) failed: {result.reason}')
        return result

    def _wait_samples(self, index: int) -> None:
        self._wait(f'deflection sample {index}', lambda: self._latest_index >= index)

    # ------------------------------------------------------------------ a trial
    def run_trial(self, spec: TrialSpec) -> TrialRecord:
        """Run one trial over ROS and return its record."""
        geometry, protocol, settings = self.geometry, self.protocol, self.settings
        start = start_position(spec, geometry, protocol)
        # The controller publishes its state once it knows where the stage is: ready for goals.
        self._wait('an xy_stage/state (the xy_stage node)', lambda: bool(self._state))
        # Contact events are volatile: one sent before discovery matched this subscription with the
        # MI controller's publisher would be lost, and the trial would have no onset.
        self._wait(
            'a publisher on mi/contact (the mi_controller node)', lambda: self._contact_sub.get_publisher_count() > 0
        )
        for x, y in route(self._position(), start, geometry, protocol):
            self.move_to(x, y, self.limits.max_speed)
        self._wait('the deflection stream', lambda: self._latest_index >= 0)
        dt = self._sample_period
        settle = max(round(protocol.settle_time / dt), settings.baseline_samples)
        k_settled = self._last_stepped_index() + settle
        self._wait_samples(k_settled)
        with self._lock:
            rest = np.array(
                [
                    self._samples[k]
                    for k in range(k_settled - settings.baseline_samples + 1, k_settled + 1)
                    if k in self._samples
                ]
            )
            n_contacts = len(self._contacts)
        k0 = self._last_stepped_index() + 1
        # The approach goal is sent now; its result (preempted by the retraction) is not awaited.
        if not self._client.wait_for_server(timeout_sec=self.timeout):
            raise TimeoutError('action server xy_stage/move_to not available')
        tx, ty = approach_target(spec, geometry, protocol)
        self._client.send_goal_async(MoveTo.Goal(x=tx, y=ty, speed=float(spec.speed)))
        n = round(protocol.duration / dt)
        self._wait_samples(k0 + n - 1)
        with self._lock:
            missing = [k for k in range(k0, k0 + n) if k not in self._samples]
            if missing:
                raise RuntimeError(f'trial {spec.index}: {len(missing)} deflection samples lost (first {missing[0]})')
            hall = np.array([self._samples[k] for k in range(k0, k0 + n)])
            assert self._t0 is not None  # set by the first deflection message, awaited above
            t_start = self._t0 + k0 * dt
            t_rec = t_start + np.arange(n) * dt
            pose = np.array(self._pose)
            states = list(self._state)
            onsets = [c for c in self._contacts[n_contacts:] if c.kind == ContactEvent.KIND_ONSET]
            self._samples = {k: v for k, v in self._samples.items() if k >= k0 + n - 1000}
            self._pose = self._pose[-100:]
            self._state = self._state[-100:]
        stage = np.column_stack([np.interp(t_rec, pose[:, 0], pose[:, 1]), np.interp(t_rec, pose[:, 0], pose[:, 2])])
        onset_index = retract_index = -1
        if onsets:
            t_onset = _sec(onsets[0].header.stamp)
            onset_index = int(round((t_onset - t_start) / dt))
            retracting = [t for t, s in states if s == StageState.STATE_RETRACTING and t >= t_onset - 1e-9]
            if retracting:
                retract_index = int(round((retracting[0] - t_start) / dt))
        return finish_record(
            spec=spec,
            hall=hall,
            resting=rest.mean(axis=0),
            stage=stage,
            deflection=np.full((n, 2), np.nan),
            onset_index=onset_index,
            retract_index=retract_index,
            sample_period=dt,
            quantisation=self.quantisation,
            threshold=settings.threshold,
            command_latency=settings.command_latency,
            mirror_axes=protocol.mirror_axes,
        )

    def run_trials(self, specs: Sequence[TrialSpec], *, progress: bool = False) -> list[TrialRecord]:
        iterator: Any = specs
        if progress:
            from tqdm import tqdm

            iterator = tqdm(specs, desc='trials (ROS)', unit='trial')
        return [self.run_trial(spec) for spec in iterator]
