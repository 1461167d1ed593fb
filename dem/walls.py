"""Flat walls (infinite lines in the plane, planes in 3D), e.g. the preparation container, and
panels: a wall that holds grains only on one side of a moving edge (a panel slid out from
under a bed, the experiment's release)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Walls:
    """A set of flat walls; each is a point on it and the unit normal into the domain (m),
    (W, D) arrays of the scene's dimension D.

    A grain of radius r at x touches wall k when r - (x - point_k) . normal_k > 0.
    Walls are made of the grains' material.  ``motion`` (W, 3, D), by default all zero,
    makes wall k a panel: motion[k, 0] a point on its edge (m), motion[k, 1] the unit
    direction, in the wall, from the edge into the panel, motion[k, 2] the panel's velocity
    along itself (m/s).  A panel holds a grain only while the grain's centre lies above it
    (on the side of its normal) and over it: (x - edge_k) . motion[k, 1] >= 0; its edge
    moves with its velocity as the grains are stepped, and its contacts' friction and damping
    act on the velocity relative to it.  A wall whose motion[k, 1] is zero is unbounded and
    at rest (its velocity must be zero).
    """
    point: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    normal: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    motion: np.ndarray | None = None

    def __post_init__(self):
        if self.motion is None:
            self.motion = np.zeros((len(self.point), 3, np.shape(self.point)[1]))
        self.motion = np.asarray(self.motion, dtype=np.float64)
        if self.motion.shape != (len(self.point), 3, np.shape(self.point)[1]):
            raise ValueError(f"wall motion of shape {self.motion.shape} does not fit "
                             f"{len(self.point)} walls of dimension {np.shape(self.point)[1]}")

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

    @classmethod
    def panel(cls, height: float, edge: float, speed: float, dimension: int) -> "Walls":
        """A horizontal panel at y = ``height`` (m) holding grains from above, covering
        x >= ``edge`` (m; every z in 3D), withdrawn along +x at ``speed`` (m/s): a grain is
        uncovered, and falls, once the edge has passed its centre."""
        point = np.zeros((1, dimension))
        point[0, 1] = height
        normal = np.zeros((1, dimension))
        normal[0, 1] = 1.0
        motion = np.zeros((1, 3, dimension))
        motion[0, 0, :2] = edge, height
        motion[0, 1, 0] = 1.0
        motion[0, 2, 0] = speed
        return cls(point=point, normal=normal, motion=motion)

    @property
    def count(self) -> int:
        return len(self.point)
