"""The ``decision`` node: sequential Bayesian perception of shape and position.

Buffers ``whiskers/deflection`` and the head's ``arm/pose``; on each EVENT_CYCLE_END of
``whisk/cycle`` it scores the samples stamped in ``[cycle_start, cycle_end)``, integrates them
with :class:`~whisker_perception.online.OnlinePerception` (``method``: ``tracking``, the
position-tracking filter moved by the head's displacement at the whisk's mid-time, or
``lepora2012``, the paper's stationary update) and publishes the posterior on
``perception/posterior``; when the stopping rule fires it publishes a ``perception/percept``
(null decisions too) and starts a new decision from uniform priors. A cycle is scored once the
sample just before its end has arrived, so the topics may arrive in any order. Outputs are
stamped with the whisk's ``cycle_end`` (simulation time). Without any ``arm/pose`` the tracking
filter takes the head as still.

A stream of more whiskers than the model's (the G1 head with more rows: 24 whiskers on
``rows: 6``, the reference model trained on row 0's four) is scored through the model's whiskers,
picked by name; a stream that lacks one of them stops the node with one line naming them.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import PoseStamped
from std_srvs.srv import Trigger

from whisker_common.node_parameters import declare_parameters
from whisker_common.qos import COMMAND, SENSOR_STREAM
from whisker_common.runtime import EXIT_FAILURE, ConfigurationError, ManagedNode, run_node
from whisker_common.stamps import time_msg, time_ns
from whisker_interfaces.msg import Percept, Posterior, WhiskCycle, WhiskerDeflection
from whisker_perception.histogram_model import HistogramModel, ModelFileError
from whisker_perception.node_common import DeflectionBuffer, reference_model_path
from whisker_perception.online import Decision, OnlinePerception, PoseTrack
from whisker_perception.segmentation import Cycle
from whisker_perception.stopping import StoppingRule

RULE_PARAMS = ('paradigm', 'threshold', 'interrogation_whisks', 'deadline_whisks', 'forced')
METHOD_PARAMS = ('method', 'motion_noise', 'position_axis')


def model_file(path: str) -> str:
    """The model file a ``model_path`` value names ('' = the installed reference model)."""
    return path or str(reference_model_path())


def load_model(path: str) -> HistogramModel:
    """The model of the file ``path``; ValueError naming it if unusable."""
    try:
        return HistogramModel.load(path)
    except (FileNotFoundError, ModelFileError) as exc:
        raise ValueError(f'cannot use model_path {path!r}: {exc}') from None


def make_perception(model: HistogramModel, rule: StoppingRule, params: dict) -> OnlinePerception:
    """The online core for the ``method``, ``motion_noise`` and ``position_axis`` parameters (ValueError if bad)."""
    axis = list(params['position_axis'])
    if len(axis) != 3:
        raise ValueError(f"position_axis must be [x, y, z] (all 0: the model's), got {axis}")
    return OnlinePerception(model, rule, method=params['method'], motion_noise=float(params['motion_noise']), axis=axis)


class DecisionNode(ManagedNode):
    def __init__(self) -> None:
        super().__init__('decision')
        params = declare_parameters(self, 'whisker_perception', 'decision', on_set=self._on_set_parameters)
        self.model_path = model_file(params['model_path'])
        try:
            self.model = load_model(self.model_path)
            self.rule = StoppingRule(**{k: params[k] for k in RULE_PARAMS})
            self.method_params = {k: params[k] for k in METHOD_PARAMS}
            self.perception = make_perception(self.model, self.rule, self.method_params)
        except ValueError as exc:
            raise ConfigurationError(f'decision: {exc}') from None
        self.buffer_s = float(params['buffer_s'])
        self.buffer = DeflectionBuffer()
        self.channels: np.ndarray | None = None  # the model's whiskers in the stream (None: the same list)
        self.poses = PoseTrack()
        self.pending: list[Cycle] = []
        self._reset_decision()
        self.decision_index = 0
        self.posterior_pub = self.create_publisher(Posterior, 'perception/posterior', COMMAND)
        self.percept_pub = self.create_publisher(Percept, 'perception/percept', COMMAND)
        self.create_subscription(WhiskerDeflection, 'whiskers/deflection', self._on_deflection, SENSOR_STREAM)
        self.create_subscription(WhiskCycle, 'whisk/cycle', self._on_cycle, COMMAND)
        self.create_subscription(PoseStamped, 'arm/pose', self._on_pose, SENSOR_STREAM)
        self.create_service(Trigger, 'perception/reset', self._on_reset)
        self.get_logger().info(
            f'model {self.model_path}: {self.model.n_classes} classes, whiskers {list(self.model.whisker_names)}; '
            f'{self.rule}; {self._describe_method()}'
        )

    def _describe_method(self) -> str:
        p = self.perception
        if p.method != 'tracking':
            return f'method {p.method}'
        lik = p.likelihood
        assert lik is not None  # the tracking method scores with one
        temp = (
            'eq. 5 mean (no temperature in the model)'
            if lik.temperature is None
            else f'temperature {lik.temperature:.3g}'
        )
        return (
            f'method tracking: bandwidth {lik.bandwidth * 1e3:.2f} mV, {temp}, motion noise '
            f'{p.motion_noise * 1e3:.2f} mm, position axis {np.round(p.axis, 3).tolist()} ({p.axis_source})'
        )

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, proposed: dict) -> str | None:
        """Apply parameters set at run time (the rules have checked each value); the reason if not."""
        values = {k: proposed.get(k, getattr(self.rule, k)) for k in RULE_PARAMS}
        method_values = {k: proposed.get(k, self.method_params[k]) for k in METHOD_PARAMS}
        model = None
        if 'model_path' in proposed:
            path = model_file(proposed['model_path'])
            model = load_model(path)  # ValueError: rejected with its reason
            if self.buffer.whisker_names is not None:
                channels = self._model_channels(model, self.buffer.whisker_names, path)
        rule = StoppingRule(**values)
        perception = make_perception(model or self.model, rule, method_values)
        restart = model is not None or method_values != self.method_params
        perception.last_head = self.perception.last_head
        self.rule, self.method_params = rule, method_values
        if restart:
            self.perception = perception
            self._reset_decision()
        else:
            self.perception.rule = rule
        if 'buffer_s' in proposed:
            self.buffer_s = float(proposed['buffer_s'])
        if model is not None:
            self.model, self.model_path = model, path
            if self.buffer.whisker_names is not None:
                self.channels = channels
        self.get_logger().info(f'parameters set; {self.rule}; {self._describe_method()}')
        return None

    def _on_deflection(self, msg: WhiskerDeflection) -> None:
        if self.buffer.whisker_names is None:
            names = tuple(msg.whisker_names)
            try:
                self.channels = self._model_channels(self.model, names, self.model_path)
            except ValueError as exc:
                self._fail(str(exc))
                return
            if self.channels is not None:
                self.get_logger().info(
                    f"the deflection stream has {len(names)} whiskers; scoring the model's "
                    f'{list(self.model.whisker_names)} (picked by name)'
                )
        if self.buffer.append_or_drop(msg, self.get_logger()):
            self._process()

    @staticmethod
    def _model_channels(model: HistogramModel, names: tuple[str, ...], path: str) -> np.ndarray | None:
        """Indices of ``model``'s whiskers in the stream's ``names`` (None: the very same list); ValueError."""
        if tuple(names) == model.whisker_names:
            return None
        return model.whisker_indices(names, source=f'model {path}')

    def _on_cycle(self, msg: WhiskCycle) -> None:
        if msg.event != WhiskCycle.EVENT_CYCLE_END:
            return
        try:
            self.pending.append(Cycle(int(msg.index), time_ns(msg.cycle_start), time_ns(msg.cycle_end)))
        except ValueError as exc:
            self.get_logger().error(f'ignoring whisk cycle: {exc}')
            return
        self._process()

    def _on_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        try:
            self.poses.append(time_ns(msg.header.stamp), (p.x, p.y, p.z))
        except ValueError as exc:
            self.get_logger().error(f'ignoring arm/pose: {exc}')

    def _on_reset(self, request, response):
        self._reset_decision()
        self.decision_index = 0
        response.success = True
        response.message = 'posterior reset to uniform; decision counter 0'
        return response

    # ------------------------------------------------------------------ processing
    def _reset_decision(self) -> None:
        self.perception.reset()
        self.evidence_start: int | None = None

    def _fail(self, message: str) -> None:
        self.request_exit(EXIT_FAILURE, message)

    def _process(self) -> None:
        latest = self.buffer.latest_ns()
        while self.pending and latest is not None and latest + self.buffer.period_ns >= self.pending[0].end_ns:
            cycle = self.pending.pop(0)
            times, values = self.buffer.take(cycle.start_ns, cycle.end_ns)
            if times.size == 0 or times[0] - cycle.start_ns >= 2 * self.buffer.period_ns:
                self.get_logger().info(f'whisk {cycle.index}: samples do not cover the cycle; skipped')
                continue
            self._integrate(cycle, values)
            self.buffer.drop_before(cycle.end_ns)
        if latest is not None and not self.pending:
            self.buffer.drop_before(latest - int(self.buffer_s * 1e9))
            self.poses.drop_before(latest - int(self.buffer_s * 1e9))

    def _integrate(self, cycle: Cycle, values: np.ndarray) -> None:
        head = self.poses.at((cycle.start_ns + cycle.end_ns) // 2)
        if self.channels is not None:
            values = values[:, self.channels]
        res = self.perception.whisk(values, head)
        if self.evidence_start is None:
            self.evidence_start = cycle.start_ns
        msg = Posterior()
        msg.header.stamp = time_msg(cycle.end_ns)
        msg.decision_index = self.decision_index
        msg.whisks = res.whisks
        msg.whisk_index = cycle.index
        msg.class_names = self.model.classes.names
        msg.probabilities = res.posterior.tolist()
        msg.log_likelihoods = res.log_likelihood.tolist()
        self.posterior_pub.publish(msg)
        if res.decision is not None:
            self._publish_percept(res.decision, cycle)
            self.decision_index += 1
            self.evidence_start = None

    def _publish_percept(self, d: Decision, cycle: Cycle) -> None:
        classes = self.model.classes
        msg = Percept()
        msg.header.stamp = time_msg(cycle.end_ns)
        msg.decision_index = self.decision_index
        msg.is_null = d.is_null
        msg.class_index, msg.probability = d.class_index, d.probability
        msg.shape_index, msg.position_index = d.shape_index, d.position_index
        msg.position_mean, msg.position_std = d.position_mean, d.position_std
        msg.shape_probability, msg.confidence = d.shape_probability, d.confidence
        if d.is_null:
            msg.class_name, msg.shape_diameter, msg.position = '', math.nan, math.nan
        else:
            msg.class_name = classes.names[d.class_index]
            msg.shape_diameter = float(classes.centre_diameters[d.class_index])
            msg.position = float(classes.centre_positions[d.class_index])
        msg.whisks_used = d.whisks
        msg.method = self.perception.method
        msg.paradigm = self.rule.paradigm
        msg.threshold = float(self.rule.threshold)
        msg.interrogation_whisks = self.rule.interrogation_whisks
        msg.deadline_whisks = self.rule.deadline_whisks
        msg.forced = self.rule.forced
        assert self.evidence_start is not None  # set by _integrate at the decision's first whisk
        msg.evidence_start = time_msg(self.evidence_start)
        msg.evidence_end = time_msg(cycle.end_ns)
        self.percept_pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    return run_node(DecisionNode, name='decision', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
