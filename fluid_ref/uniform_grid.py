"""A uniform Cartesian grid in 2D or 3D, with the staggered (MAC) layout of the Navier–Stokes solver.

Axis 0 = x, axis 1 = y (vertical; gravity is -y), axis 2 = z; SI units (m).  The box
[lower, upper] is cut into ``shape`` cells of spacing h_a = (upper_a - lower_a) / shape_a.
Scalars (pressure, fluid fraction) sit at the cell centres, ``shape``; velocity component a
sits on the faces normal to axis a, ``face_shape(a)`` (one more along a; index 0 and
shape[a] are the walls).
"""
from __future__ import annotations

import numpy as np


class UniformGrid:
    """Uniform grid on the box [lower, upper] (m, one entry per axis) with ``shape`` cells."""

    def __init__(self, lower, upper, shape):
        lower = tuple(float(x) for x in lower)
        upper = tuple(float(x) for x in upper)
        shape = tuple(int(n) for n in shape)
        if not (len(lower) == len(upper) == len(shape) and len(shape) in (2, 3)):
            raise ValueError(f"lower, upper and shape need 2 or 3 entries each, got "
                             f"{lower}, {upper}, {shape}")
        if not all(np.isfinite(lo) and np.isfinite(hi) and hi > lo for lo, hi in zip(lower, upper)):
            raise ValueError(f"the grid box must be finite and increasing, got lower {lower}, "
                             f"upper {upper}")
        if min(shape) < 2:
            raise ValueError(f"the grid needs at least 2 cells per axis, got shape {shape}")
        self.lower, self.upper, self.shape = lower, upper, shape
        self.dim = len(shape)
        self.spacing = tuple((hi - lo) / n for lo, hi, n in zip(lower, upper, shape))

    @property
    def cell_volume(self) -> float:
        """prod(spacing): m^3 in 3D, m^2 (volume per unit depth) in 2D."""
        return float(np.prod(self.spacing))

    def centres(self, a: int) -> np.ndarray:
        """(shape[a],) cell-centre coordinates along axis a (m): lower + (i + 1/2) h."""
        return self.lower[a] + (np.arange(self.shape[a]) + 0.5) * self.spacing[a]

    def nodes(self, a: int) -> np.ndarray:
        """(shape[a] + 1,) face coordinates along axis a (m): lower + i h."""
        return self.lower[a] + np.arange(self.shape[a] + 1) * self.spacing[a]

    def face_shape(self, a: int) -> tuple[int, ...]:
        """Shape of velocity component a: ``shape`` with shape[a] + 1 along a."""
        return tuple(n + (b == a) for b, n in enumerate(self.shape))

    def face_coordinates(self, a: int) -> tuple[np.ndarray, ...]:
        """dim arrays of face_shape(a): the coordinates (m) of the faces of component a."""
        axes = [self.nodes(b) if b == a else self.centres(b) for b in range(self.dim)]
        return tuple(np.meshgrid(*axes, indexing="ij"))

    def cell_coordinates(self) -> tuple[np.ndarray, ...]:
        """dim arrays of ``shape``: the cell-centre coordinates (m)."""
        return tuple(np.meshgrid(*(self.centres(b) for b in range(self.dim)), indexing="ij"))

    def contains(self, points) -> np.ndarray:
        """(N,) bool: which points (N, dim) (m) lie in the closed box."""
        p = np.asarray(points, dtype=float).reshape(-1, self.dim)
        return np.all((p >= np.array(self.lower)) & (p <= np.array(self.upper)), axis=1)

    def __repr__(self) -> str:
        return f"UniformGrid(lower={self.lower}, upper={self.upper}, shape={self.shape})"
