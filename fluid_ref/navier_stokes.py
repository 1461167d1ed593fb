"""Volume-averaged incompressible Navier–Stokes flow on a uniform staggered grid, 2D and 3D.

(Skeleton: the API shapes of NS_API.md; ``step`` lands in the next commit.)
"""
from __future__ import annotations

import numpy as np

from .uniform_grid import UniformGrid

#: wall names per (axis, side): side 0 at lower[axis], side 1 at upper[axis]
WALL_NAMES = {"left": (0, 0), "right": (0, 1), "bottom": (1, 0), "top": (1, 1),
              "front": (2, 0), "back": (2, 1)}
WALL_KINDS = ("no-slip", "free-slip", "lid")
#: the default walls: a closed tank whose top is the water surface
DEFAULT_WALLS = {"bottom": "no-slip", "top": "free-slip", "left": "no-slip",
                 "right": "no-slip", "front": "no-slip", "back": "no-slip"}


class NavierStokes:
    """The fluid on ``grid``: density (kg/m^3), viscosity (dynamic, Pa s), walls, lid_velocity (m/s)."""

    def __init__(self, grid: UniformGrid, density: float, viscosity: float, walls=None,
                 lid_velocity: float = 0.0):
        for name, value in (("density", density), ("viscosity", viscosity)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        self.grid = grid
        self.density, self.viscosity = float(density), float(viscosity)
        self.lid_velocity = float(lid_velocity)
        self.walls = _check_walls(grid.dim, walls, self.lid_velocity)
        self.velocity = tuple(np.zeros(grid.face_shape(a)) for a in range(grid.dim))
        self.pressure = np.zeros(grid.shape)
        self.fraction = np.ones(grid.shape)
        self.time = 0.0

    def stable_dt(self, cfl: float = 0.5) -> float:
        raise NotImplementedError("NavierStokes.stable_dt lands in the next ns-solver commit")

    def step(self, dt, fraction=None, force=None, resistance=None, target=None) -> None:
        raise NotImplementedError("NavierStokes.step lands in the next ns-solver commit")

    def face_fraction(self, a: int) -> np.ndarray:
        """eps on the faces of component a (face_shape(a)): the mean of the two cells, the
        adjacent cell's value on a wall face."""
        e = self.fraction
        pad = [(0, 0)] * self.grid.dim
        pad[a] = (1, 1)
        ep = np.pad(e, pad, mode="edge")
        lo = [slice(None)] * self.grid.dim
        hi = [slice(None)] * self.grid.dim
        lo[a], hi[a] = slice(0, -1), slice(1, None)
        return 0.5 * (ep[tuple(lo)] + ep[tuple(hi)])

    def pressure_gradient(self, a: int) -> np.ndarray:
        """dp/dx_a (Pa/m) on the faces of component a; zero on the wall faces."""
        g = np.zeros(self.grid.face_shape(a))
        inner = [slice(None)] * self.grid.dim
        inner[a] = slice(1, -1)
        g[tuple(inner)] = np.diff(self.pressure, axis=a) / self.grid.spacing[a]
        return g

    def momentum(self) -> np.ndarray:
        """(dim,) sum over faces of rho eps u * cell volume (N s; per unit depth in 2D)."""
        return np.array([self.density * self.grid.cell_volume
                         * np.sum(self.face_fraction(a) * self.velocity[a])
                         for a in range(self.grid.dim)])

    def kinetic_energy(self) -> float:
        """sum over faces of rho eps u^2 / 2 * cell volume (J; per unit depth in 2D)."""
        return float(sum(0.5 * self.density * self.grid.cell_volume
                         * np.sum(self.face_fraction(a) * self.velocity[a] ** 2)
                         for a in range(self.grid.dim)))

    def divergence(self) -> np.ndarray:
        """Residual of continuity d(eps)/dt + div(eps u) at the cell centres (1/s)."""
        return sum(np.diff(self.face_fraction(a) * self.velocity[a], axis=a) / self.grid.spacing[a]
                   for a in range(self.grid.dim))

    def to_state(self) -> dict:
        raise NotImplementedError("NavierStokes.to_state lands in the next ns-solver commit")

    def from_state(self, state: dict) -> None:
        raise NotImplementedError("NavierStokes.from_state lands in the next ns-solver commit")


def _check_walls(dim: int, walls, lid_velocity: float) -> dict:
    """The six (four in 2D) wall kinds, defaults filled in; ValueError naming a bad entry."""
    names = [n for n, (axis, _) in WALL_NAMES.items() if axis < dim]
    chosen = {n: DEFAULT_WALLS[n] for n in names}
    for name, kind in (walls or {}).items():
        if name not in names:
            raise ValueError(f"walls: unknown wall {name!r} in {dim}D; the walls are {names}")
        if kind not in WALL_KINDS:
            raise ValueError(f"walls[{name!r}] = {kind!r}; choose one of {WALL_KINDS}")
        if kind == "lid" and name != "top":
            raise ValueError(f"walls[{name!r}] = 'lid': only the top wall can be the moving lid")
        chosen[name] = kind
    if lid_velocity != 0.0 and chosen["top"] != "lid":
        raise ValueError(f"lid_velocity = {lid_velocity} needs walls['top'] = 'lid' "
                         f"(top is {chosen['top']!r})")
    return chosen
