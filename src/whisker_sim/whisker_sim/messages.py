"""Conversions between the simulator core's state and ROS messages (used by the sim node).

Everything here is cheap at 1 kHz: sample arrays go into the messages' ``array.array``
fields through their raw bytes (no per-element Python work), and timestamps are integer
nanoseconds.

The functions build a fresh message per call. The ``*Messages`` classes are for a publisher
in a loop: each keeps one message object whose constant fields (names, frames, marker
shapes) are set once, and refreshes only what changes. rclpy converts a message when
``publish`` is called, so reusing the object for the next publish is safe; keep a returned
message only until the next call. :class:`JointStateCdr` goes one step further for the message
with the most names (every joint of the model): it returns the serialized bytes, built in a
preallocated buffer, which ``publish`` sends as they are.
"""

from __future__ import annotations

import array
import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, PoseStamped, Vector3
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Header
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from whisker_common.stamps import NS_PER_S, set_time, time_msg
from whisker_interfaces.msg import GroundTruth, SessionVariability, WhiskCycle, WhiskerDeflection
from whisker_sim.whisk_command import WHOLE_ROW_JOINT
from whisker_sim.whisk_pattern import Trajectory, WhiskEvent

UINT32_MAX = 2**32 - 1


def float32_array(values: np.ndarray) -> array.array:
    """``array.array('f')`` of ``values`` (any shape, flattened row-major) without a Python loop."""
    return array.array('f', np.ascontiguousarray(values, dtype=np.float32).tobytes())


def float64_array(values: np.ndarray) -> array.array:
    """``array.array('d')`` of ``values`` (flattened row-major) without a Python loop."""
    return array.array('d', np.ascontiguousarray(values, dtype=np.float64).tobytes())


def deflection_message(
    hall: np.ndarray,
    *,
    first_sample_index: int,
    stamp_ns: int,
    sample_period: float,
    whisker_names: Sequence[str],
    frame_id: str,
) -> WhiskerDeflection:
    """WhiskerDeflection of ``hall`` (n, W, 2) volts: sample-major flat arrays, stamp of the first sample."""
    return DeflectionMessages(whisker_names=whisker_names, sample_period=sample_period, frame_id=frame_id)(
        hall, first_sample_index=first_sample_index, stamp_ns=stamp_ns
    )


class DeflectionMessages:
    """One reused WhiskerDeflection for a fixed set of whiskers (see the module docstring)."""

    def __init__(self, *, whisker_names: Sequence[str], sample_period: float, frame_id: str) -> None:
        self.message = WhiskerDeflection()
        self.message.header.frame_id = frame_id
        self.message.whisker_names = list(whisker_names)
        self.message.sample_period = float(sample_period)
        self._num_whiskers = len(whisker_names)

    def __call__(self, hall: np.ndarray, *, first_sample_index: int, stamp_ns: int) -> WhiskerDeflection:
        """The message of ``hall`` (n, W, 2) volts whose first sample is stamped ``stamp_ns``."""
        n = int(hall.shape[0])
        if hall.shape[1:] != (self._num_whiskers, 2):
            raise ValueError(f'hall must have shape (n, {self._num_whiskers}, 2), got {hall.shape}')
        # One float32 conversion of the batch, axis first: x and y are then contiguous halves.
        axes = hall.transpose(2, 0, 1).astype(np.float32, order='C')
        msg = self.message
        set_time(msg.header.stamp, stamp_ns)
        msg.num_samples = n
        msg.first_sample_index = int(first_sample_index)
        msg.hall_x = _float32_of(axes[0])
        msg.hall_y = _float32_of(axes[1])
        return msg


def _float32_of(values: np.ndarray) -> array.array:
    out = array.array('f')
    out.frombytes(memoryview(values).cast('B'))  # type: ignore[arg-type]  # numpy: ndarray.__buffer__ typed for 3.12+ only
    return out


def deflection_arrays(msg: WhiskerDeflection) -> np.ndarray:
    """The (num_samples, W, 2) Hall volts of a WhiskerDeflection (the inverse of the above)."""
    w = len(msg.whisker_names)
    x = np.frombuffer(msg.hall_x, dtype=np.float32).reshape(msg.num_samples, w)
    y = np.frombuffer(msg.hall_y, dtype=np.float32).reshape(msg.num_samples, w)
    return np.stack([x, y], axis=2)


def clock_message(ns: int) -> Clock:
    return Clock(clock=time_msg(ns))


class ClockMessages:
    """One reused rosgraph_msgs/Clock."""

    def __init__(self) -> None:
        self.message = Clock()

    def __call__(self, ns: int) -> Clock:
        set_time(self.message.clock, ns)
        return self.message


def joint_state_message(
    names: Sequence[str], positions: np.ndarray, velocities: np.ndarray, *, stamp_ns: int
) -> JointState:
    return JointStateMessages(names)(positions, velocities, stamp_ns=stamp_ns)


class JointStateMessages:
    """One reused JointState for a fixed list of joints (the names are converted once)."""

    def __init__(self, names: Sequence[str]) -> None:
        self.message = JointState()
        self.message.name = list(names)

    def __call__(self, positions: np.ndarray, velocities: np.ndarray, *, stamp_ns: int) -> JointState:
        msg = self.message
        set_time(msg.header.stamp, stamp_ns)
        msg.position = float64_array(positions)
        msg.velocity = float64_array(velocities)
        return msg


class JointStateCdr:
    """JointState for a fixed list of joints as its serialized CDR bytes (``publisher.publish``
    takes them as they are): the header's frame, the names and the layout are encoded once into
    a preallocated buffer, and each call writes only the stamp and the two value arrays into it.

    rclpy converts every name of a JointState message on every publish (on the G1 head with
    6 rows, 552 joints: 178 us to build and publish against 47 us for these bytes, one row's 92
    joints 73 us against 26 us). They deserialize to :class:`JointStateMessages`' message (effort
    empty); rclpy's own serialization of it only adds 4 bytes of trailing padding.
    """

    def __init__(self, names: Sequence[str], *, frame_id: str = '') -> None:
        self.names = list(names)
        n = len(self.names)
        out = bytearray(b'\x00\x01\x00\x00')  # CDR little endian; alignment counts from after it
        out += bytes(8)  # header.stamp: sec, nanosec (written per call)
        _cdr_string(out, frame_id)
        _cdr_align(out, 4)
        out += n.to_bytes(4, 'little')
        for name in self.names:
            _cdr_align(out, 4)
            _cdr_string(out, name)
        self._offsets = []
        for count in (n, n, 0):  # position, velocity, effort
            _cdr_align(out, 4)
            out += count.to_bytes(4, 'little')
            if count:
                _cdr_align(out, 8)
                self._offsets.append(len(out))
                out += bytes(8 * count)
        self._buffer = np.frombuffer(out, dtype=np.uint8).copy()
        self._stamp = self._buffer[4:12].view(np.uint32)
        self._positions = self._buffer[self._offsets[0] : self._offsets[0] + 8 * n].view(np.float64)
        self._velocities = self._buffer[self._offsets[1] : self._offsets[1] + 8 * n].view(np.float64)

    def __call__(self, positions: np.ndarray, velocities: np.ndarray, *, stamp_ns: int) -> bytes:
        sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
        self._stamp[0] = sec & 0xFFFFFFFF  # int32 sec, two's complement
        self._stamp[1] = nanosec
        self._positions[:] = positions
        self._velocities[:] = velocities
        return self._buffer.tobytes()


def _cdr_align(out: bytearray, n: int) -> None:
    """Pad ``out`` (encapsulation header included) to a multiple of ``n`` of the CDR payload."""
    out += bytes(-(len(out) - 4) % n)


def _cdr_string(out: bytearray, text: str) -> None:
    """A CDR string: uint32 length with the terminating NUL, the UTF-8 bytes, NUL (``out`` 4-aligned)."""
    data = text.encode()
    out += (len(data) + 1).to_bytes(4, 'little')
    out += data + b'\x00'


def pose_message(
    position: Sequence[float], *, stamp_ns: int, frame_id: str, orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0)
) -> PoseStamped:
    """PoseStamped at ``position`` (x, y[, z]); ``orientation`` as a quaternion (x, y, z, w)."""
    return PoseMessages(frame_id)(position, stamp_ns=stamp_ns, orientation=orientation)


class PoseMessages:
    """One reused PoseStamped in a fixed frame."""

    def __init__(self, frame_id: str) -> None:
        self.message = PoseStamped()
        self.message.header.frame_id = frame_id

    def __call__(
        self,
        position: Sequence[float] | np.ndarray,
        *,
        stamp_ns: int,
        orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
    ) -> PoseStamped:
        msg = self.message
        set_time(msg.header.stamp, stamp_ns)
        _set_point(msg.pose.position, position)
        q = msg.pose.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in orientation)
        return msg


def _set_point(point: Point, xyz: Sequence[float] | np.ndarray) -> None:
    """Set a Point from (x, y[, z]) (z = 0 when absent)."""
    values = [float(v) for v in xyz]
    point.x, point.y = values[0], values[1]
    point.z = values[2] if len(values) > 2 else 0.0


def ground_truth_message(
    truth: Mapping[str, Any], whisker_names: Sequence[str], *, stamp_ns: int, frame_id: str
) -> GroundTruth:
    """GroundTruth from the dict of ``WhiskerSimulator.ground_truth()``."""
    return GroundTruthMessages(whisker_names, frame_id=frame_id)(truth, stamp_ns=stamp_ns)


class GroundTruthMessages:
    """One reused GroundTruth for a fixed list of whiskers."""

    def __init__(self, whisker_names: Sequence[str], *, frame_id: str) -> None:
        self.message = GroundTruth()
        self.message.header.frame_id = frame_id
        self.message.whisker_names = list(whisker_names)

    def __call__(self, truth: Mapping[str, Any], *, stamp_ns: int) -> GroundTruth:
        """The message of a ``WhiskerSimulator.ground_truth()`` dict."""
        msg = self.message
        set_time(msg.header.stamp, stamp_ns)
        msg.rig = str(truth['rig'])
        msg.object_name = str(truth['object_name'] or '')
        msg.object_index = int(truth['object_index'])
        msg.object_diameter = float(truth['object_diameter'])
        _set_point(msg.head_in_object, truth['head_in_object'])
        _set_point(msg.pole_position, truth['pole_position'])
        msg.pole_radial_distance = float(truth['pole_radial_distance'])
        msg.in_contact = [bool(v) for v in truth['in_contact']]
        return msg


def session_variability_message(description: Mapping[str, Any], *, stamp_ns: int) -> SessionVariability:
    """sim/variability of a ``WhiskerSimulator.describe_variability()`` dict, stamped ``stamp_ns``.

    Profile, seeds and rig are copied into their own fields (a subscriber can select on them
    without parsing JSON); ``draws_json`` is the whole dict as strict JSON with sorted keys, so
    the same session always gives the same text. ValueError if a seed does not fit the
    message's uint32 or a draw is not finite.
    """
    seeds = {key: description[key] for key in ('robot_seed', 'session_seed')}
    for key, value in seeds.items():
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= UINT32_MAX:
            raise ValueError(f'SessionVariability.{key} must be an integer in 0..{UINT32_MAX}, got {value!r}')
    msg = SessionVariability()
    set_time(msg.header.stamp, stamp_ns)
    msg.profile = str(description['profile'])
    msg.robot_seed = seeds['robot_seed']
    msg.session_seed = seeds['session_seed']
    msg.rig = str(description['rig'])
    msg.draws_json = json.dumps(description, sort_keys=True, allow_nan=False)
    return msg


def session_variability_draws(msg: SessionVariability) -> dict[str, Any]:
    """The ``describe_variability()`` dict a SessionVariability carries (the inverse of the above)."""
    return json.loads(msg.draws_json)


WHISKER_COLOUR = ColorRGBA(r=0.85, g=0.85, b=0.80, a=1.0)
TOUCHING_COLOUR = ColorRGBA(r=1.0, g=0.55, b=0.1, a=1.0)
CONTACT_COLOUR = ColorRGBA(r=1.0, g=0.1, b=0.1, a=1.0)
OBJECT_COLOUR = ColorRGBA(r=0.3, g=0.55, b=0.9, a=0.8)
ROBOT_COLOUR = ColorRGBA(r=0.95, g=0.8, b=0.1, a=0.9)
ROBOT_PARTS = ('head', 'follicle_case')  # scene shapes that belong to the robot, not the object
_SHAPES = {'cylinder': Marker.CYLINDER, 'box': Marker.CUBE, 'sphere': Marker.SPHERE}


def marker_array(
    polylines: Sequence[np.ndarray],
    in_contact: Sequence[bool],
    contact_points: np.ndarray,
    scene: Sequence[Mapping[str, Any]],
    *,
    stamp_ns: int,
    frame_id: str,
    line_width: float = 0.001,
) -> MarkerArray:
    """whiskers/markers: a DELETEALL, then whiskers (LINE_STRIP, orange while touching), contact
    points (SPHERE_LIST) and the scene's shapes (objects and head).

    ``scene`` holds dicts as ``WhiskerSimulator.scene_markers()`` returns them: name, shape
    ('cylinder' | 'box' | 'sphere'), position (3,), orientation (w, x, y, z) (MuJoCo's order),
    size (3,) (the marker scale: full extents).

    The DELETEALL first means a scene change (fewer whiskers, another object) never leaves
    stale markers behind in RViz or Foxglove.
    """
    return MarkerArrayMessages(frame_id=frame_id, line_width=line_width)(
        polylines, in_contact, contact_points, scene, stamp_ns=stamp_ns
    )


class MarkerArrayMessages:
    """One reused marker array (see :func:`marker_array`): the markers are built on the first
    call and whenever the layout (whisker count, points per whisker, scene shapes) changes;
    otherwise only the stamp, points, colours and scene poses are refreshed."""

    def __init__(self, *, frame_id: str, line_width: float = 0.001) -> None:
        self._frame_id = frame_id
        self._line_width = line_width
        self._layout: tuple | None = None
        self._header = Header(frame_id=frame_id)
        self.message = MarkerArray()

    def __call__(
        self,
        polylines: Sequence[np.ndarray],
        in_contact: Sequence[bool] | np.ndarray,
        contact_points: np.ndarray,
        scene: Sequence[Mapping[str, Any]],
        *,
        stamp_ns: int,
    ) -> MarkerArray:
        lines = [np.asarray(line, dtype=float).reshape(-1, 3) for line in polylines]
        layout = (
            tuple(len(line) for line in lines),
            tuple((str(item.get('name', 'scene')), item['shape']) for item in scene),
        )
        if layout != self._layout:
            self._build(layout)
        set_time(self._header.stamp, stamp_ns)  # shared by every marker
        for m, points, line, touching in zip(self._strips, self._strip_points, lines, in_contact):
            m.color = TOUCHING_COLOUR if touching else WHISKER_COLOUR
            for point, (x, y, z) in zip(points, line.tolist()):
                point.x, point.y, point.z = x, y, z
        contacts = np.asarray(contact_points, dtype=float).reshape(-1, 3)
        self._contacts.points = [Point(x=x, y=y, z=z) for x, y, z in contacts.tolist()]
        for m, item in zip(self._shapes, scene):
            _set_point(m.pose.position, item['position'][:3])
            qw, qx, qy, qz = (float(v) for v in item.get('orientation', (1.0, 0.0, 0.0, 0.0)))
            q = m.pose.orientation
            q.x, q.y, q.z, q.w = qx, qy, qz, qw
            m.scale.x, m.scale.y, m.scale.z = (float(v) for v in item['size'])
        return self.message

    def _build(self, layout: tuple) -> None:
        line_lengths, shapes = layout
        for i, (_, shape) in enumerate(shapes):
            if shape not in _SHAPES:
                raise ValueError(f'scene marker {i}: unknown shape {shape!r} (expected one of {sorted(_SHAPES)})')
        header = self._header
        markers = [Marker(header=header, action=Marker.DELETEALL)]
        self._strips, self._strip_points = [], []
        for i, length in enumerate(line_lengths):
            m = Marker(header=header, ns='whiskers', id=i, type=Marker.LINE_STRIP, action=Marker.ADD)
            m.pose.orientation.w = 1.0
            m.scale.x = self._line_width
            m.points = [Point() for _ in range(length)]
            self._strips.append(m)
            self._strip_points.append(m.points)
            markers.append(m)
        m = Marker(header=header, ns='contacts', id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
        m.pose.orientation.w = 1.0
        m.scale = Vector3(x=0.004, y=0.004, z=0.004)
        m.color = CONTACT_COLOUR
        self._contacts = m
        markers.append(m)
        self._shapes = []
        for i, (name, shape) in enumerate(shapes):
            m = Marker(header=header, ns=name, id=i, type=_SHAPES[shape], action=Marker.ADD)
            m.color = ROBOT_COLOUR if name in ROBOT_PARTS else OBJECT_COLOUR
            self._shapes.append(m)
            markers.append(m)
        self.message.markers = markers
        self._layout = layout


def trajectory_message(traj: Trajectory) -> JointTrajectory:
    """whisk/trajectory of a whisk pattern's way-points: joint 'whisk', header.stamp = the first one's time."""
    msg = JointTrajectory()
    msg.header.stamp = time_msg(traj.stamp_ns)
    msg.joint_names = [WHOLE_ROW_JOINT]
    points = []
    for offset, angle, rate in zip(traj.offsets_ns.tolist(), traj.angles.tolist(), traj.rates.tolist()):
        sec, nanosec = divmod(offset, NS_PER_S)
        points.append(
            JointTrajectoryPoint(
                positions=[angle], velocities=[rate], time_from_start=Duration(sec=sec, nanosec=nanosec)
            )
        )
    msg.points = points
    return msg


def cycle_message(event: WhiskEvent) -> WhiskCycle:
    """whisk/cycle of a whisk pattern's event (the generator node publishes it, trial bags store it)."""
    c = event.cycle
    return WhiskCycle(
        header=Header(stamp=time_msg(event.stamp_ns)),
        event=int(event.kind),
        index=c.index,
        cycle_start=time_msg(c.start_ns),
        retraction_start=time_msg(c.retraction_ns),
        cycle_end=time_msg(c.end_ns),
        frequency=c.params.frequency,
        amplitude=c.params.amplitude,
        setpoint=c.params.setpoint,
        contact_terminated=c.contact_terminated,
    )
