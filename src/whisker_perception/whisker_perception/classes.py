"""Percept classes of Lepora et al. 2012: (shape, position) pairs with their centres.

A class is one object shape (a hemi-cylinder diameter) at one head-position group along the
sweep. Its centre is the shape's diameter and the position group's centre; decision errors are
distances between the true and the decided class centres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import overload

import numpy as np


def class_name(diameter_m: float, position_index: int) -> str:
    """``d50_p07``: diameter in whole millimetres, position group index."""
    return f'd{round(diameter_m * 1000):d}_p{position_index:02d}'


@dataclass(frozen=True)
class ClassTable:
    """The classes of a model: every shape crossed with every position group.

    ``shape_diameters`` [m] and ``shape_names`` per shape; ``positions`` [m] the centre of each
    position group along the sweep. Class ``c`` is shape ``c // n_positions`` at position
    ``c % n_positions``.
    """

    shape_names: tuple[str, ...]
    shape_diameters: tuple[float, ...]
    positions: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.shape_names) != len(self.shape_diameters) or not self.shape_names:
            raise ValueError('shape_names and shape_diameters must be non-empty and of equal length')
        if not self.positions:
            raise ValueError('positions must not be empty')

    @property
    def n_shapes(self) -> int:
        return len(self.shape_names)

    @property
    def n_positions(self) -> int:
        return len(self.positions)

    def __len__(self) -> int:
        return self.n_shapes * self.n_positions

    @overload
    def index(self, shape_index: int, position_index: int) -> int: ...

    @overload
    def index(self, shape_index: np.ndarray, position_index: np.ndarray) -> np.ndarray: ...

    def index(self, shape_index: int | np.ndarray, position_index: int | np.ndarray) -> int | np.ndarray:
        """Class of a shape and a position group (element-wise for arrays of them)."""
        return shape_index * self.n_positions + position_index

    @property
    def shape_index(self) -> np.ndarray:
        return np.arange(len(self)) // self.n_positions

    @property
    def position_index(self) -> np.ndarray:
        return np.arange(len(self)) % self.n_positions

    @property
    def names(self) -> list[str]:
        return [class_name(self.shape_diameters[s], p) for s, p in zip(self.shape_index, self.position_index)]

    @property
    def centre_diameters(self) -> np.ndarray:
        """[m] Shape diameter of each class."""
        diameters: np.ndarray = np.asarray(self.shape_diameters)[self.shape_index]
        return diameters

    @property
    def centre_positions(self) -> np.ndarray:
        """[m] Position-group centre of each class."""
        positions: np.ndarray = np.asarray(self.positions)[self.position_index]
        return positions

    def to_dict(self) -> dict:
        return {
            'shape_names': list(self.shape_names),
            'shape_diameters': list(self.shape_diameters),
            'positions': list(self.positions),
        }

    @classmethod
    def from_dict(cls, data: dict) -> ClassTable:
        return cls(
            shape_names=tuple(str(s) for s in data['shape_names']),
            shape_diameters=tuple(float(d) for d in data['shape_diameters']),
            positions=tuple(float(p) for p in data['positions']),
        )
