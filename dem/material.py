"""Contact material: Hertz normal and Mindlin tangential law (paper eqs. 1-2, Table 1).

The convention is that of LAMMPS ``granular`` ``hertz/material`` with Tsuji
damping: for a contact of overlap delta (m)

    F_n = k_n delta^{3/2} - gamma_n delta^{1/4} d(delta)/dt            (eq. 1)
    F_t = min(|-k_t delta^{1/2} xi - gamma_t delta^{1/4} v_t|, mu |F_n|) (eq. 2)

with k_n = 4/3 sqrt(R_eff) E_eff, k_t = 8 sqrt(R_eff) G_eff,
gamma = alpha sqrt(m_eff k) (Table 1).  With this damping the coefficient of
restitution depends on alpha only (not on impact speed), so the user gives the
restitution and alpha is found by solving the contact ODE once.

Two options extend the law, both off by default (the law is then exactly eqs. 1-2):

- ``restitution_model = "wet"``: the restitution of a collision in a liquid falls with
  its impact Stokes number St = m_eff v_n / (6 pi mu R_eff^2) (inertia over the
  lubrication force 6 pi mu R_eff^2 v / h of the closing gap; = rho_s v_n d / (9 mu) for a
  sphere on a plane), v_n the normal approach speed at first touch:
  e = e_dry exp(-WET_STOKES_SCALE / St) (Legendre et al. 2005) for St >= St_c and no
  rebound below (Gondret et al. 2002; Joseph et al. 2001); the contact's damping ratio is
  the alpha of that e by the same e -> alpha map as the dry law, and for e = 0 the
  critical damping (:func:`critical_damping`: the least alpha whose overlap never
  closes).  The viscosity mu is a coefficient of the law (``restitution_viscosity``): the
  law knows no fluid.
- ``rolling_friction = mu_r > 0``: rolling resistance as LAMMPS ``granular`` ``rolling
  sds``, a spring-dashpot-slider on the relative rolling displacement whose torque is
  capped at mu_r |F_n| R_eff (see dem.rolling).

Contact laws are registered by the name a case file gives ([grains] contact_law) in
:data:`CONTACT_LAWS`.  A law is a class built from its coefficients by name
(``from_coefficients``), checking them, that composes sub-models of dem.submodels
(``contact_model()``: a normal, damping, tangential and optional rolling model, whose
compiled functions dem.contacts builds the contact loops from) and gives the time scale
dem.timestep limits dt by (``rayleigh_time(radius, density)``).  This module's
:class:`Material` ("hertz") composes Hertz normal, Tsuji or wet damping, Mindlin tangential
and, with rolling friction, the sds rolling model; a law of other sub-models is one class
registered in CONTACT_LAWS (docs/decisions.md, "Registries"), a new sub-model one class
registered in its kind's table (dem.submodels), and neither touches the loops.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Mapping

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from dem.damping import WET_STOKES_SCALE, TsujiDamping, WetDamping
from dem.normal import HertzNormal
from dem.registry import Registry, check_choice
from dem.rolling import SDSRolling
from dem.submodels import ContactModel
from dem.tangential import MindlinTangential

#: contact laws by their case-file name ([grains] contact_law)
CONTACT_LAWS: Registry = Registry("contact law")

#: the restitution models: "dry", one e for every collision; "wet", e of the impact St
RESTITUTION_MODELS = ("dry", "wet")

#: points of the e -> alpha table of the wet law, uniform in e over [0, 1]
DAMPING_TABLE_POINTS = 1025

__all__ = ["CONTACT_LAWS", "RESTITUTION_MODELS", "WET_STOKES_SCALE", "DAMPING_TABLE_POINTS",
           "Material", "critical_damping", "damping_for_restitution", "damping_table",
           "restitution_of_damping"]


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
    wet law, from e(alpha) at 97 damping ratios in [0, critical_damping()] (e(alpha)
    decreases), interpolated linearly.  At e = 0.05 .. 1 it agrees with
    damping_for_restitution to 1e-3 in alpha (tests/test_wet_contacts.py)."""
    alphas = np.linspace(0.0, critical_damping(), 97)
    es = np.array([restitution_of_damping(a) for a in alphas])
    return np.interp(np.linspace(0.0, 1.0, DAMPING_TABLE_POINTS), es[::-1], alphas[::-1])


@CONTACT_LAWS.register("hertz")
@dataclass(frozen=True)
class Material:
    """One material for every grain, fixed grain and wall: the Hertz-Mindlin contact law.

    youngs_modulus (Pa, > 0), poisson_ratio (-, in [0, 0.5)), restitution (-, normal,
    0 < e <= 1; the dry value e_dry with the wet model), friction (-, Coulomb mu^c, >= 0);
    restitution_model ("dry" or "wet", see the module docstring), restitution_viscosity
    (Pa s: the mu of the wet model's St, > 0 when wet), critical_stokes (-, St_c of the wet
    model: no rebound below it, >= 0), rolling_friction (-, mu_r of the rolling
    resistance, >= 0; 0: none).
    """
    youngs_modulus: float
    poisson_ratio: float
    restitution: float
    friction: float
    restitution_model: str = "dry"
    restitution_viscosity: float = 0.0
    critical_stokes: float = 10.0
    rolling_friction: float = 0.0

    def __post_init__(self):
        for name, ok, need in (("youngs_modulus", self.youngs_modulus > 0, "positive"),
                               ("poisson_ratio", 0 <= self.poisson_ratio < 0.5, "in [0, 0.5)"),
                               ("restitution", 0 < self.restitution <= 1, "in (0, 1]"),
                               ("friction", self.friction >= 0, "zero or positive"),
                               ("restitution_viscosity", self.restitution_viscosity >= 0,
                                "zero or positive"),
                               ("critical_stokes", self.critical_stokes >= 0, "zero or positive"),
                               ("rolling_friction", self.rolling_friction >= 0,
                                "zero or positive")):
            if not ok:
                raise ValueError(f"Hertz contact law: {name} = {getattr(self, name)!r} must be {need}")
        check_choice("Hertz contact law: restitution_model", self.restitution_model,
                     RESTITUTION_MODELS)
        if self.restitution_model == "wet" and not self.restitution_viscosity > 0:
            raise ValueError("Hertz contact law: restitution_model = 'wet' needs the liquid's "
                             "viscosity: set restitution_viscosity (Pa s) to a positive value")

    @classmethod
    def from_coefficients(cls, coefficients: Mapping) -> "Material":
        """The law of the coefficients named as its fields in ``coefficients`` (other keys
        ignored; a field with a default may be missing)."""
        return cls(**{f.name: coefficients[f.name] for f in fields(cls) if f.name in coefficients})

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

    def contact_model(self) -> ContactModel:
        """Hertz normal (E_eff), Tsuji damping (alpha) or, wet, the wet model (alpha, the
        viscosity, St_c, e_dry and the e -> alpha table), Mindlin tangential (G_eff, mu) and,
        with rolling friction, the sds rolling model (mu_r)."""
        if self.restitution_model == "wet":
            damping = WetDamping(self.alpha, self.restitution_viscosity, self.critical_stokes,
                                 self.restitution, damping_table())
        else:
            damping = TsujiDamping(self.alpha)
        rolling = SDSRolling(self.rolling_friction) if self.rolling_friction > 0 else None
        return ContactModel(HertzNormal(self.e_eff), damping,
                            MindlinTangential(self.g_eff, self.friction), rolling)

    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) (Pa)."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    def rayleigh_time(self, radius: float, density: float) -> float:
        """Rayleigh wave time of a grain, T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (s)."""
        nu = self.poisson_ratio
        return np.pi * radius * np.sqrt(density / self.shear_modulus()) / (0.1631 * nu + 0.8766)
