"""Contact material: Hertz normal and Mindlin tangential law (paper eqs. 1-2, Table 1).

The convention is that of LAMMPS ``granular`` ``hertz/material`` with Tsuji
damping: for a contact of overlap delta (m)

    F_n = k_n delta^{3/2} - gamma_n delta^{1/4} d(delta)/dt            (eq. 1)
    F_t = min(|-k_t delta^{1/2} xi - gamma_t delta^{1/4} v_t|, mu |F_n|) (eq. 2)

with k_n = 4/3 sqrt(R_eff) E_eff, k_t = 8 sqrt(R_eff) G_eff,
gamma = alpha sqrt(m_eff k) (Table 1).  With this damping the coefficient of
restitution depends on alpha only (not on impact speed), so the user gives the
restitution and alpha is found by solving the contact ODE once.

Contact laws are registered by the name a case file gives ([grains] contact_law)
in :data:`CONTACT_LAWS`; a law is a class built from its coefficients by name
(``from_coefficients``) that gives the compiled contact kernel its parameters
(``kernel_params``).  Only "hertz" (this module's :class:`Material`) exists: the
kernel of dem.contacts evaluates eqs. 1-2 inline, so a second law also needs its
pair force there (docs/decisions.md, "Registries").
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Mapping

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from dem.registry import Registry

#: contact laws by their case-file name ([grains] contact_law)
CONTACT_LAWS: Registry = Registry("contact law")


def restitution_of_damping(alpha: float) -> float:
    """Normal restitution of a Hertz + Tsuji-damped contact with damping ratio alpha.

    Integrates the dimensionless contact X'' = -X^{3/2} - alpha X^{1/4} X'
    from X=0, X'=1 until the overlap closes; returns -X'(end).  (Dimensionless
    because the scaling removes m_eff, k_n and the impact speed.)
    """
    def rhs(_t, s):
        x = max(s[0], 0.0)
        return [s[1], -x ** 1.5 - alpha * x ** 0.25 * s[1]]

    def closed(_t, s):
        return s[0]
    closed.terminal = True
    closed.direction = -1
    sol = solve_ivp(rhs, (0.0, 50.0), [0.0, 1.0], events=closed, rtol=1e-10, atol=1e-12,
                    first_step=1e-6)
    if len(sol.y_events[0]) == 0:      # overdamped: the overlap never closes
        return 0.0
    return float(-sol.y_events[0][0][1])


@lru_cache(maxsize=64)
def damping_for_restitution(restitution: float) -> float:
    """Damping ratio alpha (Table 1) that gives the normal restitution ``restitution``."""
    if restitution >= 1.0:
        return 0.0
    if restitution <= restitution_of_damping(5.0):
        raise ValueError(f"restitution {restitution} is too small: choose a value above 0.05")
    return brentq(lambda a: restitution_of_damping(a) - restitution, 0.0, 5.0, xtol=1e-12)


@CONTACT_LAWS.register("hertz")
@dataclass(frozen=True)
class Material:
    """One material for every grain, fixed grain and wall: the Hertz-Mindlin contact law.

    youngs_modulus (Pa, > 0), poisson_ratio (-, in [0, 0.5)), restitution (-, normal,
    0 < e <= 1), friction (-, Coulomb mu^c, >= 0).
    """
    youngs_modulus: float
    poisson_ratio: float
    restitution: float
    friction: float

    def __post_init__(self):
        for name, ok, need in (("youngs_modulus", self.youngs_modulus > 0, "positive"),
                               ("poisson_ratio", 0 <= self.poisson_ratio < 0.5, "in [0, 0.5)"),
                               ("restitution", 0 < self.restitution <= 1, "in (0, 1]"),
                               ("friction", self.friction >= 0, "zero or positive")):
            if not ok:
                raise ValueError(f"Hertz contact law: {name} = {getattr(self, name)!r} must be {need}")

    @classmethod
    def from_coefficients(cls, coefficients: Mapping) -> "Material":
        """The law of the coefficients named as its fields in ``coefficients`` (other keys ignored)."""
        return cls(**{f.name: coefficients[f.name] for f in fields(cls)})

    @property
    def alpha(self) -> float:
        """Damping ratio alpha of Table 1 (-)."""
        return damping_for_restitution(self.restitution)

    @property
    def e_eff(self) -> float:
        """E_eff of Table 1 for two grains of this material (Pa)."""
        nu = self.poisson_ratio
        return self.youngs_modulus / (2.0 * (1.0 - nu * nu))

    @property
    def g_eff(self) -> float:
        """G_eff of Table 1 for two grains of this material (Pa)."""
        nu = self.poisson_ratio
        return self.youngs_modulus / (4.0 * (1.0 + nu) * (2.0 - nu))

    def kernel_params(self) -> np.ndarray:
        """Flat parameter vector for the compiled contact kernel."""
        return np.array([self.e_eff, self.g_eff, self.alpha, self.friction], dtype=np.float64)

    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) (Pa)."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    def rayleigh_time(self, radius: float, density: float) -> float:
        """Rayleigh wave time of a grain, T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (s)."""
        nu = self.poisson_ratio
        return np.pi * radius * np.sqrt(density / self.shear_modulus()) / (0.1631 * nu + 0.8766)
