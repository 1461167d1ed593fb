"""Flat walls (infinite lines in the plane, planes in 3D), e.g. the preparation container."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Walls:
    """A set of flat walls; each is a point on it and the unit normal into the domain (m),
    (W, D) arrays of the scene's dimension D.

    A grain of radius r at x touches wall k when r - (x - point_k) . normal_k > 0.
    Walls are made of the grains' material and never move.
    """
    point: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    normal: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @classmethod
    def box(cls, x_min: float, x_max: float, y_min: float, z_min: float | None = None,
            z_max: float | None = None) -> "Walls":
        """An open-topped container: side walls at x_min and x_max and a floor at y_min; in
        3D (z_min and z_max given) also side walls at z_min and z_max."""
        point = [[x_min, 0.0], [x_max, 0.0], [0.0, y_min]]
        normal = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]
        if z_min is None and z_max is None:
            return cls(point=np.array(point), normal=np.array(normal))
        point = [p + [0.0] for p in point] + [[0.0, 0.0, z_min], [0.0, 0.0, z_max]]
        normal = [n + [0.0] for n in normal] + [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]
        return cls(point=np.array(point, dtype=np.float64), normal=np.array(normal))

    @classmethod
    def square(cls, width: float, dimension: int) -> "Walls":
        """The preparation container centred on the release axis, floor y = 0: side walls at
        x = +-width/2 (2D), and also at z = +-width/2 (3D: a square container)."""
        h = 0.5 * width
        return cls.box(-h, h, 0.0) if dimension == 2 else cls.box(-h, h, 0.0, -h, h)

    @property
    def count(self) -> int:
        return len(self.point)
