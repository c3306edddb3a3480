"""Sequential Bayesian update of Lepora et al. 2012 (eqs. 1-2), in log space.

``P(C_l|x_n) = P(x_n|C_l) P(C_l|x_{n-1}) / P(x_n|x_{n-1})`` with the marginal
``P(x_n|x_{n-1}) = sum_l P(x_n|C_l) P(C_l|x_{n-1})`` as normaliser, from uniform priors
``P(C_l) = 1/N``. The likelihoods are the exponentials of the mean log-likelihoods of eq. 5.
Everything stays in logs and the marginal is a log-sum-exp shifted by the maximum, so neither
tiny likelihoods nor long sequences underflow.
"""

from __future__ import annotations

import numpy as np


def logsumexp(a: np.ndarray, axis: int = -1) -> np.ndarray:
    """``log(sum(exp(a)))`` along ``axis``, stable for large negative or positive values."""
    a = np.asarray(a, dtype=np.float64)
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    out: np.ndarray = np.squeeze(m, axis=axis) + np.log(np.sum(np.exp(a - m), axis=axis))
    return out


def uniform_log_prior(n_classes: int) -> np.ndarray:
    """``log(1/N)`` for every class."""
    if n_classes < 1:
        raise ValueError(f'need at least one class, got {n_classes}')
    return np.full(n_classes, -np.log(n_classes))


def update(log_prior: np.ndarray, log_likelihood: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One step of eqs. 1-2 along the last axis: return ``(log_posterior, log_marginal)``.

    Works on one posterior ``(C,)`` or a batch ``(S, C)``.
    """
    joint = np.asarray(log_prior, dtype=np.float64) + np.asarray(log_likelihood, dtype=np.float64)
    log_marginal = logsumexp(joint, axis=-1)
    return joint - log_marginal[..., None], log_marginal


class SequentialBayes:
    """The running posterior of one decision: uniform at the start, updated per whisk."""

    def __init__(self, n_classes: int) -> None:
        self.n_classes = n_classes
        self.reset()

    def reset(self) -> None:
        self.log_posterior = uniform_log_prior(self.n_classes)
        self.whisks = 0

    def update(self, log_likelihood: np.ndarray) -> np.ndarray:
        """Integrate one whisk's log-likelihoods ``(C,)``; return the posterior probabilities."""
        log_likelihood = np.asarray(log_likelihood, dtype=np.float64)
        if log_likelihood.shape != (self.n_classes,):
            raise ValueError(f'expected {self.n_classes} log-likelihoods, got shape {log_likelihood.shape}')
        self.log_posterior, _ = update(self.log_posterior, log_likelihood)
        self.whisks += 1
        return self.posterior

    @property
    def posterior(self) -> np.ndarray:
        probability: np.ndarray = np.exp(self.log_posterior)
        return probability
