"""The README's picture of the posterior sharpening over whisks (docs/images/posterior_sharpening.png).

    make demo && scripts/run.sh python docs/images/posterior_picture.py [DEMO_BAG]

From a demo bag (default: the newest under bags/demo/): the decision node's joint posterior over
shape x position (``perception/posterior``, the tracking filter with the installed reference
model, the head sweeping over the 50 mm hemi-cylinder) after each whisk of the longest decision
that named the right shape, and its shape marginal whisk by whisk.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

from whisker_bringup.bag import read_all  # noqa: E402
from whisker_interfaces.msg import Percept, Posterior  # noqa: E402
from whisker_perception.histogram_model import HistogramModel  # noqa: E402
from whisker_perception.node_common import reference_model_path  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(__file__).resolve().parent / 'posterior_sharpening.png'


def main(argv: list[str]) -> int:
    bags = [p for p in (ROOT / 'bags' / 'demo').glob('demo_*') if (p / 'metadata.yaml').is_file()]
    bag = Path(argv[0]) if argv else max(bags, key=lambda p: p.name, default=None)
    if bag is None:
        print('posterior_picture: no demo bag under bags/demo (run make demo first)', file=sys.stderr)
        return 1
    classes = HistogramModel.load(reference_model_path()).classes
    posteriors = [deserialize_message(m.data, Posterior) for m in read_all(bag, ['/perception/posterior'])]
    percepts = [deserialize_message(m.data, Percept) for m in read_all(bag, ['/perception/percept'])]
    truth = 0.050  # the demo sweeps over the 50 mm hemi-cylinder
    right = [p for p in percepts if not p.is_null and abs(p.shape_diameter - truth) < 1e-6]
    decision = max(right, key=lambda p: (p.whisks_used, -p.decision_index))
    steps = [
        np.asarray(m.probabilities).reshape(classes.n_shapes, classes.n_positions)
        for m in posteriors
        if m.decision_index == decision.decision_index
    ]
    shown = sorted({0, len(steps) // 3, 2 * len(steps) // 3, len(steps) - 1})
    diameters = [f'{d * 1e3:.0f}' for d in classes.shape_diameters]
    pos_mm = np.asarray(classes.positions) * 1e3
    fig, axes = plt.subplots(
        1, len(shown) + 1, figsize=(3.1 * (len(shown) + 1), 3.3), gridspec_kw={'width_ratios': [1] * len(shown) + [1.2]}
    )
    for ax, k in zip(axes, shown):
        ax.imshow(
            steps[k],
            aspect='auto',
            origin='lower',
            cmap='magma',
            interpolation='nearest',
            extent=(pos_mm[0], pos_mm[-1], -0.5, classes.n_shapes - 0.5),
        )
        ax.set(
            title=f'after {k + 1} whisk{"s" if k else ""}',
            xlabel='position (mm)',
            yticks=range(classes.n_shapes),
            yticklabels=diameters,
            xlim=(decision.position_mean * 1e3 - 15, decision.position_mean * 1e3 + 15),
        )
    axes[0].set_ylabel('diameter (mm)')
    marginals = np.array([s.sum(axis=1) for s in steps])
    ax = axes[-1]
    for s, name in enumerate(diameters):
        ax.plot(np.arange(1, len(steps) + 1), marginals[:, s], marker='o', ms=3, label=f'{name} mm')
    ax.axhline(decision.threshold, color='0.5', lw=0.8, ls='--')
    ax.set(title='shape marginal', xlabel='whisks', ylabel='probability', ylim=(0, 1))
    ax.legend(fontsize=7, loc='upper left')
    fig.suptitle(
        f'Decision {decision.decision_index} of the demo: the posterior over shape x position sharpening '
        f'while the head sweeps over the 50 mm hemi-cylinder (decided {decision.shape_diameter * 1e3:.0f} mm, '
        f'{decision.position_mean * 1e3:.1f} mm, after {decision.whisks_used} whisks)',
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(f'{OUT.relative_to(ROOT)} from {bag.name}: {OUT.stat().st_size // 1024} kB')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
