"""Grain state: flat numpy arrays, one row per grain (SI units)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def sphere_mass(radius: np.ndarray, density: float) -> np.ndarray:
    """Mass of a sphere, rho 4/3 pi r^3 (kg): grains move in the plane but are spheres."""
    return density * 4.0 / 3.0 * np.pi * np.asarray(radius) ** 3


@dataclass
class Grains:
    """Positions and velocities of every grain, mobile and fixed.

    pos (N, D) m, vel (N, D) m/s in a scene of dimension D = 2 or 3 (x, y in 2D; x, y, z
    in 3D, y up in both), omega rad/s (N,) about z in 2D and (N, 3) in 3D, radius (N,) m,
    mass (N,) kg, inertia (N,) kg m^2 (sphere, 2/5 m r^2), fixed (N,) uint8.
    Fixed grains are never pushed: they move with their prescribed ``vel``
    (zero for the bumpy base, downwards for the compression wall).
    """
    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    fixed: np.ndarray

    @classmethod
    def create(cls, pos, radius, density: float, fixed=None, vel=None) -> "Grains":
        """Grains at rest (or moving at ``vel``) at ``pos`` (N, D) m, D = 2 or 3 (a flat
        sequence: 2D points)."""
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        pos = pos if pos.ndim == 2 else pos.reshape(-1, 2)
        n, dim = pos.shape
        if dim not in (2, 3):
            raise ValueError(f"grain positions of shape {pos.shape}: each needs 2 or 3 "
                             f"coordinates")
        radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,)).copy()
        mass = sphere_mass(radius, density)
        return cls(
            pos=pos.copy(),
            vel=(np.zeros((n, dim)) if vel is None
                 else np.array(vel, dtype=np.float64).reshape(n, dim)),
            omega=np.zeros(n) if dim == 2 else np.zeros((n, 3)),
            radius=radius,
            mass=mass,
            inertia=0.4 * mass * radius ** 2,
            fixed=np.zeros(n, np.uint8) if fixed is None else np.asarray(fixed, dtype=np.uint8).copy(),
        )

    @property
    def count(self) -> int:
        return len(self.radius)

    @property
    def dimension(self) -> int:
        """D, 2 or 3: the number of coordinates of a position."""
        return self.pos.shape[1]

    @property
    def mobile(self) -> np.ndarray:
        """Boolean mask of the grains that move under forces."""
        return self.fixed == 0

    def select(self, mask) -> "Grains":
        """A new Grains holding the rows where ``mask`` is true (copies)."""
        return Grains(*(np.array(getattr(self, f)[mask]) for f in
                        ("pos", "vel", "omega", "radius", "mass", "inertia", "fixed")))

    @staticmethod
    def concatenate(parts: list["Grains"]) -> "Grains":
        return Grains(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                        ("pos", "vel", "omega", "radius", "mass", "inertia", "fixed")))

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy of the mobile grains (J)."""
        m = self.mobile
        spin2 = self.omega[m] ** 2
        if spin2.ndim == 2:             # 3D: |omega|^2
            spin2 = np.sum(spin2, axis=1)
        return float(0.5 * np.sum(self.mass[m] * np.sum(self.vel[m] ** 2, axis=1))
                     + 0.5 * np.sum(self.inertia[m] * spin2))
