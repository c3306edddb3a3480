"""The calibrated confidence of a decision: a model's map from the decided shape's posterior.

:class:`ConfidenceMap` is what a model file stores in ``metadata.calibration.confidence`` and what
the decision node, the offline stream and the protocols apply to a decision; it is fitted by
:func:`whisker_perception.calibration.fit_confidence_map`. The module stands below the model
(:mod:`whisker_perception.histogram_model` checks a file's map when it loads it) and below the
calibration that fits it.
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from numbers import Integral, Real
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from whisker_perception.histogram_model import HistogramModel

# Thresholds at which the decided shape's confidence map is fitted (ConfidenceMap), the whisks
# per window of those decisions (their deadline) and the fewest decisions a fit needs.
CONFIDENCE_THRESHOLDS = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
CONFIDENCE_HORIZON = 20
CONFIDENCE_MIN_DECISIONS = 50
# What a model file's confidence map (metadata.calibration.confidence) must be: ConfidenceMap.to_dict().
CONFIDENCE_MAP_FORM = (
    "a mapping of 'thresholds' (increasing), 'intercept' and 'slope' (lists of numbers) and 'decisions' "
    "(a list of integers), all of one length of at least 1, and 'horizon' (an integer)"
)


def _logit(p: np.ndarray | float) -> np.ndarray:
    q = np.clip(np.asarray(p, dtype=np.float64), 1e-12, 1.0 - 1e-12)
    logit: np.ndarray = np.log(q) - np.log1p(-q)
    return logit


def fit_platt(probability: np.ndarray, correct: np.ndarray) -> tuple[float, float]:
    """``(intercept, slope)`` of ``P(correct) = sigmoid(intercept + slope logit(probability))``.

    Maximum likelihood by Newton's method (a 1e-6 ridge keeps it defined when the decisions
    separate). A negative slope (confidence that says nothing) is refitted as 0: the map is
    then the decisions' accuracy, whatever their probability.
    """
    x = _logit(probability)
    y = np.asarray(correct, dtype=np.float64)
    if x.size == 0 or x.shape != y.shape:
        raise ValueError('probability and correct must be non-empty and alike')
    X = np.stack([np.ones_like(x), x], axis=1)

    def loss(w: np.ndarray) -> float:  # negative log-likelihood (+ ridge)
        z = X @ w
        return float(np.sum(np.logaddexp(0.0, z) - y * z) + 0.5e-6 * w @ w)

    w = np.array([0.0, 1.0])
    f = loss(w)
    for _ in range(100):
        q = 0.5 * (1.0 + np.tanh(0.5 * (X @ w)))  # the sigmoid without overflow
        grad = X.T @ (q - y) + 1e-6 * w
        hess = (X * (q * (1.0 - q))[:, None]).T @ X + 1e-6 * np.eye(2)
        step = np.linalg.solve(hess, grad)
        t = 1.0
        while loss(w - t * step) > f and t > 1e-6:  # damped: Newton's full step can overshoot
            t /= 2
        w, f_old = w - t * step, f
        f = loss(w)
        if np.abs(t * step).max() < 1e-10 or f_old - f < 1e-12 * max(abs(f), 1.0):
            break
    if w[1] < 0:
        acc = float(np.clip(y.mean(), 1e-6, 1.0 - 1e-6))
        return math.log(acc / (1.0 - acc)), 0.0
    return float(w[0]), float(w[1])


def _is_number(value: object, kind: type) -> bool:
    """Whether a value read from a file is a ``kind`` of number (``numbers.Real``, ``numbers.Integral``), not a bool."""
    return isinstance(value, kind) and not isinstance(value, bool)


@dataclass(frozen=True)
class ConfidenceMap:
    """The decided shape's calibrated probability, from the shape marginal at a free-response stop.

    A single temperature calibrates the posterior over a decision's whole window (log loss), not
    its value at the whisk where it first crosses a threshold: a stop selects posteriors that
    have just risen past it, and at a threshold of 0.5 the shape so decided is right more often
    than the posterior says. This map is fitted, like the temperature, on held-out sessions:
    per threshold of :data:`CONFIDENCE_THRESHOLDS`, the held-out windows of ``horizon`` whisks
    are stopped by the rule (unforced, deadline ``horizon``) and a Platt map (:func:`fit_platt`)
    of the decided shape's posterior against whether it was right is fitted. Between thresholds
    intercept and slope are interpolated linearly, beyond the ends the nearest fit holds; a
    threshold with fewer than :data:`CONFIDENCE_MIN_DECISIONS` decisions keeps the identity.
    """

    thresholds: tuple[float, ...]
    intercept: tuple[float, ...]
    slope: tuple[float, ...]
    decisions: tuple[int, ...]
    horizon: int

    def __call__(self, probability: np.ndarray | float, threshold: float) -> np.ndarray:
        """The calibrated probability of decisions made at ``threshold`` with shape posterior ``probability``."""
        a = np.interp(threshold, self.thresholds, self.intercept)
        b = np.interp(threshold, self.thresholds, self.slope)
        calibrated: np.ndarray = 0.5 * (1.0 + np.tanh(0.5 * (a + b * _logit(probability))))
        return calibrated

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Any) -> ConfidenceMap:
        """The map :meth:`to_dict` wrote, as a model file stores it (``metadata.calibration.confidence``).

        It is read from a file, so anything else raises ValueError: one line naming
        ``metadata.calibration.confidence``, what is wrong and what is allowed
        (:data:`CONFIDENCE_MAP_FORM`), not a KeyError or TypeError from inside the conversion.
        """

        def malformed(problem: str) -> ValueError:
            return ValueError(f'metadata.calibration.confidence {problem}; it must be {CONFIDENCE_MAP_FORM}')

        if not isinstance(d, Mapping):
            raise malformed(f'is {reprlib.repr(d)}')
        lists = {'thresholds': Real, 'intercept': Real, 'slope': Real, 'decisions': Integral}
        missing = [k for k in (*lists, 'horizon') if k not in d]
        if missing:
            raise malformed(f'lacks {", ".join(missing)}')
        for key, kind in lists.items():
            values = d[key]
            if not isinstance(values, list | tuple) or not all(_is_number(v, kind) for v in values):
                raise malformed(f'has {key} {reprlib.repr(values)}')
        lengths = [len(d[k]) for k in lists]
        if len(set(lengths)) != 1 or lengths[0] == 0:
            raise malformed(f'has lists of lengths {lengths} ({", ".join(lists)})')
        if any(b <= a for a, b in zip(d['thresholds'], d['thresholds'][1:])):
            raise malformed(f'has thresholds {reprlib.repr(d["thresholds"])}, not increasing')
        if not _is_number(d['horizon'], Integral):
            raise malformed(f'has horizon {reprlib.repr(d["horizon"])}')
        return cls(
            thresholds=tuple(float(v) for v in d['thresholds']),
            intercept=tuple(float(v) for v in d['intercept']),
            slope=tuple(float(v) for v in d['slope']),
            decisions=tuple(int(v) for v in d['decisions']),
            horizon=int(d['horizon']),
        )

    @classmethod
    def of_model(cls, model: HistogramModel) -> ConfidenceMap | None:
        """The model's map (``metadata['calibration']['confidence']``); None for a model without one.

        ValueError, one line, for a malformed one (:meth:`from_dict`); :meth:`HistogramModel.load`
        says so as the model file's error.
        """
        calibration = model.metadata.get('calibration') or {}
        if not isinstance(calibration, Mapping):
            raise ValueError(f'metadata.calibration is {reprlib.repr(calibration)}; it must be a mapping')
        d = calibration.get('confidence')
        return None if d is None else cls.from_dict(d)
