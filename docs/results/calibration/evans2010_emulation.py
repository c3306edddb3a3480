"""How the stage rig's calibration scale was chosen before its one confirming full run.

A per-trial change of the follicle's stiffness by a factor f changes the base bending, and so
the Hall output, by 1/f (elasticity -0.99 on the peak, measured on 24 trials at 130 mm and
126 mm/s). Multiplying each aligned trial of a recorded full grid (no creep) by a log-normal
factor of spread ``sd`` therefore emulates a creep of that spread without simulating anything,
and the 13 x 50 template score can be read against ``sd``::

    python docs/results/calibration/evans2010_emulation.py bags/calibration/evans2010/full/scale_2 0.2 0.25 0.3

Run on the scale-2 grid recorded before the creep existed (10504 trials): sd 0.20 -> 72.5 %,
0.25 -> 65.9 %, 0.30 -> 59.3 % (paper: 65 %). The creep's configured spread is 0.1, so the
scale 2.5 (sd 0.25) was run in full to confirm it (``calibrate evans2010 --scales 2.5``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from whisker_bringup.experiments import evans2010
from whisker_bringup.experiments.config import load_experiment_config
from whisker_perception import templates


def emulated_scores(bags: Path, spreads: list[float], *, seed: int = 5) -> list[float]:
    config = load_experiment_config('evans2010', 'full')
    records = evans2010.load_trials(bags, config)
    trials, speeds, radii, _ = evans2010.aligned_trials(records, config)
    train = evans2010.split(speeds, radii, rng=np.random.default_rng(int(config['seed'])))
    z = np.random.default_rng(seed).standard_normal(len(trials))
    scores = []
    for sd in spreads:
        varied = trials * np.exp(sd * z)[:, None, None]
        ts = templates.build_templates(varied[train], speeds[train], radii[train], n_speeds=13, n_radii=50)
        win, _ = ts.classify(varied[~train])
        scores.append(
            templates.score(ts.speeds[win], ts.radial_distances[win], speeds[~train], radii[~train], **config['score'])
        )
    return scores


if __name__ == '__main__':
    spreads = [float(a) for a in sys.argv[2:]] or [0.2, 0.25, 0.3]
    for sd, score in zip(spreads, emulated_scores(Path(sys.argv[1]), spreads)):
        print(f'creep sd {sd:g}: 13 x 50 score {score:.3f}')
