"""Regenerate the pictures of the README's "What it looks like" (docs/images/*.png).

    scripts/run.sh python docs/images/make_images.py            # -> docs/images/
    scripts/run.sh python docs/images/make_images.py --videos   # also one MP4 per experiment in results/videos/

Every picture comes from a short direct simulation of the realistic robot (robot seed 0,
session seed 0) drawn offscreen by MuJoCo (``whisker_sim.rendering``; whiskers drawn three
times thicker than they are, so that they show at this size):

* ``g1_rig.png``: the G1 head over the 50 mm hemi-cylinder, mid-protraction;
* ``whiskers_bending.png``: the row bending over the object at the peak of a protraction;
* ``stage_rig.png``: the Evans 2010 rig, the pole pressing the whisker (top view and overview);
* ``whisk_deflections.png`` (matplotlib): one whisk's base deflections of the four whiskers,
  with the protraction angle and the contacts.

Takes about half a minute on 2 cores; needs offscreen OpenGL (``scripts/bootstrap.sh`` installs
Mesa's EGL and OSMesa), else it says why and exits 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from whisker_bringup.experiments.video import FilmedSimulator, evans2010_trial_video, lepora2012_whisk_video
from whisker_sim import rendering

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
OBJECT = 'hemicylinder_50'
STILL = dict(width=800, height=450, shadows=True, multisamples=4)


def whisk(*, whisks: int = 2, fps: float = 200.0):
    """Two whisks of the realistic G1 robot at its home over the object, filmed at ``fps``.

    Returns (simulator, film, per-sample arrays of the last whisk: t [s] from its start, the first
    module's protraction angle [rad], base deflections (n, 4, 2) [rad], contacts (n, 4); the
    last whisk's start [s]).
    """
    from whisker_bringup.experiments.drive import GraphRates, GraphStepper, whisk_parameters
    from whisker_bringup.experiments.lepora2012 import load_point_period
    from whisker_sim.simulator import WhiskerSimulator

    sim = WhiskerSimulator(rig='g1', object_name=OBJECT, variability='realistic', robot_seed=0, session_seed=0)
    filmed = FilmedSimulator(sim, fps=fps)
    params = whisk_parameters()
    stepper = GraphStepper(
        filmed,
        rates=GraphRates.sim_defaults(),
        sink=None,
        angle_limits=sim.config.g1_rig.whisking.angle_range,
    )
    stepper.hold(params.retracted_angle)
    stepper.advance(200)
    stepper.start_whisking(params, cycles=whisks, point_period_ns=round(load_point_period() * 1e9))
    t, bend, touch = [], [], []
    while stepper.cycles_ended < whisks:
        first = sim.sample_index
        stepper.advance()
        readings = sim.batch_readings()
        samples = first + 1 + np.arange(readings.base_deflection.shape[0])
        t.append(samples * sim.sample_period)
        bend.append(readings.base_deflection)
        touch.append(readings.in_contact)
    t = np.concatenate(t)
    cycle = 1.0 / params.frequency
    last = t >= t[-1] - cycle
    # The module's protraction angle (what the servo made of the command), from the film.
    film = filmed.film
    joint = sim.joint_names.index(f'{sim.whisker_names[0]}_protraction')
    module = np.interp(t[last], film.times, [j[joint] for j in film.joint_positions])
    return sim, film, t[last] - t[last][0], module, np.concatenate(bend)[last], np.concatenate(touch)[last], t[last][0]


def still(sim, film, index: int, camera: str, path: Path) -> Path:
    """Render the film's frame ``index`` from ``camera`` as a PNG."""
    import mujoco

    data = mujoco.MjData(sim.model)
    data.qpos[np.asarray(sim.model.jnt_qposadr)] = film.joint_positions[index]
    head = film.head_positions[index]
    body = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, 'head')
    if body >= 0 and np.all(np.isfinite(head)):
        data.mocap_pos[sim.model.body_mocapid[body]] = head
    with rendering.SceneRenderer(sim.model, data, camera=camera, **STILL) as renderer:
        renderer.update_kinematics()
        return rendering.write_png(path, renderer.render())


def deflection_plot(t, angle, bend, touch, lengths, path: Path) -> Path:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(7.0, 4.6), sharex=True, height_ratios=[1, 2.2], constrained_layout=True
    )
    ms = 1e3 * t
    top.plot(ms, angle, color='0.2')
    top.set_ylabel('module angle\n[rad]')
    top.set_title(f'One whisk (2 Hz) of the G1 row over the {OBJECT[-2:]} mm hemi-cylinder')
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, bend.shape[1]))
    floor = 1e3 * float(bend.min()) - 0.6
    for w, (length, colour) in enumerate(zip(lengths, colours)):
        bottom.plot(ms, 1e3 * bend[:, w, 0], color=colour, label=f'{1e3 * length:.0f} mm whisker')
        bottom.plot(ms, 1e3 * bend[:, w, 1], color=colour, linestyle=':', linewidth=1.0)
        on = touch[:, w]
        if on.any():
            bottom.fill_between(
                ms, floor - 0.4 * w, floor - 0.4 * w - 0.3, where=on, color=colour, step='mid', linewidth=0
            )
    bottom.set_ylabel('base deflection [mrad]\n(x solid, y dotted)')
    bottom.set_xlabel('time in the whisk [ms]   (bars at the bottom: the whisker touches the object)')
    bottom.legend(fontsize=8, loc='upper right')
    bottom.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def stage_stills(out: Path) -> list[Path]:
    """The stage rig at its largest deflection of one trial: overview and top view."""
    from whisker_sim.simulator import WhiskerSimulator
    from xy_stage.trial import TrialSpec, run_trial

    sim = WhiskerSimulator(rig='stage', object_name='pole', variability='realistic', robot_seed=0, session_seed=0)
    filmed = FilmedSimulator(sim, fps=200.0)
    record = run_trial(TrialSpec(index=0, radial_distance=0.12, speed=0.2, direction=1, repeat=0, seed=0), sim=filmed)
    del record
    bends = [abs(float(j[sim.joint_names.index('w0_follicle_x')])) for j in filmed.film.joint_positions]
    peak = int(np.argmax(bends))
    frames = []
    for camera in ('stage_overview', 'stage_top'):
        frames.append(still(sim, filmed.film, peak, camera, out / f'.stage_{camera}.png'))
    import imageio.v3 as iio

    left, right = (iio.imread(f) for f in frames)
    path = rendering.write_png(out / 'stage_rig.png', np.concatenate([left, right[:, 150:650]], axis=1))
    for f in frames:
        f.unlink()
    return [path]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', type=Path, default=HERE, help='directory of the pictures (docs/images)')
    parser.add_argument('--videos', action='store_true', help='also render results/videos/*.mp4')
    args = parser.parse_args(argv)
    ok, why = rendering.gl_available()
    if not ok:
        print(f'make_images: no offscreen rendering: {why}', file=sys.stderr)
        return 1
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    sim, film, t, angle, bend, touch, t0 = whisk()
    film_times = np.asarray(film.times)
    magnitude = np.linalg.norm(bend, axis=2).sum(axis=1)
    peak = int(np.argmin(np.abs(film_times - (t0 + t[int(np.argmax(magnitude))]))))
    middle = int(np.argmin(np.abs(film_times - (t0 + 0.5 * t[int(np.argmax(angle))]))))
    written = [
        still(sim, film, middle, 'g1_overview', out / 'g1_rig.png'),
        still(sim, film, peak, 'g1_whiskers', out / 'whiskers_bending.png'),
        deflection_plot(t, angle, bend, touch, sim.config.g1_rig.whisker.lengths, out / 'whisk_deflections.png'),
        *stage_stills(out),
    ]
    if args.videos:
        videos = ROOT / 'results' / 'videos'
        written.append(lepora2012_whisk_video(videos / 'lepora2012_whisks.mp4', object_name=OBJECT)[0])
        written.append(evans2010_trial_video(videos / 'evans2010_trial.mp4')[0])
    for path in written:
        print(f'{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: {path.stat().st_size // 1024} kB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
