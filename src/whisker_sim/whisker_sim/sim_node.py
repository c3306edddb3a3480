"""The ``sim`` node: steps the MuJoCo whisker simulation and owns simulation time.

A dedicated physics thread steps the core (:class:`whisker_sim.simulator.WhiskerSimulator`)
one batch of 1 kHz samples at a time, paced against the steady clock by ``real_time_factor``
(<= 0: as fast as possible). A batch is one message's worth of samples (``samples_per_message``)
or, when running as fast as possible, ``unthrottled_messages_per_batch`` messages' worth. Each
stepped batch goes to a publisher thread as its messages: per ``samples_per_message`` samples a
``whiskers/deflection`` message, then ``/clock``, then the ancillary topics that are due at
their own (simulated-time) rates with the state after that message's last sample (the core's
``sample_state``), markers at a wall-clock rate. Building and sending
messages thus overlaps the stepping of the next batch (MuJoCo releases the GIL while it steps).
The hand-over of a batch waits until the next batch's inputs are prepared, right before its
stepping starts (or until the physics thread is about to sleep or wait), so that the publisher
thread's Python work runs while the physics thread needs no GIL instead of stalling its
Python part (waiting for the GIL is what slowed the physics thread when the two overlapped);
the hand-over queue holds at most PUBLISH_QUEUE_BATCHES batches, so a slow subscriber side slows
the physics instead of growing memory, and ``sim/step``, ``sim/reset`` and ``sim/set_scene``
answer only once everything stepped before them is published. Everything that touches the core
(commands, services) runs on the physics thread between two batches, so the core needs no
locking and a command takes effect at a well-defined sample. Subscription and service
callbacks run on the executor thread and only hand work over.

Variability (``whisker_sim.variability``): the node simulates one robot (``robot_seed``) of a
variability profile (``variability_profile``, ``realistic`` by default) in one session
(``session_seed``; ``sim/reset`` with a session seed starts another). Every whisk trajectory is
played with this robot's per-cycle amplitude and timing jitter, and the session's draws are
published latched on ``sim/variability`` at start and after every reset or scene change.

Rejected commands (out of range, NaN, unknown joints, wrong rig) are logged as WARN with the
reason; the node keeps running. Bad start parameters (including a bad variability profile,
file or seed) stop the node with one line naming the parameter and what is allowed.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from functools import partial
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from whisker_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, Report
from whisker_common.node_parameters import declare_parameters
from whisker_common.qos import CLOCK, COMMAND, LATCHED, SENSOR_STREAM
from whisker_common.runtime import EXIT_FAILURE, ConfigurationError, ManagedNode, run_node
from whisker_common.stamps import time_msg, time_ns
from whisker_interfaces.msg import ArmCommand, GroundTruth, SessionVariability, StageSetpoint, WhiskerDeflection
from whisker_interfaces.srv import Reset, SetPause, SetScene, Step
from whisker_sim import messages
from whisker_sim.config import load_robot_config
from whisker_sim.pacing import RealTimePacer
from whisker_sim.physics_log import set_physics_log_sink
from whisker_sim.simulator import SampleState, WhiskerSimulator
from whisker_sim.stepping import RIG_FRAMES, RateGate, message_slots
from whisker_sim.variability import VariabilityError, VariabilityProfile, load_profile, profile_names
from whisker_sim.whisk_command import WhiskCommand, parse_trajectory

PACKAGE = 'whisker_sim'
SERVICE_TIMEOUT_S = 30.0
PRUNE_SAMPLES = 100  # drop past whisk way-points every 100 samples (it only bounds memory)
PUBLISH_QUEUE_BATCHES = 4  # batches stepped but not yet published, at most (back-pressure)
POLL_S = 0.1  # how often blocked threads look whether the node is shutting down
SEED_MAX = messages.UINT32_MAX  # robot and session seeds travel as uint32 (SessionVariability)

# A state topic's message builder factory: (state after a sample, its stamp) -> builder.
StateBuilder = Callable[[SampleState, int], Callable[[], Any]]


class SimParameterError(ConfigurationError):
    """A start parameter of the sim node is invalid; the message names it and what is allowed."""


def load_variability(profile: str, variability_file: str) -> VariabilityProfile:
    """The profile ``profile`` of ``variability_file`` ('' = the package's), validated.

    SimParameterError names ``variability_profile`` for a name the file does not define (with
    the names it does) and ``variability_file`` for a file that is missing or wrong (the
    variability module's message names the file, the dotted key and what is allowed).
    """
    path = variability_file or None
    try:
        names = profile_names(path)
    except VariabilityError as exc:
        raise SimParameterError(f'sim parameter variability_file: {exc}') from exc
    if profile not in names:
        where = variability_file or "the package's variability.yaml"
        raise SimParameterError(
            f'sim parameter variability_profile must be one of {names} (profiles of {where}), got {profile!r}'
        )
    try:
        return load_profile(profile, path)
    except VariabilityError as exc:
        raise SimParameterError(f'sim parameter variability_file: {exc}') from exc


class SimNode(ManagedNode):
    """ROS 2 wrapper of the whisker simulator; see the module docstring."""

    _next_marker: float  # monotonic time [s] the next markers are due (set by _on_scene_changed)

    def __init__(self) -> None:
        super().__init__('sim')
        p = declare_parameters(self, PACKAGE, 'sim', on_set=self._on_set_parameters)
        if self.get_parameter('use_sim_time').value:
            raise SimParameterError('sim parameter use_sim_time must be false: the simulator is the source of /clock')
        self._sim = self._make_simulator(p)
        self._params = p
        self._spm = p['samples_per_message']
        self._unthrottled_batch = p['samples_per_message'] * p['unthrottled_messages_per_batch']
        self._world_frame = p['world_frame']
        self._pacer = RealTimePacer(p['real_time_factor'])
        self._paused = bool(p['start_paused'])
        self._tasks: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._outbox: queue.Queue[list[tuple[Any, Callable[[], Any]]]] = queue.Queue(maxsize=PUBLISH_QUEUE_BATCHES)
        self._published = threading.Condition()
        self._batches_queued = 0
        self._stepped: list[tuple[Any, Callable[[], Any]]] | None = None  # not yet handed over
        self._batches_published = 0
        self._running = True
        self._warned: dict[str, float] = {}
        self._rejected = 0
        self._physics_warnings = 0
        self._last_physics_warning = ''
        self._rtf_window = (time.monotonic(), 0)  # (wall time, sample index) at the last report

        self._deflection_pub = self.create_publisher(WhiskerDeflection, 'whiskers/deflection', SENSOR_STREAM)
        self._clock_pub = self.create_publisher(Clock, '/clock', CLOCK)
        self._joint_pub = self.create_publisher(JointState, 'whiskers/joint_states', SENSOR_STREAM)
        self._arm_pub = self.create_publisher(PoseStamped, 'arm/pose', SENSOR_STREAM)
        self._stage_pub = self.create_publisher(PoseStamped, 'xy_stage/pose', SENSOR_STREAM)
        self._truth_pub = self.create_publisher(GroundTruth, 'sim/ground_truth', SENSOR_STREAM)
        self._marker_pub = self.create_publisher(MarkerArray, 'whiskers/markers', LATCHED)
        self._variability_pub = self.create_publisher(SessionVariability, 'sim/variability', LATCHED)
        self._on_scene_changed()

        self.create_subscription(ArmCommand, 'arm/command', self._on_arm_command, COMMAND)
        self.create_subscription(StageSetpoint, 'xy_stage/command', self._on_stage_command, COMMAND)
        self.create_subscription(JointTrajectory, 'whisk/trajectory', self._on_trajectory, COMMAND)
        self.create_service(SetScene, 'sim/set_scene', self._srv_set_scene)
        self.create_service(Reset, 'sim/reset', self._srv_reset)
        self.create_service(SetPause, 'sim/set_pause', self._srv_set_pause)
        self.create_service(Step, 'sim/step', self._srv_step)
        logger = self.get_logger()
        set_physics_log_sink(lambda text: logger.error(f'MuJoCo: {text}'))  # not MUJOCO_LOG.TXT
        self._diagnostics = DiagnosticsPublisher(
            self, self._diagnostic_reports, period=p['diagnostics_period'], stamp_ns=self._now_ns
        )

        self._thread = threading.Thread(target=self._run, name='physics', daemon=True)
        self._publisher_thread = threading.Thread(target=self._run_publisher, name='publisher', daemon=True)
        self.get_logger().info(
            f'{self._scene_summary()}; real_time_factor {self._pacer.real_time_factor:g}, '
            f'{self._spm} samples per message ({self._unthrottled_batch} per physics call when unthrottled)'
            f'{", paused" if self._paused else ""}'
        )

    @staticmethod
    def _make_simulator(p: dict[str, Any]) -> WhiskerSimulator:
        """The simulator of the start parameters: robot description, scene and variability."""
        profile = load_variability(p['variability_profile'], p['variability_file'])
        try:
            config = load_robot_config(p['robot_config'] or None)
        except (ValueError, OSError) as exc:
            raise SimParameterError(f'sim parameter robot_config: {exc}') from exc
        try:
            return WhiskerSimulator(
                config,
                rig=p['rig'],
                object_name=p['object'] or None,
                rows=p['rows'],
                segments=p['segments'] or None,
                timestep=p['timestep'] or None,
                seed=p['seed'],
                variability=profile,
                robot_seed=p['robot_seed'],
                session_seed=p['session_seed'],
                variability_file=p['variability_file'] or None,
                fast_forward=p['fast_forward'],
            )
        except ValueError as exc:  # the core's message names the value and what is allowed
            raise SimParameterError(f'sim scene parameters (rig, object, rows, segments, timestep): {exc}') from exc

    # ----------------------------------------------------------------- lifecycle

    def on_start(self) -> None:
        self._restart_rtf_window()
        self._publisher_thread.start()
        self._thread.start()

    def _restart_rtf_window(self) -> None:
        """The achieved real-time factor is measured from now (the start, a pause or a resume):
        building the model or a pause is not slowness."""
        self._rtf_window = (time.monotonic(), self._sim.sample_index)

    def on_shutdown(self) -> None:
        set_physics_log_sink(None)
        self._running = False
        self._tasks.put(lambda: None)  # wake the physics thread
        for thread in (self._thread, self._publisher_thread):
            if thread.is_alive():
                thread.join(timeout=5.0)

    # ----------------------------------------------------------------- physics thread

    def _run(self) -> None:
        try:
            while self._running:
                if self._paused:
                    self._hand_over()
                    self._run_task(timeout=0.1)
                    continue
                self._run_pending_tasks()
                if self._paused or not self._running:
                    continue
                self._advance(self._batch_samples())
                self._sleep(self._pacer.delay(self._sim.sample_index * self._sample_period))
        except Exception as exc:
            if self._fail('physics', exc):
                raise

    def _fail(self, thread: str, exc: Exception) -> bool:
        """End the run with exit code 1 after a thread's unexpected error; True to re-raise it."""
        self._running = False
        if self.exit_request.is_set:
            return False
        self.request_exit(EXIT_FAILURE, f'{thread} thread failed: {type(exc).__name__}: {exc}')
        return True

    def _run_publisher(self) -> None:
        try:
            while self._running:
                try:
                    batch = self._outbox.get(timeout=POLL_S)
                except queue.Empty:
                    continue
                for publisher, build in batch:
                    publisher.publish(build())
                with self._published:
                    self._batches_published += 1
                    self._published.notify_all()
        except Exception as exc:
            if self._fail('publisher', exc):
                raise
        finally:
            with self._published:
                self._published.notify_all()

    def _hand_over(self) -> None:
        """Queue the stepped batch for the publisher thread (blocks while the queue is full)."""
        batch, self._stepped = self._stepped, None
        while batch is not None and self._running:
            try:
                self._outbox.put(batch, timeout=POLL_S)
            except queue.Full:
                continue
            self._batches_queued += 1
            return

    def _drain(self) -> None:
        """Wait until everything stepped so far is published."""
        self._hand_over()
        target = self._batches_queued
        with self._published:
            while self._running and self._batches_published < target:
                self._published.wait(timeout=POLL_S)

    def _run_task(self, *, timeout: float | None) -> bool:
        try:
            task = self._tasks.get(timeout=timeout) if timeout else self._tasks.get_nowait()
        except queue.Empty:
            return False
        task()
        return True

    def _run_pending_tasks(self) -> None:
        while self._run_task(timeout=None):
            pass

    def _sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of wall time, running commands that arrive meanwhile."""
        if seconds > 0.0:
            self._hand_over()
        deadline = time.monotonic() + seconds
        while self._running:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return
            self._run_task(timeout=remaining)

    def _advance(self, n: int) -> None:
        """Step ``n`` samples in one call and queue their messages.

        Per ``samples_per_message`` samples: the deflection message, then /clock, then the
        state topics due at that message, with the state after its last sample. Markers (at a
        wall-clock rate) at the end of the batch."""
        sim = self._sim
        first = sim.sample_index
        period_ns = self._sample_period_ns
        # The whisk command of each sample is the trajectory's value at the sample's start.
        angles = self._whisk.angles((first + np.arange(n)) * period_ns) if sim.can_whisk else None
        hall = sim.step_samples(n, whisk_angles=angles, before_stepping=self._hand_over)
        self._check_physics()
        end = first + n
        # (publisher, message builder with its arguments bound): built on the publisher thread.
        batch: list[tuple[Any, Callable[[], Any]]] = []
        for slot in message_slots(first, n, samples_per_message=self._spm, period_ns=period_ns):
            batch.append(
                (
                    self._deflection_pub,
                    partial(
                        self._deflection_msgs,
                        hall[slot.offset : slot.offset + slot.count],
                        first_sample_index=slot.first,
                        stamp_ns=slot.stamp_ns,
                    ),
                )
            )
            batch.append((self._clock_pub, partial(self._clock_msgs, slot.end_ns)))
            due = self._due_state_topics(slot.first, slot.end)
            if due:
                state = sim.sample_state(slot.end - first)
                batch.extend((publisher, builder(state, slot.end_ns)) for publisher, builder in due)
        self._collect_markers(batch, end * period_ns)
        self._stepped = batch  # handed over before the next batch steps, or before a wait
        if end // PRUNE_SAMPLES > first // PRUNE_SAMPLES:
            self._whisk.prune(end * period_ns)

    def _check_physics(self) -> None:
        """Every MuJoCo warning of the last physics call: an ERROR in the log and on /diagnostics."""
        for warning in self._sim.take_physics_warnings():
            self._physics_warnings += warning.count
            self._last_physics_warning = str(warning)
            self.get_logger().error(f'physics: {warning}', throttle_duration_sec=1.0)

    def _due_state_topics(self, first: int, end: int) -> list[tuple[Any, StateBuilder]]:
        """(publisher, builder factory) of the subscribed state topics due in the samples (first, end]."""
        return [
            (publisher, builder)
            for gate, publisher, builder in self._state_topics
            if gate.due(first, end) and publisher.get_subscription_count()
        ]

    def _collect_markers(self, batch: list[tuple[Any, Callable[[], Any]]], stamp_ns: int) -> None:
        if self._marker_period <= 0.0:
            return
        now = time.monotonic()
        if now >= self._next_marker:
            self._next_marker = max(self._next_marker + self._marker_period, now)
            if self._marker_pub.get_subscription_count():
                sim = self._sim
                batch.append(
                    (
                        self._marker_pub,
                        partial(
                            self._marker_msgs,
                            sim.whisker_polylines(),
                            sim.in_contact(),
                            sim.contact_points(),
                            sim.scene_markers(),
                            stamp_ns=stamp_ns,
                        ),
                    )
                )

    def _batch_samples(self) -> int:
        """Samples of the next batch: one message's worth, ``unthrottled_messages_per_batch`` when unthrottled."""
        return self._spm if self._pacer.real_time_factor > 0.0 else self._unthrottled_batch

    def _on_scene_changed(self) -> None:
        """Refresh what depends on the model (after start, set_scene, reset)."""
        sim = self._sim
        p = self._params
        self._sample_period = float(sim.sample_period)
        self._sample_period_ns = round(self._sample_period * 1e9)
        self._steps_per_sample = max(1, round(sim.sample_period / sim.timestep))
        self._whisker_names = list(sim.whisker_names)
        self._num_whiskers = len(self._whisker_names)
        self._whisk = WhiskCommand(self._num_whiskers, initial_angle=0.0)
        self._deflection_frame = RIG_FRAMES.get(sim.rig, self._world_frame)
        # One reused message per topic: constant fields (names, frames, marker shapes) are set once.
        self._deflection_msgs = messages.DeflectionMessages(
            whisker_names=self._whisker_names, sample_period=self._sample_period, frame_id=self._deflection_frame
        )
        self._clock_msgs = messages.ClockMessages()
        self._joint_msgs = messages.JointStateCdr(sim.joint_names)  # serialized once per layout: names are many
        self._arm_msgs = messages.PoseMessages(self._world_frame)
        self._stage_msgs = messages.PoseMessages(RIG_FRAMES['stage'])
        self._truth_msgs = messages.GroundTruthMessages(self._whisker_names, frame_id=self._world_frame)
        self._marker_msgs = messages.MarkerArrayMessages(frame_id=self._world_frame)
        # (rate gate, publisher, builder factory: (state, stamp) -> message builder with its data bound).
        self._state_topics: list[tuple[RateGate, Any, StateBuilder]] = [
            (
                RateGate(p['joint_state_rate'], self._sample_period),
                self._joint_pub,
                lambda state, stamp_ns: partial(
                    self._joint_msgs, state.joint_positions, state.joint_velocities, stamp_ns=stamp_ns
                ),
            ),
            (
                RateGate(p['ground_truth_rate'], self._sample_period),
                self._truth_pub,
                lambda state, stamp_ns: partial(self._truth_msgs, sim.ground_truth(state), stamp_ns=stamp_ns),
            ),
        ]
        if sim.rig == 'g1':
            self._state_topics.append(
                (
                    RateGate(p['arm_pose_rate'], self._sample_period),
                    self._arm_pub,
                    lambda state, stamp_ns: partial(self._arm_msgs, state.head_position, stamp_ns=stamp_ns),
                )
            )
        else:
            self._state_topics.append(
                (
                    RateGate(p['stage_pose_rate'], self._sample_period),
                    self._stage_pub,
                    lambda state, stamp_ns: partial(self._stage_msgs, state.stage_position, stamp_ns=stamp_ns),
                )
            )
        self._marker_period = 1.0 / p['marker_rate'] if p['marker_rate'] > 0.0 else 0.0
        self._next_marker = time.monotonic()
        self._pacer.anchor(sim.sample_index * self._sample_period)
        self._publish_variability()

    def _publish_variability(self) -> None:
        """Publish this session's draws on sim/variability (latched), stamped with the current sim time.

        Called with everything stepped before published (start, or a service after its drain),
        so the draws precede the first sample they apply to."""
        self._variability_pub.publish(
            messages.session_variability_message(self._sim.describe_variability(), stamp_ns=self._now_ns())
        )

    def _scene_summary(self) -> str:
        sim = self._sim
        v = sim.describe_variability()
        return (
            f"rig '{sim.rig}', object '{sim.object_name or 'none'}', {self._num_whiskers} whisker(s) "
            f'{self._whisker_names}, timestep {sim.timestep:g} s, variability {v["profile"]!r} '
            f'(robot seed {v["robot_seed"]}, session seed {v["session_seed"]})'
        )

    def _now_ns(self) -> int:
        return self._sim.sample_index * self._sample_period_ns

    def _whisk_limits(self) -> tuple[float, float]:
        lo, hi = self._sim.config.g1_rig.whisking.angle_range
        return float(lo), float(hi)

    # ----------------------------------------------------------------- hand-over from callbacks

    def _submit(self, task: Callable[[], Any]) -> Future:
        """Run ``task`` on the physics thread; the returned future gets its result."""
        future: Future = Future()

        def run() -> None:
            if not future.set_running_or_notify_cancel():
                return
            try:
                future.set_result(task())
            except Exception as exc:  # noqa: BLE001 - delivered to the waiting caller
                future.set_exception(exc)

        self._tasks.put(run)
        return future

    def _diagnostic_reports(self) -> list[Report]:
        """/diagnostics: requested vs achieved real-time factor, physics warnings, rejected commands."""
        now, sample = time.monotonic(), self._sim.sample_index
        wall0, sample0 = self._rtf_window
        self._rtf_window = (now, sample)
        achieved = (sample - sample0) * self._sample_period / (now - wall0) if now > wall0 else 0.0
        requested = self._pacer.real_time_factor
        if self._physics_warnings:
            level, message = ERROR, f'physics warnings: {self._last_physics_warning}'
        elif not self._paused and requested > 0 and achieved < 0.9 * requested:
            level, message = WARN, f'slower than requested (real-time factor {achieved:.2f} of {requested:g})'
        else:
            level, message = OK, 'paused' if self._paused else 'running'
        return [
            Report(
                'sim: physics',
                level,
                message,
                {
                    'real_time_factor_requested': requested,
                    'real_time_factor_achieved': achieved,
                    'sim_time_s': sample * self._sample_period,
                    'paused': self._paused,
                    'physics_warnings': self._physics_warnings,
                    'rejected_commands': self._rejected,
                },
            )
        ]

    def _reject(self, topic: str, reason: str) -> None:
        """WARN that a command was rejected; the same reason repeats at most every 2 s."""
        self._rejected += 1
        key = f'{topic}: {reason}'
        now = time.monotonic()
        if now - self._warned.get(key, -math.inf) >= 2.0:
            self._warned[key] = now
            self.get_logger().warn(f'rejected {key}')

    def _on_arm_command(self, msg: ArmCommand) -> None:
        target = (msg.target.x, msg.target.y, msg.target.z)
        speed = msg.max_speed

        def apply() -> None:
            if self._sim.rig != 'g1':
                self._reject('arm/command', f"rig is '{self._sim.rig}': there is no arm")
                return
            try:
                self._sim.set_arm_target(target, speed)
            except ValueError as exc:
                self._reject('arm/command', str(exc))

        self._submit(apply)

    def _on_stage_command(self, msg: StageSetpoint) -> None:
        values = (msg.x, msg.y, msg.vx, msg.vy)

        def apply() -> None:
            if self._sim.rig != 'stage':
                self._reject('xy_stage/command', f"rig is '{self._sim.rig}': there is no XY stage")
                return
            try:
                self._sim.set_stage_setpoint(*values)
            except ValueError as exc:
                self._reject('xy_stage/command', str(exc))

        self._submit(apply)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        joints = list(msg.joint_names)
        stamp = time_ns(msg.header.stamp)
        offsets = [time_ns(pt.time_from_start) for pt in msg.points]
        positions = [list(pt.positions) for pt in msg.points]

        def apply() -> None:
            if not self._sim.can_whisk:
                self._reject('whisk/trajectory', f"rig is '{self._sim.rig}': there are no whisking actuators")
                return
            now = self._now_ns()
            try:
                traj = parse_trajectory(
                    joints,
                    self._whisker_names,
                    stamp,
                    offsets,
                    positions,
                    now_ns=now,
                    angle_limits=self._whisk_limits(),
                )
            except ValueError as exc:
                self._reject('whisk/trajectory', str(exc))
                return
            traj = self._sim.vary_whisk(traj)  # this robot's whisking motors: per-cycle jitter
            if not self._whisk.apply(traj, now):
                self._reject(
                    'whisk/trajectory',
                    f'all points lie in the past (last at {traj.times_ns[-1] * 1e-9:.3f} s, '
                    f'now {now * 1e-9:.3f} s): holding the last point',
                )

        self._submit(apply)

    def _call(self, task: Callable[[], Any]) -> Any:
        return self._submit(task).result(timeout=SERVICE_TIMEOUT_S)

    def _srv_set_scene(self, request: SetScene.Request, response: SetScene.Response) -> SetScene.Response:
        def apply() -> str:
            self._drain()
            self._sim.set_scene(
                rig=request.rig or None, object_name=request.object_name or None, rows=request.rows or None
            )
            self._on_scene_changed()
            return self._scene_summary()

        return self._answer(response, apply, 'sim/set_scene')

    def _srv_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        def apply() -> str:
            if request.session_seed > SEED_MAX:
                raise ValueError(
                    f'sim/reset: session_seed must be <= {SEED_MAX} (negative keeps the '
                    f'current session), got {request.session_seed}'
                )
            self._drain()
            seed = request.seed if request.seed >= 0 else None
            if request.session_seed >= 0:
                if seed is not None:
                    self._sim.seed = seed  # the Hall noise seed the rebuild starts from
                self._sim.new_session(request.session_seed)  # rebuilds the model and resets
            else:
                self._sim.reset(seed=seed)
            self._on_scene_changed()
            return f'reset to t = 0 ({self._scene_summary()})'

        return self._answer(response, apply, 'sim/reset')

    def _answer(self, response: Any, task: Callable[[], str], name: str) -> Any:
        try:
            response.message = self._call(task)
            response.success = True
            self.get_logger().info(f'{name}: {response.message}')
        except (ValueError, KeyError) as exc:
            response.success = False
            response.message = str(exc)
            self.get_logger().warn(f'{name} failed: {exc}')
        return response

    def _srv_set_pause(self, request: SetPause.Request, response: SetPause.Response) -> SetPause.Response:
        def apply() -> bool:
            self._drain()
            if self._paused and not request.pause:
                self._pacer.anchor(self._sim.sample_index * self._sample_period)
            self._paused = bool(request.pause)
            self._restart_rtf_window()
            return self._paused

        response.paused = self._call(apply)
        response.success = True
        response.message = 'paused' if response.paused else 'running'
        return response

    def _srv_step(self, request: Step.Request, response: Step.Response) -> Step.Response:
        def apply() -> str:
            if not self._paused:
                raise ValueError('sim/step needs a paused simulation (call sim/set_pause first)')
            if request.steps < 1:
                raise ValueError(f'sim/step: steps must be >= 1, got {request.steps}')
            samples = -(-request.steps // self._steps_per_sample)
            remaining = samples
            while remaining > 0:
                n = min(remaining, self._spm)
                self._advance(n)
                remaining -= n
            self._drain()
            return (
                f'advanced {samples} sample(s) = {samples * self._steps_per_sample} physics step(s) '
                f'to t = {self._now_ns() * 1e-9:.6f} s'
            )

        try:
            response.message = self._call(apply)
            response.success = True
        except ValueError as exc:
            response.success = False
            response.message = str(exc)
            self.get_logger().warn(str(exc))
        response.sim_time = time_msg(self._call(self._now_ns))
        return response

    def _on_set_parameters(self, values: dict[str, Any]) -> str | None:
        """``real_time_factor`` changes at run time (the rules keep the others read-only)."""
        if 'real_time_factor' in values:
            value = float(values['real_time_factor'])
            self._submit(lambda: setattr(self._pacer, 'real_time_factor', value))
        return None


def main(args: list[str] | None = None) -> int:
    """Run the sim node; exit code 2 (after one line naming the parameter) on bad start parameters."""
    return run_node(SimNode, name='sim', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
