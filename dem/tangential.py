"""Tangential contact models (dem.submodels, kind "tangential")."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from dem.submodels import SubModel, register


@njit(cache=True, inline="always")
def mindlin_stiffness(r_eff, c):
    """k_t = 8 sqrt(R_eff) G_eff (N m^-3/2, Table 1)."""
    return 8.0 * math.sqrt(r_eff) * c[0]


@njit(cache=True, inline="always")
def coulomb_cap(fn, c):
    """Coulomb's cap mu |F_n| (N) of F_t = -k xi - g v_t (eq. 2)."""
    return c[1] * abs(fn)


@register("tangential", "mindlin")
@dataclass(frozen=True)
class MindlinTangential(SubModel):
    """Mindlin's tangential spring with history and a Coulomb cap (paper eq. 2):
    F_t = min(|-k_t delta^{1/2} xi - gamma_t delta^{1/4} v_t|, mu |F_n|) with Hertz.

    g_eff: the effective shear modulus G_eff (Pa, > 0); friction: Coulomb's mu (-, >= 0)."""
    g_eff: float
    friction: float
    history = 1
    stiffness = staticmethod(mindlin_stiffness)
    cap = staticmethod(coulomb_cap)

    def __post_init__(self):
        if not self.g_eff > 0:
            self.fail("g_eff", "positive")
        if not self.friction >= 0:
            self.fail("friction", "zero or positive")

    def coefficients(self) -> np.ndarray:
        return np.array([self.g_eff, self.friction])
