"""Normal contact models: the elastic normal force and how the contact's springs and dashpots
scale with the overlap (dem.submodels, kind "normal"), and what a contact law derives from it:
the Tsuji damping ratio of a restitution and the time scale of dt.

With Hertz's law and Tsuji's dashpot (gamma_n delta^{1/4}, gamma_n = alpha sqrt(m_eff k_n))
the coefficient of restitution depends on alpha only (not on impact speed), so the user
gives the restitution and alpha is found by solving the contact ODE once
(:func:`damping_for_restitution`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from dem.submodels import SubModel, register


#: points of the e -> alpha table of the wet damping model, uniform in e over [0, 1]
DAMPING_TABLE_POINTS = 1025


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


@lru_cache(maxsize=1)
def critical_damping() -> float:
    """The least damping ratio alpha whose contact overlap never closes: no rebound (e = 0).

    The Hertz + Tsuji analogue of critical damping (above it the overlap creeps back to
    zero without crossing it); found by bisection to 1e-4 (about 2.15).
    """
    lo, hi = 0.0, 5.0
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if restitution_of_damping(mid) == 0.0 else (mid, hi)
    return hi


@lru_cache(maxsize=1)
def damping_table() -> np.ndarray:
    """alpha at e = 0, 1/(n-1), .., 1 (n = DAMPING_TABLE_POINTS): the e -> alpha map of the
    wet damping model with Hertz, from e(alpha) at 97 damping ratios in [0,
    critical_damping()] (e(alpha) decreases), interpolated linearly.  At e = 0.05 .. 1 it
    agrees with damping_for_restitution to 1e-3 in alpha (tests/test_wet_contacts.py)."""
    alphas = np.linspace(0.0, critical_damping(), 97)
    es = np.array([restitution_of_damping(a) for a in alphas])
    return np.interp(np.linspace(0.0, 1.0, DAMPING_TABLE_POINTS), es[::-1], alphas[::-1])


def rayleigh_time(law, radius: float, density: float) -> float:
    """Rayleigh wave time of a grain of ``law``'s material (its shear modulus G and Poisson
    ratio nu), T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (s): the time scale of dt with
    Hertz contacts (dem.timestep)."""
    nu = law.poisson_ratio
    return np.pi * radius * np.sqrt(density / law.shear_modulus()) / (0.1631 * nu + 0.8766)


@njit(cache=True, inline="always")
def hertz_stiffness(r_eff, c):
    """k_n = 4/3 sqrt(R_eff) E_eff (N m^-3/2, Table 1)."""
    return 4.0 / 3.0 * math.sqrt(r_eff) * c[0]


@njit(cache=True, inline="always")
def hertz_force(delta, kn, c):
    """F_e = k_n delta^{3/2} (eq. 1); the spring and dashpot factors delta^{1/2}, delta^{1/4}."""
    sd = math.sqrt(delta)
    qd = math.sqrt(sd)
    return kn * delta * sd, sd, qd


@register("normal", "hertz")
@dataclass(frozen=True)
class HertzNormal(SubModel):
    """Hertz's law between spheres (paper eq. 1): F_e = 4/3 E_eff sqrt(R_eff) delta^{3/2}.

    e_eff: the effective modulus E_eff (Pa, > 0) of the two bodies."""
    e_eff: float
    stiffness = staticmethod(hertz_stiffness)
    force = staticmethod(hertz_force)
    damping_ratio = staticmethod(damping_for_restitution)
    damping_table = staticmethod(damping_table)
    time_scale = staticmethod(rayleigh_time)

    def __post_init__(self):
        if not self.e_eff > 0:
            self.fail("e_eff", "positive")

    def coefficients(self) -> np.ndarray:
        return np.array([self.e_eff])


def hertz_energy(delta, kn):
    """The elastic energy a Hertz contact stores at overlap ``delta`` (m) with stiffness k_n:
    the work of F_e = k_n delta^{3/2} from first touch, 2/5 k_n delta^{5/2} (J); for two
    spheres 8/15 E_eff sqrt(R_eff) delta^{5/2} (Johnson 1985, Contact Mechanics, sect. 4.2)."""
    return 0.4 * kn * np.asarray(delta, dtype=np.float64) ** 2.5


HertzNormal.energy = staticmethod(hertz_energy)
