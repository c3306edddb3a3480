"""Online perception, whisk by whisk: what the ``decision`` node decides, without ROS.

Two methods:

* ``'tracking'`` (the default online): the model's smoothed, tempered likelihoods
  (:class:`~whisker_perception.likelihood.TemperedLikelihood`) integrated by the
  position-tracking filter (:class:`~whisker_perception.tracking.TrackingFilter`), which moves
  the posterior by the head's displacement between whisks. The displacement is the change of
  the head's world position projected on the model's position axis (the direction of travel of
  its training sweeps). The stopping rule looks at the shape marginal (the percept is the
  object's shape; the position is reported continuously, so evidence need not pile up on one
  position bin while the head moves): the decided shape is its MAP, with that shape's most
  probable position bin as the class.
* ``'lepora2012'``: the paper's method, unchanged: eq. 5 mean log-likelihoods of the raw
  histograms, stationary sequential Bayes from uniform priors, the MAP class.

Both stop by the same :class:`~whisker_perception.stopping.StoppingRule` (tracking: on the shape
marginal; lepora2012: on the class posterior, as the paper) and start the next decision from
uniform priors. Both report the continuous position (posterior
mean and standard deviation along the sweep) and the shape marginal of the decided shape;
tracking also its calibrated probability (``confidence``, :class:`~whisker_perception.confidence.ConfidenceMap`
of the model, where the model has one).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from whisker_perception.bayes import SequentialBayes
from whisker_perception.confidence import ConfidenceMap
from whisker_perception.histogram_model import HistogramModel
from whisker_perception.likelihood import TemperedLikelihood
from whisker_perception.stopping import NULL_CLASS, StoppingRule
from whisker_perception.tracking import DEFAULT_MOTION_NOISE, Estimate, TrackingFilter, estimate, position_step

METHODS = ('tracking', 'lepora2012')
# World-frame position axis for model files that do not record one (format 1): the direction of
# the lepora2012 sweep and of the sweep node's defaults (the head travels toward -x).
DEFAULT_POSITION_AXIS = (-1.0, 0.0, 0.0)


def position_axis(
    model: HistogramModel, override: Sequence[float] | np.ndarray | None = None
) -> tuple[np.ndarray, str]:
    """The unit position axis to project head moves on, and where it came from.

    ``override`` (a non-zero [x, y, z]) wins; else the model's; else :data:`DEFAULT_POSITION_AXIS`.
    """
    if override is not None:
        v = np.asarray(override, dtype=np.float64)
        if v.shape != (3,) or not np.isfinite(v).all():
            raise ValueError(f'position_axis must be [x, y, z], got {list(override)}')
        norm = float(np.linalg.norm(v))
        if norm > 0:
            return v / norm, 'parameter'
    if model.position_axis is not None:
        return np.asarray(model.position_axis, dtype=np.float64), 'model'
    return np.asarray(DEFAULT_POSITION_AXIS), 'default (the model file has none)'


@dataclass(frozen=True)
class Decision(Estimate):
    """One decision of the stopping rule: what the posterior said at the stop, after ``whisks`` whisks.

    The fields of :class:`~whisker_perception.tracking.Estimate` (for lepora2012 the class is the
    one the rule chose, with its shape and position); class fields are -1 and the rest NaN for a
    null decision.
    """

    is_null: bool
    whisks: int
    confidence: float = math.nan  # [1] calibrated probability that the decided shape is right


@dataclass(frozen=True)
class WhiskResult:
    """After one whisk: the posterior, the log-likelihoods integrated, and the decision if one was made."""

    posterior: np.ndarray
    log_likelihood: np.ndarray
    whisks: int
    decision: Decision | None


class OnlinePerception:
    """Integrates whisks into decisions with one method; see the module docstring."""

    # The running posterior of the current decision (set by reset: one of each method).
    filter: TrackingFilter | SequentialBayes

    def __init__(
        self,
        model: HistogramModel,
        rule: StoppingRule,
        *,
        method: str = 'tracking',
        motion_noise: float = DEFAULT_MOTION_NOISE,
        axis: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f'method must be one of {METHODS}, got {method!r}')
        if not (math.isfinite(motion_noise) and motion_noise >= 0):
            raise ValueError(f'motion_noise must be >= 0 m, got {motion_noise}')
        self.model = model
        self.rule = rule
        self.method = method
        self.motion_noise = float(motion_noise)
        self.axis, self.axis_source = position_axis(model, axis)
        self.step = position_step(model.classes, default=float(model.metadata.get('position_bin', 1.0)))
        self.likelihood = TemperedLikelihood(model) if method == 'tracking' else None
        self.confidence_map = ConfidenceMap.of_model(model) if method == 'tracking' else None
        self.last_head: np.ndarray | None = None
        self.reset()

    def reset(self) -> None:
        """A new decision from uniform priors (the head position is kept: it is still known)."""
        if self.method == 'tracking':
            self.filter = TrackingFilter(self.model.classes, motion_noise=self.motion_noise, step=self.step)
        else:
            self.filter = SequentialBayes(self.model.n_classes)

    def displacement(self, head_position: Sequence[float] | np.ndarray | None) -> float:
        """[m] Move along the position axis since the previous whisk (0 if either is unknown)."""
        if head_position is None:
            return 0.0
        here = np.asarray(head_position, dtype=np.float64)
        d = 0.0 if self.last_head is None else float((here - self.last_head) @ self.axis)
        self.last_head = here
        return d

    def whisk(self, samples: np.ndarray, head_position: Sequence[float] | np.ndarray | None = None) -> WhiskResult:
        """Integrate one whisk's samples ``(T, whiskers, 2)`` taken with the head at ``head_position``.

        ``head_position`` [m, world frame] is the head's position at the whisk (None: unknown;
        the tracking filter then assumes the head did not move).
        """
        d = self.displacement(head_position)
        if self.method == 'tracking':
            # The tracking method's likelihood and filter (__init__, reset).
            assert self.likelihood is not None and isinstance(self.filter, TrackingFilter)
            ll = self.likelihood.log_likelihood(samples)
            if self.filter.whisks:
                self.filter.predict(d)
        else:
            ll = self.model.log_likelihood(samples)
        post = self.filter.update(ll)
        whisks = self.filter.whisks
        watched = self.stopping_distribution(post)
        choice = self.rule.check(watched, whisks)
        crossed = bool(watched.max() > self.rule.threshold)
        decision = None if choice is None else self._decision(choice, post, whisks, crossed=crossed)
        if decision is not None:
            self.reset()
        return WhiskResult(posterior=post, log_likelihood=ll, whisks=whisks, decision=decision)

    def stopping_distribution(self, post: np.ndarray) -> np.ndarray:
        """What the stopping rule looks at: the shape marginal (tracking) or the class posterior."""
        if self.method == 'tracking':
            marginal: np.ndarray = post.reshape(self.model.classes.n_shapes, self.model.classes.n_positions).sum(axis=1)
            return marginal
        return post

    def _decision(self, choice: int, post: np.ndarray, whisks: int, *, crossed: bool) -> Decision:
        if choice == NULL_CLASS:
            nan = math.nan
            return Decision(
                is_null=True,
                class_index=-1,
                probability=nan,
                shape_index=-1,
                shape_probability=nan,
                position_index=-1,
                position_mean=nan,
                position_std=nan,
                whisks=whisks,
                confidence=nan,
            )
        est = estimate(post, self.model.classes, step=self.step)
        classes = self.model.classes
        if self.method == 'tracking':
            c, s, p = est.class_index, est.shape_index, est.position_index
            shape_p = est.shape_probability
        else:
            c = choice
            s, p = int(classes.shape_index[c]), int(classes.position_index[c])
            shape_p = float(post.reshape(classes.n_shapes, classes.n_positions)[s].sum())
        return Decision(
            is_null=False,
            class_index=int(c),
            probability=float(post[c]),
            shape_index=s,
            shape_probability=shape_p,
            position_index=p,
            position_mean=est.position_mean,
            position_std=est.position_std,
            whisks=whisks,
            confidence=self.confidence(shape_p, crossed=crossed),
        )

    def confidence(self, shape_probability: float, *, crossed: bool) -> float:
        """The decision's calibrated shape probability: the model's :class:`ConfidenceMap` at the
        rule's threshold for a free-response stop (``crossed``); else the shape marginal as it is."""
        if self.confidence_map is None or self.rule.paradigm != 'free_response' or not crossed:
            return float(shape_probability)
        return float(self.confidence_map(shape_probability, self.rule.threshold))


class PoseTrack:
    """Recent head positions by time, for the position at a whisk's mid-time.

    Linear interpolation between the poses around a time; before the first pose or after the
    latest one, the nearest pose (the stream at 100 Hz lags a whisk's mid-time by far less than
    a pose period moves the head noticeably).
    """

    def __init__(self) -> None:
        self.times: list[int] = []
        self.positions: list[np.ndarray] = []

    def append(self, t_ns: int, position: Sequence[float] | np.ndarray) -> None:
        p = np.asarray(position, dtype=np.float64)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ValueError(f'a head position is [x, y, z] and finite, got {position}')
        if self.times and t_ns < self.times[-1]:
            self.times.clear()  # time went back (a replay restarted): forget the old track
            self.positions.clear()
        self.times.append(int(t_ns))
        self.positions.append(p)

    def at(self, t_ns: int) -> np.ndarray | None:
        """Head position at ``t_ns`` (None before any pose)."""
        if not self.times:
            return None
        i = int(np.searchsorted(self.times, t_ns))
        if i == 0:
            return self.positions[0]
        if i == len(self.times):
            return self.positions[-1]
        t0, t1 = self.times[i - 1], self.times[i]
        w = (t_ns - t0) / (t1 - t0) if t1 > t0 else 1.0
        between: np.ndarray = (1.0 - w) * self.positions[i - 1] + w * self.positions[i]
        return between

    def drop_before(self, t_ns: int) -> None:
        """Forget poses older than ``t_ns`` but the last one before it (kept for interpolation)."""
        i = max(int(np.searchsorted(self.times, t_ns)) - 1, 0)
        del self.times[:i]
        del self.positions[:i]
