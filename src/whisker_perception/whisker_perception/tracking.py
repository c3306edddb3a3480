"""Position-tracking sequential Bayes filter over (shape, position) classes.

The paper's update (eqs. 1-2) assumes the class does not change while evidence accumulates:
stationary draws of one class. On a robot the head keeps moving: in a 10-whisk decision of the
lepora2012 sweep it crosses half a 5 mm position class, in the quick variant a whole 10 mm one,
and evidence from the whisks at one position is multiplied into the hypotheses of another. This
filter is a discrete Bayes (histogram) filter instead. Between whisks it *predicts*: the
posterior over positions is moved by the head's displacement along the position axis (known
from the arm's pose), for every shape alike, with a motion-noise kernel; then it *updates* with
the whisk's likelihoods as eq. 1 does. The shape is constant over a sweep, so the shape part
of the posterior accumulates evidence for as long as the head moves.

Prediction, per source position ``i`` and shift ``s = displacement / position_step`` bins:

* **fractional shift by linear interpolation**: the mass goes to ``i + floor(s)`` and
  ``i + floor(s) + 1`` in proportions ``1 - f`` and ``f`` (``f = s - floor(s)``), which keeps
  its mean exactly at ``i + s``; the split itself spreads it by a variance ``f (1 - f)``;
* **motion noise**: a Gaussian over positions of standard deviation ``motion_noise`` [m] per
  whisk (the arm's repeatability, errors in the assumed displacement). The interpolation's own
  spread counts towards it: the Gaussian applied after it has variance
  ``max(sigma^2 - f (1 - f), 0)`` (in bins), so the predicted spread is ``sigma`` whenever
  ``sigma^2 >= f (1 - f)`` and the interpolation's (at most a quarter of a bin squared) below;
* **ends of the position range**, ``boundary``: ``'clamp'`` (default) leaks mass moved beyond
  the first or last position class into that end class. The end class is the nearest
  hypothesis the model has for a head that has run past the trained range; dropping the mass
  instead (``'renormalise'``: cut, then rescale the rest to sum 1) would hand its probability to
  the classes the evidence has had least time to support. Either way no mass flows *in* from
  beyond an end: after a move the classes the head cannot have reached from inside the range
  are empty until evidence or noise fills them. (``'renormalise'`` falls back to the uniform
  posterior if a move carries all mass out.)

Shifts and noise are the same for every shape, so prediction is one ``(P, P)`` transfer
matrix applied to the ``(shapes, P)`` posterior. Everything is in probabilities for the
prediction (scaled by the maximum first, so nothing underflows that matters) and in logs for
the update. With ``motion_noise = 0`` and no displacement the filter is exactly the paper's
stationary update.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from whisker_perception import bayes
from whisker_perception.classes import ClassTable
from whisker_perception.likelihood import gaussian_taps

# [m] Default standard deviation of the head's position change per whisk, as the filter models
# it: about the repeatability of the arm (0.1 mm) plus slack for the head mounting and an
# imperfect position axis.
DEFAULT_MOTION_NOISE = 0.0005
BOUNDARIES = ('clamp', 'renormalise')


def position_step(classes: ClassTable, *, default: float | None = None) -> float:
    """[m] Spacing of the position classes (they must be evenly spaced); ``default`` for one class."""
    pos = np.asarray(classes.positions, dtype=np.float64)
    if pos.size < 2:
        if default is None or not default > 0:
            raise ValueError('a single position class has no spacing: give position_step')
        return float(default)
    d = np.diff(pos)
    if not (d > 0).all() or np.ptp(d) > 1e-9 * max(abs(d.mean()), 1e-12) + 1e-12:
        raise ValueError(f'position classes must be evenly spaced and increasing, got {classes.positions}')
    return float(d.mean())


def spread_taps(variance: float) -> np.ndarray:
    """Symmetric taps on offsets ``-h..h`` with sum 1 and exactly the given variance [bins^2].

    A Gaussian sampled on integers is too narrow below about 0.7 bins (at 0.2 bins its variance
    is 1e-4 of the intended); up to half a bin squared the three taps ``[v/2, 1 - v, v/2]`` carry
    the variance ``v`` exactly, above it the sampled Gaussian is within 0.3 %.
    """
    if not (math.isfinite(variance) and variance >= 0):
        raise ValueError(f'variance must be >= 0, got {variance}')
    if variance == 0:
        return np.ones(1)
    if variance <= 0.5:
        return np.array([variance / 2, 1.0 - variance, variance / 2])
    return gaussian_taps(math.sqrt(variance))


def transfer_matrices(
    shift_bins: np.ndarray | float, *, sigma_bins: float, n_positions: int, boundary: str = 'clamp'
) -> np.ndarray:
    """Transition matrices ``M[..., i, j]`` = P(position j after | position i before), ``(..., P, P)``.

    One matrix per shift (in position bins; any real number). Rows sum to 1 with ``'clamp'``,
    to at most 1 with ``'renormalise'`` (the mass carried beyond the ends is cut).
    """
    if boundary not in BOUNDARIES:
        raise ValueError(f'boundary must be one of {BOUNDARIES}, got {boundary!r}')
    if not (math.isfinite(sigma_bins) and sigma_bins >= 0):
        raise ValueError(f'motion noise must be >= 0 bins, got {sigma_bins}')
    shifts = np.asarray(shift_bins, dtype=np.float64)
    if not np.isfinite(shifts).all():
        raise ValueError('shifts must be finite')
    flat = shifts.reshape(-1)
    base = np.floor(flat)
    frac = flat - base
    # Gaussian after the interpolation: the interpolation's variance f (1 - f) counts towards sigma^2.
    extra = np.maximum(sigma_bins**2 - frac * (1.0 - frac), 0.0)
    h = max(1, math.ceil(4.0 * sigma_bins)) if sigma_bins > 0 else 0
    offsets = np.arange(-h, h + 2)  # relative to floor(s): the Gaussian's reach plus the interpolation's +1
    weights = np.zeros((flat.size, offsets.size))
    for m, (f, v) in enumerate(zip(frac, extra)):
        g = spread_taps(v)
        gh = g.size // 2
        lo = h - gh  # index in offsets of Gaussian tap -gh
        weights[m, lo : lo + g.size] += (1.0 - f) * g
        weights[m, lo + 1 : lo + 1 + g.size] += f * g
    P = int(n_positions)
    out = np.zeros((flat.size, P, P))
    n_idx = np.repeat(np.arange(flat.size)[:, None], P, axis=1)
    s_idx = np.repeat(np.arange(P)[None, :], flat.size, axis=0)
    for k, off in enumerate(offsets):
        tgt = s_idx + base[:, None].astype(np.int64) + off
        w = np.broadcast_to(weights[:, k : k + 1], tgt.shape)
        if boundary == 'clamp':
            np.add.at(out, (n_idx, s_idx, np.clip(tgt, 0, P - 1)), w)
        else:
            inside = (tgt >= 0) & (tgt < P)
            np.add.at(out, (n_idx[inside], s_idx[inside], tgt[inside]), w[inside])
    return out.reshape(shifts.shape + (P, P))


def predict(
    log_posterior: np.ndarray, transfer: np.ndarray, *, n_shapes: int, which: np.ndarray | None = None
) -> np.ndarray:
    """Move log posteriors ``(..., C)`` (classes shape-major) through transfer matrices ``(..., P, P)``.

    With ``which`` (one index per row of ``(S, C)`` posteriors), ``transfer`` holds the distinct
    matrices ``(U, P, P)`` and row ``i`` moves through ``transfer[which[i]]``: the rows sharing a
    matrix are moved in one product, and no ``(S, P, P)`` stack is built (the Monte Carlo's
    sequences share a few dozen shifts). Returns normalised log posteriors; a row whose mass all
    left the range becomes uniform.
    """
    lp = np.asarray(log_posterior, dtype=np.float64)
    P = transfer.shape[-1]
    m = np.max(lp, axis=-1, keepdims=True)
    p = np.exp(lp - m).reshape(lp.shape[:-1] + (n_shapes, P))
    if which is None:
        moved = (p @ transfer).reshape(lp.shape)
    else:
        moved = np.empty_like(p)
        order = np.argsort(which, kind='stable')
        starts = np.flatnonzero(np.r_[True, np.diff(which[order]) != 0])
        for rows in np.split(order, starts[1:]):
            moved[rows] = p[rows] @ transfer[which[rows[0]]]
        moved = moved.reshape(lp.shape)
    total = moved.sum(axis=-1, keepdims=True)
    lost = total[..., 0] <= 0
    if lost.any():
        moved[lost] = 1.0
        total[lost] = moved.shape[-1]
    with np.errstate(divide='ignore'):
        return np.log(moved / total)


@dataclass(frozen=True)
class Estimate:
    """What a posterior says: the decided class and the continuous position.

    ``shape_index`` is the MAP of the shape marginal (``shape_probability`` its mass) and
    ``position_index`` the most probable position given that shape, so ``class_index`` is
    their class (``probability`` its posterior). ``position_mean`` and ``position_std`` [m]
    are the mean and standard deviation of the position marginal (over every shape), each class
    standing for a uniform spread over its position bin (variance ``step^2 / 12`` added).
    """

    class_index: int
    probability: float
    shape_index: int
    shape_probability: float
    position_index: int
    position_mean: float
    position_std: float


def estimate(posterior: np.ndarray, classes: ClassTable, *, step: float | None = None) -> Estimate:
    """:class:`Estimate` of one posterior ``(C,)`` over ``classes``; ``step`` [m] as :func:`position_step`."""
    post = np.asarray(posterior, dtype=np.float64).reshape(classes.n_shapes, classes.n_positions)
    post = post / post.sum()
    step = position_step(classes, default=step)
    shape_p = post.sum(axis=1)
    s = int(np.argmax(shape_p))
    p = int(np.argmax(post[s]))
    pos_p = post.sum(axis=0)
    centres = np.asarray(classes.positions, dtype=np.float64)
    mean = float(pos_p @ centres)
    var = float(pos_p @ (centres - mean) ** 2) + step**2 / 12.0
    return Estimate(
        class_index=classes.index(s, p),
        probability=float(post[s, p]),
        shape_index=s,
        shape_probability=float(shape_p[s]),
        position_index=p,
        position_mean=mean,
        position_std=math.sqrt(max(var, 0.0)),
    )


class TrackingFilter:
    """The running posterior of one decision: uniform at the start; predict by the head's move, update.

    ``predict(displacement)`` [m along the position axis since the previous whisk] before each
    ``update(log_likelihood)`` but the first of a decision (a prediction before any update only
    moves a uniform posterior).
    """

    def __init__(
        self,
        classes: ClassTable,
        *,
        motion_noise: float = DEFAULT_MOTION_NOISE,
        boundary: str = 'clamp',
        step: float | None = None,
    ) -> None:
        if not (math.isfinite(motion_noise) and motion_noise >= 0):
            raise ValueError(f'motion_noise must be >= 0 m, got {motion_noise}')
        if boundary not in BOUNDARIES:
            raise ValueError(f'boundary must be one of {BOUNDARIES}, got {boundary!r}')
        self.classes = classes
        self.step = position_step(classes, default=step if step is not None else 1.0)
        self.motion_noise = float(motion_noise)
        self.boundary = boundary
        self.reset()

    @property
    def n_classes(self) -> int:
        return len(self.classes)

    def reset(self) -> None:
        self.log_posterior = bayes.uniform_log_prior(self.n_classes)
        self.whisks = 0

    def predict(self, displacement: float) -> np.ndarray:
        """Move the posterior by ``displacement`` [m] (positive: towards higher positions)."""
        if not math.isfinite(displacement):
            raise ValueError(f'displacement must be finite, got {displacement}')
        m = transfer_matrices(
            displacement / self.step,
            sigma_bins=self.motion_noise / self.step,
            n_positions=self.classes.n_positions,
            boundary=self.boundary,
        )
        self.log_posterior = predict(self.log_posterior, m, n_shapes=self.classes.n_shapes)
        return self.posterior

    def update(self, log_likelihood: np.ndarray) -> np.ndarray:
        """Integrate one whisk's log-likelihoods ``(C,)`` (eq. 1); return the posterior."""
        log_likelihood = np.asarray(log_likelihood, dtype=np.float64)
        if log_likelihood.shape != (self.n_classes,):
            raise ValueError(f'expected {self.n_classes} log-likelihoods, got shape {log_likelihood.shape}')
        self.log_posterior, _ = bayes.update(self.log_posterior, log_likelihood)
        self.whisks += 1
        return self.posterior

    @property
    def posterior(self) -> np.ndarray:
        return np.exp(self.log_posterior)

    def estimate(self) -> Estimate:
        return estimate(self.posterior, self.classes, step=self.step)


def filter_sequences(
    log_lik: np.ndarray,
    rows: np.ndarray,
    shifts: np.ndarray,
    *,
    n_shapes: int,
    sigma_bins: float,
    boundary: str = 'clamp',
) -> np.ndarray:
    """Run many sequences through the filter at once: log posteriors after each whisk ``(S, n, C)``.

    ``log_lik (N, C)`` per-whisk log-likelihoods (already tempered), ``rows (S, n)`` the whisks
    of each sequence, ``shifts (S, n)`` [bins] the move before each whisk (column 0 is ignored:
    every sequence starts from the uniform prior).
    """
    rows = np.asarray(rows, dtype=np.int64)
    shifts = np.asarray(shifts, dtype=np.float64)
    if rows.ndim != 2 or shifts.shape != rows.shape:
        raise ValueError(f'rows and shifts must be (sequences, whisks) alike, got {rows.shape} and {shifts.shape}')
    n_seq, n = rows.shape
    C = log_lik.shape[1]
    P = C // n_shapes
    out = np.empty((n_seq, n, C))
    lp = np.tile(bayes.uniform_log_prior(C), (n_seq, 1))
    for k in range(n):
        if k:
            uniq, inv = np.unique(np.round(shifts[:, k], 9), return_inverse=True)
            mats = transfer_matrices(uniq, sigma_bins=sigma_bins, n_positions=P, boundary=boundary)
            lp = predict(lp, mats, n_shapes=n_shapes, which=inv)
        lp, _ = bayes.update(lp, log_lik[rows[:, k]])
        out[:, k] = lp
    return out


def recorded_windows(
    sweep: Sequence[int] | np.ndarray,
    displacement: Sequence[float] | np.ndarray,
    *,
    length: int,
    stride: int,
    step: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Windows of ``length`` consecutive whisks of one sweep, as the online filter sees them.

    ``sweep (N,)`` labels each whisk's sweep (whisks of a sweep consecutive, in recorded order),
    ``displacement (N,)`` [m] its head position along the sweep. Windows start every ``stride``
    whisks of a sweep. Returns ``(rows (S, length), shifts (S, length) [bins])``.
    """
    sweep = np.asarray(sweep)
    disp = np.asarray(displacement, dtype=np.float64)
    if length < 1 or stride < 1:
        raise ValueError('length and stride must be >= 1')
    rows = []
    for s in np.unique(sweep):
        idx = np.flatnonzero(sweep == s)
        if idx.size and np.any(np.diff(idx) != 1):
            raise ValueError(f'whisks of sweep {s} are not consecutive')
        for start in range(0, idx.size - length + 1, stride):
            rows.append(idx[start : start + length])
    if not rows:
        raise ValueError(f'no sweep has {length} whisks')
    rows = np.array(rows)
    shifts = np.zeros(rows.shape)
    shifts[:, 1:] = np.diff(disp[rows], axis=1) / step
    return rows, shifts
