"""Peak deflection over the (speed, radial distance) grid: the simulation's Evans et al. 2010 Fig. 2.

``peak_map(records)`` averages each (radial distance, speed) cell over directions and repeats;
``plot_peak_map(records, path)`` draws it as an image (x: radial distance, y: speed, brightness:
peak deflection magnitude) like the paper's figure; ``plot_peak_map`` on the command line reads
trial files written by :func:`xy_stage.trial.save_records`.

If peak deflection alone encoded radial distance, brightness would change along x only; the
paper's point (and this figure's) is that it also grows with speed, so a near, slow contact and
a far, fast one give the same peak (:func:`ambiguous_pairs`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from xy_stage.trial import TrialRecord, load_records

QUANTITIES = {
    'peak_magnitude': ('peak deflection magnitude [V]', 1.0),
    'peak_deflection': ('peak base deflection [mrad]', 1e3),
}


def peak_map(
    records: Sequence[TrialRecord], *, quantity: str = 'peak_magnitude'
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (radial distances [m], speeds [m/s], mean ``quantity`` (speeds x radial distances)).

    Cells without trials are NaN.
    """
    if quantity not in QUANTITIES:
        raise ValueError(f'quantity must be one of {sorted(QUANTITIES)}, got {quantity!r}')
    if not records:
        raise ValueError('peak_map: no records')
    r = np.array([rec.radial_distance for rec in records])
    v = np.array([rec.speed for rec in records])
    q = np.array([getattr(rec, quantity) for rec in records], dtype=float)
    radii = np.unique(np.round(r, 9))
    speeds = np.unique(np.round(v, 9))
    total = np.zeros((len(speeds), len(radii)))
    count = np.zeros_like(total)
    ir = np.searchsorted(radii, np.round(r, 9))
    iv = np.searchsorted(speeds, np.round(v, 9))
    ok = np.isfinite(q)
    np.add.at(total, (iv[ok], ir[ok]), q[ok])
    np.add.at(count, (iv[ok], ir[ok]), 1)
    with np.errstate(invalid='ignore'):
        return radii, speeds, np.where(count > 0, total / np.maximum(count, 1), np.nan)


def ambiguous_pairs(
    radii: np.ndarray, speeds: np.ndarray, values: np.ndarray, *, rel_tol: float = 0.05
) -> list[tuple[float, float, float, float]]:
    """Cell pairs (r1, v1, r2, v2) with r1 < r2 and v1 < v2 whose peaks agree within ``rel_tol``.

    A nearer, slower contact and a farther, faster one that a peak-deflection reading cannot tell apart.
    """
    pairs = []
    for i1 in range(len(speeds)):
        for j1 in range(len(radii)):
            a = values[i1, j1]
            if not np.isfinite(a):
                continue
            for i2 in range(i1 + 1, len(speeds)):
                for j2 in range(j1 + 1, len(radii)):
                    b = values[i2, j2]
                    if np.isfinite(b) and abs(a - b) <= rel_tol * max(abs(a), abs(b)):
                        pairs.append((float(radii[j1]), float(speeds[i1]), float(radii[j2]), float(speeds[i2])))
    return pairs


def plot_peak_map(
    records: Sequence[TrialRecord], path: str | Path, *, quantity: str = 'peak_magnitude', title: str | None = None
) -> Path:
    """Draw the peak map to a PNG at ``path`` and return the path."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    radii, speeds, values = peak_map(records, quantity=quantity)
    label, scale = QUANTITIES[quantity]

    def edges(c: np.ndarray) -> np.ndarray:
        if len(c) == 1:
            return np.array([c[0] - 0.5e-3, c[0] + 0.5e-3])
        mid = (c[1:] + c[:-1]) / 2
        return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])

    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    mesh = ax.pcolormesh(edges(radii) * 1e3, edges(speeds) * 1e3, values * scale, cmap='gray', shading='flat')
    fig.colorbar(mesh, ax=ax, label=label)
    ax.set_xlabel('radial distance to contact [mm]')
    ax.set_ylabel('speed [mm/s]')
    n = len(records)
    ax.set_title(title or f'Peak deflection per speed x radial distance ({n} trials)')
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='plot_peak_map', description=__doc__.splitlines()[0])
    parser.add_argument('trials', nargs='+', type=Path, help='trial .npz files (xy_stage.trial.save_records)')
    parser.add_argument('-o', '--output', type=Path, default=Path('peak_map.png'), help='PNG to write')
    parser.add_argument('--quantity', choices=sorted(QUANTITIES), default='peak_magnitude')
    parser.add_argument('--csv', type=Path, default=None, help='also write the map as CSV (rows: speeds)')
    args = parser.parse_args(argv)
    records: list[TrialRecord] = []
    for path in args.trials:
        if not path.is_file():
            parser.error(f'trial file not found: {path}')
        records += load_records(path)[0]
    out = plot_peak_map(records, args.output, quantity=args.quantity)
    if args.csv is not None:
        radii, speeds, values = peak_map(records, quantity=args.quantity)
        header = 'speed_m_s,' + ','.join(f'r_{r:.4f}' for r in radii)
        rows = np.column_stack([speeds, values])
        np.savetxt(args.csv, rows, delimiter=',', header=header, comments='', fmt='%.6g')
    print(f'wrote {out} ({len(records)} trials)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
