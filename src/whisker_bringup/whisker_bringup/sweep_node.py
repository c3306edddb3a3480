"""The ``sweep`` node: moves the G1 head along a straight line and reports what is perceived.

It drives a run the way the experimenter of Lepora et al. 2012 drove the arm: first to the
start of the sweep (at ``approach_speed``), then, once there, along the sweep at
``sweep_speed``. Meanwhile it prints every percept of the decision node (shape, position,
whisks used, or a null decision) next to the ground truth, and when the sweep is done (plus
``linger`` seconds for the last decision) it writes a JSON summary and exits, which ends the
graph it belongs to (it is the graph's required node). All timing is simulation time.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from geometry_msgs.msg import PoseStamped

from whisker_common.node_parameters import declare_parameters
from whisker_common.qos import COMMAND, SENSOR_STREAM
from whisker_common.runtime import ManagedNode, run_node
from whisker_interfaces.msg import ArmCommand, GroundTruth, Percept

PACKAGE = 'whisker_bringup'


def describe_percept(msg: Percept, truth: GroundTruth | None, displacement: float | None) -> str:
    """One human-readable line for a percept, with the ground truth when known.

    ``displacement`` is the head's distance along the sweep from its start [m]: what a percept's
    position means (the classes of the model are positions along the same sweep).
    """
    if msg.is_null:
        text = f'percept #{msg.decision_index}: null decision after {msg.whisks_used} whisks'
    else:
        where = (
            f'position {msg.position_mean * 1e3:.1f} +/- {msg.position_std * 1e3:.1f} mm'
            if math.isfinite(msg.position_mean)
            else f'position {msg.position * 1e3:.1f} mm'
        )
        shape_p = f', p(shape)={msg.shape_probability:.2f}' if math.isfinite(msg.shape_probability) else ''
        if math.isfinite(msg.confidence) and msg.confidence != msg.shape_probability:
            shape_p += f' (calibrated {msg.confidence:.2f})'
        text = (
            f'percept #{msg.decision_index}: shape {msg.shape_diameter * 1e3:.0f} mm{shape_p}, '
            f'{where}, p={msg.probability:.2f}, {msg.whisks_used} whisks'
        )
    if truth is not None:
        text += f'  (truth: {truth.object_diameter * 1e3:.0f} mm'
        text += f', position {displacement * 1e3:.1f} mm)' if displacement is not None else ')'
    return text


def _mm(value: float) -> float | None:
    return round(value * 1e3, 3) if math.isfinite(value) else None


class SweepNode(ManagedNode):
    """Commands the arm sweep, prints percepts, exits with a summary when the sweep is over."""

    def __init__(self) -> None:
        super().__init__('sweep')
        p = declare_parameters(self, PACKAGE, 'sweep')
        self.start_point = np.asarray(p['start'], dtype=float)
        self.end_point = np.asarray(p['end'], dtype=float)
        self.sweep_speed = float(p['sweep_speed'])
        self.approach_speed = float(p['approach_speed'])
        self.linger = float(p['linger'])
        self.tolerance = float(p['position_tolerance'])
        self.summary_path = str(p['summary_path'])
        self.arm_pub = self.create_publisher(ArmCommand, 'arm/command', COMMAND)
        self.create_subscription(PoseStamped, 'arm/pose', self.on_pose, SENSOR_STREAM)
        self.create_subscription(Percept, 'perception/percept', self.on_percept, COMMAND)
        self.create_subscription(GroundTruth, 'sim/ground_truth', self.on_truth, SENSOR_STREAM)
        self.phase = 'approach'
        self.truth: GroundTruth | None = None
        self.here: np.ndarray | None = None
        self.percepts: list[dict] = []
        self.done_at: float | None = None
        self.finished = False
        self.sweep_started_at: float | None = None
        self.create_timer(0.5, self.resend)

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def command(self, target: np.ndarray, speed: float) -> None:
        msg = ArmCommand(max_speed=speed)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.target.x, msg.target.y, msg.target.z = (float(v) for v in target)
        self.arm_pub.publish(msg)

    def resend(self) -> None:
        """Re-send the current phase's target (commands are idempotent; late joiners get it)."""
        if self.phase == 'approach':
            self.command(self.start_point, self.approach_speed)
        elif self.phase == 'sweep':
            self.command(self.end_point, self.sweep_speed)

    def displacement(self) -> float | None:
        """Distance of the head along the sweep from its start [m], once sweeping."""
        if self.here is None or self.phase == 'approach':
            return None
        direction = self.end_point - self.start_point
        return float(np.dot(self.here - self.start_point, direction) / np.linalg.norm(direction))

    def on_pose(self, msg: PoseStamped) -> None:
        here = np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z])
        self.here = here
        if self.phase == 'approach' and np.linalg.norm(here - self.start_point) < self.tolerance:
            self.phase = 'sweep'
            self.sweep_started_at = self.now_s()
            self.get_logger().info(
                f'at the start of the sweep; sweeping {np.linalg.norm(self.end_point - self.start_point) * 1e3:.0f}'
                f' mm at {self.sweep_speed * 1e3:.1f} mm/s'
            )
            self.command(self.end_point, self.sweep_speed)
        elif self.phase == 'sweep' and np.linalg.norm(here - self.end_point) < self.tolerance:
            self.phase = 'linger'
            self.done_at = self.now_s()
            self.get_logger().info('sweep complete')
        if self.phase == 'linger' and self.done_at is not None and self.now_s() - self.done_at >= self.linger:
            self.finish()

    def on_truth(self, msg: GroundTruth) -> None:
        self.truth = msg

    def on_percept(self, msg: Percept) -> None:
        displacement = self.displacement()
        self.get_logger().info(describe_percept(msg, self.truth, displacement))
        entry = {
            'decision_index': msg.decision_index,
            'is_null': msg.is_null,
            'class_name': msg.class_name,
            'shape_diameter_mm': None if msg.is_null else round(msg.shape_diameter * 1e3, 3),
            'position_mm': None if msg.is_null else round(msg.position * 1e3, 3),
            'probability': None if msg.is_null or math.isnan(msg.probability) else msg.probability,
            'whisks_used': msg.whisks_used,
            # the continuous estimate (posterior mean and spread of the position) and the shape marginal
            'position_mean_mm': _mm(msg.position_mean),
            'position_std_mm': _mm(msg.position_std),
            'shape_probability': None if not math.isfinite(msg.shape_probability) else msg.shape_probability,
            'confidence': None if not math.isfinite(msg.confidence) else msg.confidence,
            'method': msg.method,
        }
        if self.truth is not None:
            entry['true_object'] = self.truth.object_name
            entry['true_diameter_mm'] = round(self.truth.object_diameter * 1e3, 3)
            entry['true_head_x_mm'] = round(self.truth.head_in_object.x * 1e3, 3)
        if displacement is not None:
            entry['true_position_mm'] = round(displacement * 1e3, 3)
        self.percepts.append(entry)

    def finish(self) -> None:
        if self.finished:
            return
        self.finished = True
        summary = {
            'percepts': self.percepts,
            'decisions': len(self.percepts),
            'null_decisions': sum(p['is_null'] for p in self.percepts),
        }
        if self.summary_path:
            Path(self.summary_path).parent.mkdir(parents=True, exist_ok=True)
            Path(self.summary_path).write_text(json.dumps(summary, indent=2))
        self.request_exit(reason=f'{summary["decisions"]} decisions ({summary["null_decisions"]} null); done')


def main(args: list[str] | None = None) -> int:
    return run_node(SweepNode, name='sweep', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
