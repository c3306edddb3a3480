"""Per-whisk likelihoods that carry over to other sessions: smoothed histograms, tempered.

The paper's histograms (:mod:`whisker_perception.histogram_model`) are 1 mV fine. Trained in
one session they fingerprint it: a Hall offset that drifts by a few mV between sessions moves
every test value onto bins that were rare in training, and the class that wins is the one whose
training histogram happens to cover the drifted values, not the true one. Two changes make the
likelihood one of the robot rather than of one session:

* **Kernel smoothing.** Each class histogram is convolved with a Gaussian kernel over bins of
  standard deviation ``bandwidth`` [V] (a kernel density estimate on the bin grid). Mass the
  kernel carries beyond the training range goes to the channel's below- and above-range bins,
  which stand for exactly those values, so every distribution still sums to 1. The bandwidth
  is chosen across sessions (:mod:`whisker_perception.calibration`).
* **Tempering.** The per-whisk log-likelihood is ``temperature * sum_i,k log P_k(y(i)|C)``. The
  full sum treats the ``T x K`` samples of a whisk as independent, which they are not (one
  contact bends a whisker for hundreds of samples), and is far over-confident; the paper's
  mean (eq. 5, a factor ``1 / (T K)``) is far under-confident once evidence is integrated over
  whisks. The temperature in between is the one whose posteriors are calibrated on sessions
  the model was not trained on. A model without a temperature is scored with the mean (eq. 5).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from whisker_perception.histogram_model import HistogramModel

# [V] Kernel bandwidth when a model is trained from one session only (no second session to
# choose it on): 2 mV, the session-to-session Hall offset drift of the simulated robot
# (whisker_sim config/variability.yaml) and a few times the sensor's white noise.
DEFAULT_BANDWIDTH = 0.002
# Kernel taps reach this many standard deviations either side (the rest is < 1e-4 of the mass).
KERNEL_REACH = 4.0


def gaussian_taps(sigma_bins: float) -> np.ndarray:
    """Normalised Gaussian weights on integer offsets ``-h..h``, ``h = ceil(4 sigma)``; ``[1]`` for 0."""
    if not (math.isfinite(sigma_bins) and sigma_bins >= 0):
        raise ValueError(f'kernel standard deviation must be >= 0 bins, got {sigma_bins}')
    if sigma_bins == 0:
        return np.ones(1)
    h = max(1, math.ceil(KERNEL_REACH * sigma_bins))
    t = np.arange(-h, h + 1, dtype=np.float64)
    w = np.exp(-0.5 * (t / sigma_bins) ** 2)
    taps: np.ndarray = w / w.sum()
    return taps


def smooth_histograms(prob: np.ndarray, *, bandwidth_bins: float) -> np.ndarray:
    """Convolve each distribution of ``prob (..., n_bins + 2)`` over its in-range bins.

    Bin 0 and the last bin are the below- and above-range bins of
    :class:`~whisker_perception.histogram_model.HistogramModel`: they keep their own mass and
    collect what the kernel moves below or above the range. Sums along the last axis are kept.
    """
    prob = np.asarray(prob, dtype=np.float64)
    taps = gaussian_taps(bandwidth_bins)
    if taps.size == 1:
        return prob.copy()
    h = taps.size // 2
    inner = prob[..., 1:-1]
    n = inner.shape[-1]
    spread = np.zeros(prob.shape[:-1] + (n + 2 * h,))
    for j, w in enumerate(taps):  # tap j moves mass by j - h bins
        spread[..., j : j + n] += w * inner
    out = np.empty_like(prob)
    out[..., 1:-1] = spread[..., h : h + n]
    out[..., 0] = prob[..., 0] + spread[..., :h].sum(axis=-1)
    out[..., -1] = prob[..., -1] + spread[..., h + n :].sum(axis=-1)
    return out


class TemperedLikelihood:
    """Scores whisks with a model's smoothed histograms and temperature (the tracking method).

    ``bandwidth`` [V] and ``temperature`` default to the model's own (its file's); pass them to
    try others (cross-validation does). ``temperature=None`` scores with the mean over samples
    and channels, as eq. 5 does.
    """

    def __init__(
        self,
        model: HistogramModel,
        *,
        bandwidth: float | None = None,
        temperature: float | None | Literal['model'] = 'model',
    ) -> None:
        self.model = model
        self.bandwidth = float(model.bandwidth if bandwidth is None else bandwidth)
        if not (math.isfinite(self.bandwidth) and self.bandwidth >= 0):
            raise ValueError(f'bandwidth must be >= 0 V, got {self.bandwidth}')
        temp = model.temperature if isinstance(temperature, str) and temperature == 'model' else temperature
        if temp is not None and not (math.isfinite(temp) and temp > 0):
            raise ValueError(f'temperature must be > 0 (or None), got {temp}')
        self.temperature: float | None = None if temp is None else float(temp)
        smoothed = smooth_histograms(model.prob, bandwidth_bins=self.bandwidth / model.bin_width)
        # One row per flat bin, the classes along it: a whisk's few hundred distinct bins are
        # gathered as contiguous rows (half the cost of gathering columns of a class-major table).
        self.log_table_by_bin = np.ascontiguousarray(np.log(smoothed).reshape(model.n_classes, -1).T)

    @property
    def n_classes(self) -> int:
        return self.model.n_classes

    def summed_from_counts(self, uniq: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """Untempered ``sum_i,k log P~_k(y(i)|C)`` of a whisk given as bin counts, ``(C,)``."""
        summed: np.ndarray = counts @ self.log_table_by_bin[uniq]
        return summed

    def summed(self, samples: np.ndarray) -> np.ndarray:
        """Untempered summed log-likelihood of one whisk's samples ``(T, whiskers, 2)``, ``(C,)``."""
        return self.summed_from_counts(*self.model.bin_counts(samples))

    def factor(self, n_values: float) -> float:
        """The factor on the summed log-likelihood of a whisk of ``n_values`` samples x channels."""
        return 1.0 / n_values if self.temperature is None else self.temperature

    def log_likelihood(self, samples: np.ndarray) -> np.ndarray:
        """The tempered per-whisk log-likelihood of every class, ``(C,)``."""
        uniq, counts = self.model.bin_counts(samples)
        tempered: np.ndarray = self.factor(counts.sum()) * self.summed_from_counts(uniq, counts)
        return tempered
