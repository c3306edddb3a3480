"""Labels of recorded whisks and contacts, from the simulator's ground truth in the bag.

Whisks (Lepora 2012 classes):

* a whisk is a whisk cycle (EVENT_CYCLE_END of ``whisk/cycle``: samples in
  ``[cycle_start, cycle_end)``), or, in bags without cycle events, a cycle found from the
  protraction angle of a named joint of ``whiskers/joint_states``;
* its labels are read from the latest ``sim/ground_truth`` message at or before the whisk's
  mid-time: the shape is ``object_name`` / ``object_diameter`` (whisks with no object are
  dropped), and the head position is ``head_in_object``;
* the position along the sweep is the displacement of the head from where it was at the first
  whisk on that object in that bag, projected on the sweep direction (the unit vector from the
  head position at that first whisk to the one at the last whisk on the object; ``head_in_object``
  is the head's world position less the object's, so this is also the sweep's world direction,
  kept as ``Whisk.direction``);
* position group ``g = floor(displacement / position_bin)`` (5 mm; a relative tolerance of 1e-6
  of a bin keeps whisks that sit exactly on a boundary in the upper group despite float
  rounding). With the paper's sweep (0.25 mm per whisk) whisks 20g..20g+19 form group g.
  The number of position groups is given, or found as the leading groups that hold at least
  half as many whisks as the fullest group (a 404-whisk, 100.75 mm sweep gives 20 groups of
  20: the 4 whisks beyond 100 mm are dropped). Group g's centre is ``(g + 0.5) * position_bin``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from whisker_perception.bagio import BagData
from whisker_perception.segmentation import Cycle, cycles_from_protraction, segment_by_cycles

GROUP_TOLERANCE = 1e-6


@dataclass
class Whisk:
    """One recorded whisk: its samples ``(T, whiskers, 2)`` and labels."""

    cycle: Cycle
    samples: np.ndarray
    object_name: str
    diameter: float
    displacement: float
    # Unit vector of the sweep the displacement is measured along (world frame axes; zero when
    # the head did not move over the object).
    direction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # [m] The head relative to the object at the whisk's mid-time (sim/ground_truth head_in_object).
    head_in_object: tuple[float, float, float] = (0.0, 0.0, 0.0)


def bag_cycles(bag: BagData, *, protraction_joint: str | None = None) -> list[Cycle]:
    """The bag's whisk cycles: its cycle events, or cycles of the protraction joint's angle."""
    if bag.cycles:
        return bag.cycles
    if protraction_joint is None:
        raise ValueError(
            f'{bag.path}: no whisk/cycle EVENT_CYCLE_END events; name the protraction joint of '
            f'whiskers/joint_states to segment by (joints in the bag: {list(bag.joint_names)})'
        )
    if protraction_joint not in bag.joint_names:
        raise ValueError(
            f'{bag.path}: joint {protraction_joint!r} not in whiskers/joint_states ({list(bag.joint_names)})'
        )
    j = bag.joint_names.index(protraction_joint)
    return cycles_from_protraction(bag.joint_ns, bag.joint_positions[:, j])


def truth_at(bag: BagData, t_ns: np.ndarray) -> np.ndarray:
    """Index of the latest ground-truth message at or before each time (the first one before it)."""
    if bag.truth_ns.size == 0:
        raise ValueError(f'{bag.path}: no sim/ground_truth messages to label whisks with')
    return np.clip(np.searchsorted(bag.truth_ns, t_ns, side='right') - 1, 0, None)


def whisks(bag: BagData, *, protraction_joint: str | None = None) -> list[Whisk]:
    """Every non-empty whisk of the bag with an object in the scene, labelled."""
    cycles = bag_cycles(bag, protraction_joint=protraction_joint)
    slices = segment_by_cycles(bag.times_ns, cycles)
    keep = [(c, s) for c, s in zip(cycles, slices) if s.stop > s.start]
    if not keep:
        return []
    mids = np.array([(c.start_ns + c.end_ns) // 2 for c, _ in keep], dtype=np.int64)
    gi = truth_at(bag, mids)
    names = [bag.object_name[i] for i in gi]
    heads = bag.head_in_object[gi]
    disp = np.zeros(len(keep))
    dirs = np.zeros((len(keep), 3))
    for name in set(names):
        if not name:
            continue
        sel = np.array([n == name for n in names])
        h = heads[sel]
        span = h[-1] - h[0]
        norm = np.linalg.norm(span)
        direction = span / norm if norm > 0 else np.zeros(3)
        disp[sel] = (h - h[0]) @ direction
        dirs[sel] = direction
    return [
        Whisk(
            c,
            bag.values[s],
            names[k],
            float(bag.object_diameter[gi[k]]),
            float(disp[k]),
            _xyz(dirs[k]),
            _xyz(heads[k]),
        )
        for k, (c, s) in enumerate(keep)
        if names[k]
    ]


def _xyz(v: np.ndarray) -> tuple[float, float, float]:
    """The three components of a 3-vector as floats."""
    return (float(v[0]), float(v[1]), float(v[2]))


def position_group(displacement: Sequence[float] | np.ndarray, position_bin: float) -> np.ndarray:
    """``floor(displacement / position_bin)`` with the boundary tolerance described above."""
    groups: np.ndarray = np.floor(np.asarray(displacement) / position_bin + GROUP_TOLERANCE).astype(np.int64)
    return groups


def auto_n_positions(groups: np.ndarray) -> int:
    """Leading position groups holding at least half as many whisks as the fullest one."""
    groups = np.asarray(groups)
    groups = groups[groups >= 0]
    if groups.size == 0:
        return 0
    counts = np.bincount(groups)
    full = counts >= 0.5 * counts.max()
    return int(np.argmin(full)) if not full.all() else int(full.size)


def cluster_levels(values: np.ndarray, tol: float) -> np.ndarray:
    """Snap values to levels: sorted values split where consecutive ones differ by more than
    ``tol``; each value becomes the mean of its cluster."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return values
    order = np.argsort(values)
    cluster = np.concatenate([[0], np.cumsum(np.diff(values[order]) > tol)])
    means = np.bincount(cluster, weights=values[order]) / np.bincount(cluster)
    out = np.empty_like(values)
    out[order] = means[cluster]
    return out
