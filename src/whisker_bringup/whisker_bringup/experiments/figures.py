"""Figures of the experiment reports that the perception library does not draw (matplotlib, Agg).

* :func:`rig_picture`: the simulated G1 rig drawn from the model's own geometry
  (``whisker_polylines()``, ``contact_points()``, ``scene_markers()`` and the head cone of
  robot.yaml): side view of the head over the object at the start, middle and end of the
  sweep with the whiskers protracted against the surface, whiskers in contact in orange;
* :func:`sweep_deflections`: the paper's Fig. 2, raw deflections of every whisker over one
  recorded sweep, ticks every 20 whisks, and four single whisks;
* :func:`example_posteriors`: the paper's Fig. 3, posteriors of every class over the whisks of
  a clear and of an ambiguous test class;
* :func:`stage_rig_picture`: the stage rig (whisker and pole) at a trial's peak deflection.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon, Rectangle, Wedge  # noqa: E402

if TYPE_CHECKING:
    from whisker_sim.config import HeadConfig, RobotConfig

WHISKER_COLOURS = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red')


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig2_object(config: dict[str, Any]) -> str:
    """The object of the paper's Fig. 2 (50 mm) if the experiment has it, else its middle object."""
    objects = config['objects']
    return 'hemicylinder_50' if 'hemicylinder_50' in objects else objects[len(objects) // 2]


def _side_outline(pos: np.ndarray, size: np.ndarray, colour: str) -> Rectangle:
    """The x-z side view of a shape centred at ``pos`` with full extents ``size`` [m]: its bounding
    rectangle, under the head and the whiskers (a box, and a cylinder not seen end-on)."""
    return Rectangle((pos[0] - size[0] / 2, pos[2] - size[2] / 2), size[0], size[2], color=colour, zorder=1)


def _draw_scene_side(ax: Any, markers: list[dict], head_cfg: HeadConfig, head_pos: np.ndarray) -> None:
    """Objects (x-z side view) from scene markers, the head as its truncated cone."""
    for m in markers:
        if m['name'] == 'head':
            continue
        pos, size = np.asarray(m['position']), np.asarray(m['size'])
        if m['shape'] == 'box':
            ax.add_patch(_side_outline(pos, size, 'lightsteelblue'))
        elif m['shape'] == 'cylinder':
            w, x, y, z = np.asarray(m['orientation'], dtype=float)
            # Cylinder axis (local z) in world coordinates, from the (w, x, y, z) quaternion.
            axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
            if abs(axis[1]) > 0.9:  # axis along y: seen end-on, a disc (the hemi-cylinder's upper half)
                ax.add_patch(Wedge((pos[0], pos[2]), size[0] / 2, 0, 180, color='steelblue', zorder=1))
            else:
                ax.add_patch(_side_outline(pos, size, 'steelblue'))
    rb, rt, h = head_cfg.bottom_radius, head_cfg.top_radius, head_cfg.height
    hx, hz = head_pos[0], head_pos[2]
    ax.add_patch(
        Polygon(
            [[hx - rb, hz], [hx + rb, hz], [hx + rt, hz + h], [hx - rt, hz + h]],
            closed=True,
            color='gold',
            zorder=2,
        )
    )


def rig_picture(
    sim: Any, *, start: np.ndarray, end: np.ndarray, whisk: Any, head: HeadConfig, path: Path, settle_s: float = 0.4
) -> Path:
    """Side views of the simulated G1 rig ``sim`` at the sweep's ``start``, middle and ``end``
    [m, world frame], whiskers retracted and protracted to ``whisk``'s angles (WhiskParameters);
    ``head`` is robot.yaml's ``g1_rig.head`` (the outline drawn). The experiment builds the scene
    (:func:`whisker_bringup.experiments.lepora2012.fig2_rig`)."""
    obj = sim.object_name
    params = whisk
    n_settle = int(round(settle_s / sim.sample_period))
    fig, axs = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
    for ax, frac, label in zip(axs, (0.0, 0.5, 1.0), ('start', 'middle', 'end')):
        sim.reset()
        target = start + frac * (end - start)
        sim.set_arm_target(target, 0.25)
        sim.step_samples(n_settle, whisk_angles=np.full(n_settle, params.retracted_angle))
        rest = [p.copy() for p in sim.whisker_polylines()]
        sim.step_samples(n_settle, whisk_angles=np.full(n_settle, params.protracted_angle))
        lines, touching = sim.whisker_polylines(), sim.in_contact()
        contacts = sim.contact_points()
        _draw_scene_side(ax, sim.scene_markers(), head, sim.head_position)
        for k, (r, line, t) in enumerate(zip(rest, lines, touching)):
            ax.plot(r[:, 0] * 1, r[:, 2], color='0.75', lw=1, zorder=3)
            ax.plot(
                line[:, 0],
                line[:, 2],
                color='tab:orange' if t else 'k',
                lw=1.6,
                zorder=4,
                label=f'{sim.whisker_names[k]}' if frac == 0.0 else None,
            )
        if len(contacts):
            ax.plot(contacts[:, 0], contacts[:, 2], 'r.', ms=7, zorder=5)
        disp = np.linalg.norm(target - start) * 1000
        ax.set(
            title=f'{label} of sweep ({disp:.0f} mm): {int(np.sum(touching))} whisker(s) touching',
            xlabel='x (m)',
            aspect='equal',
        )
    axs[0].set_ylabel('z (m)')
    for ax in axs:
        ax.set_xlim(-0.25, 0.12)
        ax.set_ylim(0.0, 0.30)
    fig.suptitle(
        f'Simulated G1 rig over {obj}: whiskers retracted (grey) and protracted (black; orange: '
        f'in contact; red dots: contact points)',
        fontsize=10,
    )
    return _save(fig, path)


def sweep_deflections(bag: Path, path: Path, *, examples: int = 4) -> Path:
    """The paper's Fig. 2: Hall x of every whisker over a sweep, ticks every 20 whisks, example whisks."""
    from whisker_perception.bagio import CYCLE, DEFLECTION, read_bag

    data = read_bag(bag, topics=(DEFLECTION, CYCLE))
    t0 = data.cycles[0].start_ns
    t = (data.times_ns - t0) / 1e9
    rest = np.median(data.values[: max(1, data.values.shape[0] // 50)], axis=0)  # resting output
    v = (data.values[:, :, 0] - rest[:, 0]) * 1000.0  # mV
    fig = plt.figure(figsize=(12, 6))
    top = fig.add_subplot(2, 1, 1)
    for w, name in enumerate(data.whisker_names):
        top.plot(t, v[:, w], lw=0.4, color=WHISKER_COLOURS[w % 4], label=name)
    n_cycles = len(data.cycles)
    ticks = [(c.start_ns - t0) / 1e9 for c in data.cycles[::20]]
    top.set_xticks(ticks, minor=True)
    top.tick_params(axis='x', which='minor', length=6, color='k')
    top.set(
        xlabel='time (s)',
        ylabel='Hall x deflection (mV)',
        title=f'{bag.name}: {n_cycles} whisks (minor ticks every 20 whisks)',
    )
    top.legend(loc='upper right', fontsize=8, ncol=4)
    picks = np.linspace(0.05, 0.95, examples) * n_cycles
    for k, i in enumerate(picks.astype(int)):
        ax = fig.add_subplot(2, examples, examples + k + 1)
        c = data.cycles[i]
        sel = (data.times_ns >= c.start_ns) & (data.times_ns < c.end_ns)
        tt = (data.times_ns[sel] - c.start_ns) / 1e6
        for w in range(v.shape[1]):
            ax.plot(tt, v[sel, w], color=WHISKER_COLOURS[w % 4], lw=0.8)
        ax.set(title=f'whisk {i}', xlabel='time in whisk (ms)')
        if k == 0:
            ax.set_ylabel('mV')
    return _save(fig, path)


def _posterior_track(log_lik: np.ndarray) -> np.ndarray:
    from whisker_perception import bayes

    sb = bayes.SequentialBayes(log_lik.shape[1])
    return np.array([sb.posterior] + [sb.update(row) for row in log_lik])


def example_posteriors(log_lik: np.ndarray, truth: np.ndarray, classes: Any, path: Path, *, n_whisks: int) -> Path:
    """The paper's Fig. 3: posteriors of every class over the recorded whisks of two test classes.

    (A) the test class whose true-class posterior ends highest; (B) the one whose final MAP
    posterior is lowest (the most ambiguous). The winning percept after the last whisk is green.
    """
    tracks = {}
    for c in np.unique(truth):
        rows = log_lik[truth == c][:n_whisks]
        tracks[int(c)] = _posterior_track(rows)
    clear = max(tracks, key=lambda c: tracks[c][-1][c])
    ambiguous = min(tracks, key=lambda c: tracks[c][-1].max())
    names = classes.names
    fig, axs = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, c, label in zip(axs, (clear, ambiguous), ('A: clear winner', 'B: ambiguity')):
        post = tracks[c]
        winner = int(np.argmax(post[-1]))
        n = np.arange(post.shape[0])
        ax.plot(n, post, color='0.6', lw=0.6)
        ax.plot(n, post[:, winner], color='tab:green', lw=2.0, label=f'winner {names[winner]}')
        if winner != c:
            ax.plot(n, post[:, c], color='tab:red', lw=1.5, ls='--', label=f'true {names[c]}')
        ax.set(title=f'{label}: test class {names[c]}', xlabel='whisks', ylim=(0, 1))
        ax.legend(fontsize=8)
    axs[0].set_ylabel(f'posterior ({len(names)} classes)')
    return _save(fig, path)


def null_map(null: dict[str, Any], classes: Any, path: Path) -> Path:
    """The paper's Fig. 8: null-decision rate of each test class, shapes x head positions (black: high)."""
    from whisker_perception.figures import null_map_figure

    grid = np.asarray(null['rate'], dtype=float).reshape(classes.n_shapes, classes.n_positions)
    pos = np.asarray(classes.positions) * 1000
    half = (pos[1] - pos[0]) / 2 if len(pos) > 1 else 2.5
    fig = null_map_figure(
        grid,
        classes,
        half_bin_mm=half,
        xlabel='head position along the sweep (mm)',
        title=f'null decisions, unforced, p = {null["threshold"]:.2f}',
    )
    return _save(fig, path)


def stage_rig_picture(robot: RobotConfig, record: Any, path: Path) -> Path:
    """Top view of the stage rig: the whisker at rest and the pole positions over one trial."""
    geometry = robot.stage_rig
    base = np.asarray(geometry.follicle.position, dtype=float)
    length = geometry.whisker.length
    radius = geometry.pole.radius
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot([base[0], base[0]], [base[1], base[1] + length], 'k', lw=2, label='whisker at rest')
    stage = np.asarray(record.stage, dtype=float)
    ax.plot(stage[:, 0], stage[:, 1], color='tab:blue', lw=1, label='pole path')
    if record.peak_index >= 0:
        p = stage[record.peak_index]
        ax.add_patch(Circle((p[0], p[1]), radius, color='tab:red', label='pole at peak deflection'))
    ax.set(
        xlabel='x (m)',
        ylabel='y (m)',
        aspect='equal',
        title=f'stage rig: r = {record.radial_distance * 1000:.0f} mm, v = {record.speed * 1000:.0f} mm/s',
    )
    ax.legend(fontsize=8)
    return _save(fig, path)


# ----------------------------------------------------------------------------- Evans 2010
def error_by_radius(results: list[dict], path: Path) -> Path:
    """The paper's Fig. 4: mean speed and radial-distance errors by radial distance, every template set."""
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    for res in results:
        r = [b['radial_distance'] * 1000 for b in res['by_radial_distance']]
        style = '--' if res['name'].endswith('-em') else '-'
        axs[0].plot(r, [b['speed_error'] * 1000 for b in res['by_radial_distance']], style, label=res['name'])
        axs[1].plot(r, [b['radius_error'] * 1000 for b in res['by_radial_distance']], style, label=res['name'])
    axs[0].set(xlabel='radial distance (mm)', ylabel='mean speed error (mm/s)', title='(a) speed')
    axs[1].set(xlabel='radial distance (mm)', ylabel='mean radial distance error (mm)', title='(b) radial distance')
    for ax in axs:
        ax.legend(fontsize=8)
    return _save(fig, path)


def _cell_edges(levels: np.ndarray) -> tuple[float, float]:
    """Outer edges of cells centred on sorted ``levels`` (half a spacing beyond the ends)."""
    half = (levels[1] - levels[0]) / 2 if len(levels) > 1 else 0.5
    return float(levels[0] - half), float(levels[-1] + half)


def accuracy_maps(results: list[dict], speeds: np.ndarray, radii: np.ndarray, path: Path, *, score_cfg: dict) -> Path:
    """Fraction of test trials classified within tolerance, per (speed, radial distance) cell, every set."""
    s_lv, s_i = np.unique(np.round(speeds, 9), return_inverse=True)
    r_lv, r_i = np.unique(np.round(radii, 9), return_inverse=True)
    fig, axs = plt.subplots(
        1, len(results), figsize=(3.4 * len(results) + 1.0, 3.4), squeeze=False, layout='constrained'
    )
    extent = (*_cell_edges(r_lv * 1000), *_cell_edges(s_lv * 1000))
    for ax, res in zip(axs[0], results):
        ok = (np.abs(np.asarray(res['predicted_speed']) - speeds) <= score_cfg['speed_tol'] + 1e-12) & (
            np.abs(np.asarray(res['predicted_radius']) - radii) <= score_cfg['radius_tol'] + 1e-12
        )
        total = np.zeros((s_lv.size, r_lv.size))
        count = np.zeros_like(total)
        np.add.at(total, (s_i, r_i), ok)
        np.add.at(count, (s_i, r_i), 1)
        grid = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        im = ax.imshow(
            grid,
            origin='lower',
            aspect='auto',
            cmap='gray',
            vmin=0,
            vmax=1,
            extent=extent,
        )
        ax.set(title=f'{res["name"]}: {res["score"]:.0%} correct', xlabel='radial distance (mm)')
    axs[0][0].set_ylabel('speed (mm/s)')
    fig.colorbar(im, ax=list(axs[0]), label='fraction within tolerance', shrink=0.9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def example_trials(trials: np.ndarray, speeds: np.ndarray, radii: np.ndarray, path: Path) -> Path:
    """Aligned trials (x axis, baseline removed) at the nearest, middle and farthest radial distance,
    slowest and fastest speed: the signals the templates are made of."""
    r_lv, s_lv = np.unique(radii), np.unique(speeds)
    picks_r = [r_lv[0], r_lv[len(r_lv) // 2], r_lv[-1]]
    fig, axs = plt.subplots(1, 3, figsize=(12, 3.4), sharey=True)
    t = np.arange(trials.shape[1]) - trials.shape[1] // 2
    for ax, r in zip(axs, picks_r):
        for s, colour in ((s_lv[0], 'tab:blue'), (s_lv[-1], 'tab:red')):
            sel = np.flatnonzero((radii == r) & (speeds == s))
            for k, i in enumerate(sel):
                ax.plot(
                    t,
                    trials[i, :, 0] * 1000,
                    color=colour,
                    lw=0.8,
                    label=f'{s * 1000:.0f} mm/s' if k == 0 else None,
                )
        ax.set(title=f'radial distance {r * 1000:.0f} mm', xlabel='time from peak (ms)')
        ax.legend(fontsize=8)
    axs[0].set_ylabel('Hall x, baseline removed (mV)')
    return _save(fig, path)
