"""Damping models: the dashpots of a contact (dem.submodels, kind "damping").

Both are the Tsuji form of Table 1: gamma = alpha sqrt(m_eff k) for a spring of stiffness k,
acting as gamma s_g v with the normal model's dashpot factor s_g (delta^{1/4} for Hertz, so
that with Hertz the restitution depends on alpha only, not on the impact speed; 1 for a linear
spring, a viscous dashpot of damping ratio alpha / 2).  The contact law gives alpha, from its
restitution by its normal model's e -> alpha map (``damping_ratio``; dem.normal for Hertz).

- "tsuji": one alpha for every collision.
- "wet": the normal alpha of each collision follows its impact Stokes number St =
  m_eff v_n / (6 pi mu R_eff^2), v_n the approach speed at first touch (kept as the model's
  history entry): that of e = e_dry exp(-WET_STOKES_SCALE / St) (Legendre et al. 2005),
  read from the law's e -> alpha table, and below St_c (no rebound) the table's alpha at
  e = 0.  The tangential dashpot keeps the dry alpha.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from dem.submodels import SubModel, register

#: Legendre et al. (2005)'s fit of wet restitution, e / e_dry = exp(-WET_STOKES_SCALE / St)
WET_STOKES_SCALE = 35.0

#: approach speed (m/s) recorded for a contact that starts with no approach (St ~ 0)
TINY_APPROACH = 1e-30


@njit(cache=True, inline="always")
def tsuji_coefficient(m_eff, k, c):
    """gamma = alpha sqrt(m_eff k) (Table 1)."""
    return c[0] * math.sqrt(m_eff * k)


@njit(cache=True, inline="always")
def tsuji_normal(vn, h, gn, r_eff, m_eff, kn, c):
    """The pair's gamma_n, always; no history."""
    return gn, h


@njit(cache=True, inline="always")
def wet_alpha(stokes, c):
    """Damping ratio alpha of a wet collision of impact Stokes number ``stokes``: that of
    e = e_dry exp(-WET_STOKES_SCALE / St), interpolated in the e -> alpha table c[4:] (alpha at
    e = 0 .. 1, uniform in e); at St < St_c (no rebound) the table's alpha at e = 0."""
    table = c[4:]
    if stokes < c[2] or stokes <= 0.0:
        return table[0]
    x = c[3] * math.exp(-WET_STOKES_SCALE / stokes) * (table.shape[0] - 1)
    s = min(int(x), table.shape[0] - 2)
    f = x - s
    return table[s] * (1.0 - f) + table[s + 1] * f


@njit(cache=True, inline="always")
def wet_normal(vn, h, gn, r_eff, m_eff, kn, c):
    """gamma_n of the collision's impact St times sqrt(m_eff k_n); h: the approach speed at
    first touch (m/s), recorded as -v_n when 0."""
    if h == 0.0:
        h = max(-vn, TINY_APPROACH)
    stokes_per_speed = m_eff / (6.0 * math.pi * c[1] * r_eff * r_eff)
    return wet_alpha(h * stokes_per_speed, c) * math.sqrt(m_eff * kn), h


@register("damping", "tsuji")
@dataclass(frozen=True)
class TsujiDamping(SubModel):
    """gamma = alpha sqrt(m_eff k), alpha (-, >= 0) for every collision."""
    alpha: float
    coefficient = staticmethod(tsuji_coefficient)
    normal = staticmethod(tsuji_normal)

    def __post_init__(self):
        if not self.alpha >= 0:
            self.fail("alpha", "zero or positive")

    def coefficients(self) -> np.ndarray:
        return np.array([self.alpha])


@register("damping", "wet")
@dataclass(frozen=True)
class WetDamping(SubModel):
    """Tsuji damping whose normal alpha follows the impact Stokes number (module docstring).

    alpha: the dry alpha (-, >= 0; the tangential dashpot's); restitution_viscosity: the
    liquid's mu (Pa s, > 0); critical_stokes: St_c (-, >= 0); restitution: e_dry (-, in (0,
    1]); damping_table: alpha at e = 0 .. 1 in uniform steps (at least 2 points, finite,
    >= 0; the normal model's)."""
    alpha: float
    restitution_viscosity: float
    critical_stokes: float
    restitution: float
    damping_table: np.ndarray = field(repr=False)
    history = 1
    coefficient = staticmethod(tsuji_coefficient)
    normal = staticmethod(wet_normal)

    def __post_init__(self):
        for name, ok, need in (("alpha", self.alpha >= 0, "zero or positive"),
                               ("restitution_viscosity", self.restitution_viscosity > 0,
                                "positive: the liquid's viscosity mu (Pa s) of the impact "
                                "Stokes number (a case takes its [fluid] viscosity)"),
                               ("critical_stokes", self.critical_stokes >= 0, "zero or positive"),
                               ("restitution", 0 < self.restitution <= 1, "in (0, 1]")):
            if not ok:
                self.fail(name, need)
        table = np.asarray(self.damping_table)
        if table.ndim != 1 or len(table) < 2 or not np.all(np.isfinite(table) & (table >= 0)):
            raise ValueError("wet damping model: damping_table must hold at least 2 finite "
                             "alphas >= 0")

    def coefficients(self) -> np.ndarray:
        return np.concatenate([[self.alpha, self.restitution_viscosity, self.critical_stokes,
                                self.restitution], self.damping_table])
