"""Synthetic recordings with known class structure, for tests, benchmarks and demos.

A G1-like sweep: the head moves ``step`` per whisk over one object while whisking; whisker ``w``
touches the object while the head is near that whisker's contact position, with a contact
amplitude that grows with the object's diameter. Within a whisk the deflection follows
``amplitude * sin^2(pi * phase)`` plus Gaussian noise, quantised at 1 mV like the simulator's
ADC. Separation between classes is set by ``gain`` against ``noise``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from whisker_perception import bagio

NS = 1_000_000_000


def contact_amplitude(
    diameter: float, displacement: np.ndarray | float, whisker: int, *, n_whiskers: int, span: float, gain: float
) -> np.ndarray | float:
    """[V] Peak deflection of ``whisker`` at head ``displacement`` over an object of ``diameter``."""
    centre = span * (whisker + 0.5) / n_whiskers
    width = span / n_whiskers
    amplitude: np.ndarray | float = gain * np.exp(-(((displacement - centre) / width) ** 2)) * (diameter / 0.05)
    return amplitude


def sweep_records(
    *,
    diameter: float,
    object_name: str,
    object_index: int = 0,
    n_whisks: int = 80,
    whisk_period: float = 0.1,
    sample_period: float = 0.001,
    step: float = 0.00025,
    whisker_names: Sequence[str] = ('r0w0', 'r0w1', 'r0w2', 'r0w3'),
    gain: float = 0.05,
    noise: float = 0.003,
    offset: float = 2.5,
    samples_per_message: int = 20,
    seed: int = 0,
    t0: float = 1.0,
) -> list[tuple[str, int, object]]:
    """Bag records ``(topic, t_ns, msg)`` of one sweep: deflection, whisk cycles, ground truth.

    The sweep spans ``n_whisks * step``; every whisk is exactly ``whisk_period`` long and
    contains ``whisk_period / sample_period`` samples. Deflection messages carry
    ``samples_per_message`` samples; a ground-truth message accompanies each.
    """
    rng = np.random.default_rng(seed)
    n_w = len(whisker_names)
    per_whisk = round(whisk_period / sample_period)
    total = n_whisks * per_whisk
    period_ns = round(sample_period * NS)
    t0_ns = round(t0 * NS)
    k = np.arange(total)
    whisk = k // per_whisk
    phase = (k % per_whisk) / per_whisk
    disp_whisk = whisk * step
    span = n_whisks * step
    amp = np.stack(
        [contact_amplitude(diameter, disp_whisk, w, n_whiskers=n_w, span=span, gain=gain) for w in range(n_w)], axis=1
    )
    shape = np.sin(np.pi * phase)[:, None] ** 2
    values = np.empty((total, n_w, 2))
    values[:, :, 0] = offset + amp * shape + rng.normal(0.0, noise, (total, n_w))
    values[:, :, 1] = offset + 0.3 * amp * shape + rng.normal(0.0, noise, (total, n_w))
    values = np.round(values / 0.001) * 0.001
    times = t0_ns + k * period_ns
    records: list[tuple[str, int, object]] = []
    for first in range(0, total, samples_per_message):
        chunk = slice(first, min(first + samples_per_message, total))
        t = int(times[first])
        head = (float(k[first] * sample_period / whisk_period * step), 0.0, 0.1)
        records.append(
            (
                bagio.GROUND_TRUTH,
                t,
                bagio.truth_msg(
                    t,
                    rig='g1',
                    object_name=object_name,
                    object_index=object_index,
                    object_diameter=diameter,
                    head_in_object=head,
                    whisker_names=whisker_names,
                ),
            )
        )
        msg = bagio.deflection_msg(t, whisker_names, sample_period, values[chunk], first)
        records.append((bagio.DEFLECTION, t, msg))
    for i in range(n_whisks):
        start = t0_ns + i * per_whisk * period_ns
        end = start + per_whisk * period_ns
        records.append((bagio.CYCLE, start, bagio.cycle_msg(start, 0, i, start, end, frequency=1 / whisk_period)))
        records.append((bagio.CYCLE, end, bagio.cycle_msg(end, 2, i, start, end, frequency=1 / whisk_period)))
    records.sort(key=lambda r: r[1])
    return records


def write_sweep_bag(path: str | Path, *, shapes: Sequence[tuple[str, float]], seed: int = 0, **kwargs: Any) -> Path:
    """One bag holding a sweep over each ``(object_name, diameter)`` in turn, back to back."""
    records: list[tuple[str, int, object]] = []
    t0 = 1.0
    for i, (name, diameter) in enumerate(shapes):
        recs = sweep_records(diameter=diameter, object_name=name, object_index=i, seed=seed + i, t0=t0, **kwargs)
        records += recs
        t0 = recs[-1][1] / NS + 1.0
    return bagio.write_bag(path, records)


def loglik_classes(
    n_classes: int, whisks_per_class: int, *, separation: float, rng: np.random.Generator, dims: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """A per-whisk log-likelihood matrix of Gaussian classes with known separation.

    Class means lie on a line ``separation`` standard deviations apart (in each of ``dims``
    dimensions), so neighbouring classes are confused more than distant ones. Returns
    ``(L (n_classes * whisks_per_class, n_classes), true_class)``; ``L`` is the exact mean
    Gaussian log-density per dimension.
    """
    means = np.arange(n_classes)[:, None] * separation * np.ones(dims)
    truth = np.repeat(np.arange(n_classes), whisks_per_class)
    x = means[truth] + rng.normal(size=(truth.size, dims))
    d2 = ((x[:, None, :] - means[None, :, :]) ** 2).mean(axis=2)
    return -0.5 * d2 - 0.5 * np.log(2 * np.pi), truth


def contact_features(
    diameter: np.ndarray | float, displacement: np.ndarray | float, *, n_whiskers: int, span: float, gain: float = 0.05
) -> np.ndarray:
    """[V] Peak deflection of every whisker, ``(..., n_whiskers)``, of :func:`contact_amplitude` (vectorised)."""
    d = np.asarray(diameter, dtype=np.float64)[..., None]
    x = np.asarray(displacement, dtype=np.float64)[..., None]
    centre = span * (np.arange(n_whiskers) + 0.5) / n_whiskers
    return gain * np.exp(-(((x - centre) / (span / n_whiskers)) ** 2)) * (d / 0.05)


def moving_sequences(
    *,
    diameters: Sequence[float],
    n_positions: int,
    position_step: float,
    n_sequences: int,
    n_whisks: int,
    speed: float,
    noise: float,
    rng: np.random.Generator,
    n_whiskers: int = 8,
    gain: float = 0.05,
) -> dict:
    """Whisk sequences of a head moving ``speed`` [m per whisk] over the classes' position range.

    Each whisk observes the peak deflection of ``n_whiskers`` whiskers
    (:func:`contact_features` at its true continuous position, plus Gaussian ``noise`` [V]);
    each class scores it with the Gaussian log-density around the features at the class centre
    (summed over whiskers): exact for a whisk at a class centre, a mismatch elsewhere, as a
    histogram is for positions within its class. A sequence has one random shape and starts at
    a uniform position from which its ``n_whisks`` whisks stay within the range.

    Returns ``loglik (S * n, C)``, ``rows (S, n)``, ``shifts (S, n)`` [bins] (the known moves),
    ``shape (S,)``, ``position (S, n)`` [m] and ``true_class (S, n)``.
    """
    diam = np.asarray(diameters, dtype=np.float64)
    span = n_positions * position_step
    travel = speed * (n_whisks - 1)
    if travel >= span:
        raise ValueError(f'{n_whisks} whisks at {speed} m each leave the {span} m range')
    centres = (np.arange(n_positions) + 0.5) * position_step
    means = contact_features(
        np.repeat(diam, n_positions), np.tile(centres, diam.size), n_whiskers=n_whiskers, span=span, gain=gain
    )
    shape = rng.integers(0, diam.size, n_sequences)
    x0 = rng.uniform(0.0, span - travel, n_sequences)
    pos = x0[:, None] + speed * np.arange(n_whisks)
    obs = contact_features(diam[shape][:, None], pos, n_whiskers=n_whiskers, span=span, gain=gain)
    obs = obs + rng.normal(0.0, noise, obs.shape)
    ll = -0.5 * (((obs[:, :, None, :] - means[None, None]) / noise) ** 2).sum(axis=-1)
    group = np.clip(np.floor(pos / position_step).astype(np.int64), 0, n_positions - 1)
    return {
        'loglik': ll.reshape(-1, means.shape[0]),
        'rows': np.arange(n_sequences * n_whisks).reshape(n_sequences, n_whisks),
        'shifts': np.full((n_sequences, n_whisks), speed / position_step),
        'shape': shape,
        'position': pos,
        'true_class': shape[:, None] * n_positions + group,
    }
