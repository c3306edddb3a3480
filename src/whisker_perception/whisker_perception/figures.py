"""The papers' figures as PNG files (matplotlib, Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from whisker_perception.classes import ClassTable

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def null_map_figure(grid: np.ndarray, classes: ClassTable, *, half_bin_mm: float, xlabel: str, title: str) -> Figure:
    """The figure of ``grid``, the null-decision rate of each class (shapes x head positions):
    black for a high rate, rows labelled by the shape's diameter, a colour bar.

    ``half_bin_mm`` [mm] widens the image half a position bin beyond the first and last class
    centres. The paper's Fig. 8, drawn here and in the experiment report, so both read alike.
    """
    fig, ax = plt.subplots(figsize=(7, 3))
    pos = np.asarray(classes.positions) * 1000
    im = ax.imshow(
        grid,
        cmap='gray_r',
        vmin=0,
        vmax=1,
        aspect='auto',
        origin='lower',
        extent=(pos[0] - half_bin_mm, pos[-1] + half_bin_mm, -0.5, classes.n_shapes - 0.5),
    )
    ax.set_yticks(range(classes.n_shapes), [f'{d * 1000:.0f}' for d in classes.shape_diameters])
    ax.set(xlabel=xlabel, ylabel='diameter (mm)', title=title)
    fig.colorbar(im, ax=ax, label='null rate')
    return fig


def lepora_figures(res: dict, classes: ClassTable, out: Path) -> list[Path]:
    """Figs. 4-8 of Lepora et al. 2012 from :func:`montecarlo.evaluate_suite` results."""
    files = []
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.5))
    for key, pts in res['interrogation'].items():
        n = [p['whisks'] for p in pts]
        axs[0].plot(n, [p['shape_error_mm'] for p in pts], 'o-', label=key.replace('_', ' '))
        axs[1].plot(n, [p['position_error_mm'] for p in pts], 'o-', label=key.replace('_', ' '))
    for ax, what in zip(axs, ('shape', 'position')):
        ax.set(xlabel='interrogation time (whisks)', ylabel=f'{what} error (mm)', title=f'interrogation: {what}')
        ax.legend()
    files.append(_save(fig, out / 'errors_vs_whisks.png'))

    colours = {'forced': 'k', 'unforced': 'r'}
    for xkey, xlabel, name in (
        ('threshold', 'probability threshold', 'errors_vs_threshold.png'),
        ('mean_reaction_whisks', 'mean reaction time (whisks)', 'errors_vs_reaction_time.png'),
    ):
        fig, axs = plt.subplots(1, 2, figsize=(9, 3.5))
        for key, pts in res['free_response'].items():
            x = [p[xkey] for p in pts]
            axs[0].plot(x, [p['shape_error_mm'] for p in pts], 'o-', color=colours[key], label=key)
            axs[1].plot(x, [p['position_error_mm'] for p in pts], 'o-', color=colours[key], label=key)
        for ax, what in zip(axs, ('shape', 'position')):
            ax.set(xlabel=xlabel, ylabel=f'{what} error (mm)', title=f'free response: {what}')
            ax.legend()
        files.append(_save(fig, out / name))

    fig, axs = plt.subplots(1, 2, figsize=(9, 3.5))
    for p in res['free_response']['unforced']:
        if round(p['threshold'], 2) in (0.3, 0.6):
            h = np.asarray(p['reaction_histogram'])
            axs[0].bar(np.arange(1, h.size + 1), h, alpha=0.5, label=f'p = {p["threshold"]:.1f}')
    axs[0].set(xlabel='reaction time (whisks)', ylabel='decisions', title='unforced reaction times')
    axs[0].legend()
    for key, pts in res['free_response'].items():
        axs[1].plot(
            [p['threshold'] for p in pts], [p['mean_reaction_whisks'] for p in pts], 'o-', color=colours[key], label=key
        )
    axs[1].set(xlabel='probability threshold', ylabel='mean reaction time (whisks)')
    axs[1].legend()
    files.append(_save(fig, out / 'reaction_times.png'))

    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    pts = res['free_response']['unforced']
    ax.plot([p['threshold'] for p in pts], [p['null_rate'] for p in pts], 'o-', color='r')
    ax.set(xlabel='probability threshold', ylabel='null decision rate', ylim=(0, 1), title='unforced')
    files.append(_save(fig, out / 'null_rate_vs_threshold.png'))

    if 'null_by_class' in res:
        rate = np.array([np.nan if r is None else r for r in res['null_by_class']['rate']], dtype=float)
        grid = rate.reshape(classes.n_shapes, classes.n_positions)
        fig = null_map_figure(
            grid,
            classes,
            half_bin_mm=2.5,
            xlabel='head position (mm)',
            title=f'null decisions, p = {res["null_by_class"]["threshold"]:.1f}',
        )
        files.append(_save(fig, out / 'null_by_position.png'))
    return files


def template_figures(
    speeds: np.ndarray,
    radii: np.ndarray,
    pred_speed: np.ndarray,
    pred_radius: np.ndarray,
    by_radius: list[dict],
    out: Path,
    *,
    name: str,
) -> list[Path]:
    """Fig. 5 (classified speed and radial distance over the input grid) and Fig. 4 (error by radius)."""
    files = []
    s_lv, s_i = np.unique(speeds, return_inverse=True)
    r_lv, r_i = np.unique(radii, return_inverse=True)
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, pred, label in zip(axs, (pred_speed * 1000, pred_radius * 1000), ('speed (mm/s)', 'radial distance (mm)')):
        grid = np.full((s_lv.size, r_lv.size), np.nan)
        grid[s_i, r_i] = pred
        im = ax.imshow(
            grid,
            aspect='auto',
            origin='lower',
            cmap='gray',
            extent=(r_lv[0] * 1000, r_lv[-1] * 1000, s_lv[0] * 1000, s_lv[-1] * 1000),
        )
        ax.set(xlabel='true radial distance (mm)', ylabel='true speed (mm/s)', title=f'classified {label}')
        fig.colorbar(im, ax=ax)
    files.append(_save(fig, out / f'template_map_{name}.png'))
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.5))
    r = [b['radial_distance'] * 1000 for b in by_radius]
    axs[0].plot(r, [b['speed_error'] * 1000 for b in by_radius], '.-')
    axs[0].set(xlabel='radial distance (mm)', ylabel='mean speed error (mm/s)')
    axs[1].plot(r, [b['radius_error'] * 1000 for b in by_radius], '.-')
    axs[1].set(xlabel='radial distance (mm)', ylabel='mean radial distance error (mm)')
    files.append(_save(fig, out / f'template_error_by_radius_{name}.png'))
    return files


def reliability_diagram(
    confidence: Sequence[float] | np.ndarray,
    correct: Sequence[bool] | np.ndarray,
    *,
    out: str | Path,
    bins: int = 10,
    title: str = '',
) -> dict:
    """Reliability diagram of decisions: PNG at ``out`` and its numbers (returned).

    ``confidence`` is the predicted probability of each chosen class, ``correct`` whether the
    choice was right. Top: observed accuracy against mean predicted probability per decile of
    probability (the diagonal is perfect calibration; empty bins are left out); bottom: how many
    decisions fall in each bin. The numbers are :func:`whisker_perception.calibration.reliability_table`
    plus ``png``, the file written.
    """
    from whisker_perception.calibration import reliability_table

    return reliability_diagram_from_table(reliability_table(confidence, correct, bins=bins), out=out, title=title)


def reliability_diagram_from_table(table: dict, *, out: str | Path, title: str = '') -> dict:
    """:func:`reliability_diagram` of a :func:`~whisker_perception.calibration.reliability_table`
    already computed; returns the table with ``png`` added."""
    table = dict(table)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    edges = np.asarray(table['edges'])
    centres = (edges[:-1] + edges[1:]) / 2
    filled = [i for i, c in enumerate(table['count']) if c]
    fig, (ax, axc) = plt.subplots(2, 1, figsize=(4.5, 5.5), gridspec_kw={'height_ratios': [3, 1]}, sharex=True)
    ax.plot([0, 1], [0, 1], '--', color='0.6', label='calibrated')
    ax.bar(
        centres[filled],
        [table['accuracy'][i] for i in filled],
        width=np.diff(edges)[filled],
        alpha=0.35,
        edgecolor='k',
        label='accuracy per bin',
    )
    ax.plot(
        [table['mean_confidence'][i] for i in filled],
        [table['accuracy'][i] for i in filled],
        'o-',
        color='C3',
        label='(mean probability, accuracy)',
    )
    ece = table['ece']
    numbers = f'ECE {ece:.3f}, n = {table["n"]}' if ece is not None else ''
    ax.set(
        xlim=(0, 1),
        ylim=(0, 1),
        ylabel='observed accuracy',
        title=(f'{title}\n{numbers}' if title else f'reliability, {numbers}').strip(),
    )
    ax.legend(loc='upper left', fontsize=8)
    axc.bar(centres, table['count'], width=np.diff(edges), edgecolor='k', color='0.7')
    axc.set(xlabel='predicted probability of the decision', ylabel='decisions')
    table['png'] = str(_save(fig, out))
    return table
