"""Drag laws: the concentration-dependent hydrodynamic drag (eqs. 6-9) and Stokes drag (eq. 16).

Each law returns the *resistance* c_i (kg/s) such that F_drag = -c_i (v_i - u_i);
the DEM integrates it implicitly.  For the hydrodynamic law c_i depends on
|v_i - u_i| and is refreshed every coupling interval.

The laws are registered by their case-file name ([force_model] drag) in
:data:`DRAG_LAWS`.  A new drag law is one module and one registration, nothing
else: a class decorated ``@DRAG_LAWS.register("name")`` with

* ``name`` (its registered name) and ``uses_solid_fraction`` (whether it reads phi),
* ``resistance(vel, fluid_vel, phi, diameter, rho_f, mu, out)``: c_i (kg/s) into ``out``,
* ``force(vel, fluid_vel, phi, diameter, rho_f, mu)``: F_drag (N, D) in N (vel (N, D) m/s),
* ``from_case(case)`` (classmethod): the law of a validated case,

checking its own options where it is constructed: the :class:`DragLaw` Protocol, checked
at registration (a class that lacks a member is refused with a TypeError naming it).  The
case schema's choices, the ``hybrid models`` listing, the scene and ``hybrid advise`` then
know it (docs/decisions.md, "Registries").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numba import njit, prange

from dem.engine import THREADED_FROM
from dem.kernel_cache import one_and_all_threads
from dem.registry import Registry, check_choice


class DragLaw(Protocol):
    """What a drag law provides (module docstring); SI units, arrays of N grains.  A law
    whose resistance depends on nothing that changes in a run (the grains' diameters and the
    fluid only) may say so with a class attribute ``steady = True``: a model of it alone then
    sets the coupling once (hybrid.forces.model.FluidForces.steady)."""
    #: its registered name ([force_model] drag)
    name: str
    #: whether it reads the solid fraction phi (else phi is not computed for it)
    uses_solid_fraction: bool

    def resistance(self, vel, fluid_vel, phi, diameter, rho_f, mu, out) -> None:
        """c_i (kg/s) into ``out`` (N,), for vel, fluid_vel (N, D) m/s, phi (N,) -,
        diameter (N,) m, rho_f kg/m^3, mu Pa s: F_drag = -c_i (v_i - u_i)."""

    def force(self, vel, fluid_vel, phi, diameter, rho_f, mu) -> np.ndarray:
        """F_drag (N, D) in N."""

    @classmethod
    def from_case(cls, case) -> "DragLaw":
        """The law of a validated case, its options checked."""


#: drag laws by their case-file name ([force_model] drag)
DRAG_LAWS: Registry = Registry("drag law", DragLaw)
#: Cd form: the paper's eq. 6 as printed, or Dallavalle's square as used by Di Felice (1994).
CD_FORMS = ("paper", "dallavalle")
#: Logarithm in the voidage exponent, eq. 9 ("log10" is Di Felice's, 1994).
BETA_LOGS = ("log10", "ln")
#: Velocity in the particle Reynolds number, eq. 7 ("particle" = |v_i| as the paper writes).
REYNOLDS_VELOCITIES = ("particle", "relative")


@njit(cache=True)
def drag_coefficient(re, squared):
    """C_d = 0.63 + 4.8 / sqrt(Re) (eq. 6), squared for Dallavalle's form."""
    cd = 0.63 + 4.8 / math.sqrt(re)
    return cd * cd if squared else cd


@njit(cache=True)
def voidage_exponent(re, log10):
    """beta = 3.7 - 0.65 exp(-(1.5 - log Re)^2 / 2) (eq. 9)."""
    lg = math.log10(re) if log10 else math.log(re)
    return 3.7 - 0.65 * math.exp(-0.5 * (1.5 - lg) ** 2)


def _hydrodynamic_resistance(vel, fluid_vel, phi, diameter, rho_f, mu, squared, log10,
                             re_from_relative, re_min, min_voidage, out):
    """c_i = 1/2 C_d rho_f (pi d^2/4) eps^-beta |v - u|  (eq. 8), eps = 1 - phi.

    Re = rho_f d |v| / mu (eq. 7; |v - u| if re_from_relative), floored at re_min
    so that Re -> 0 gives a finite drag; eps is floored at min_voidage.  vel, fluid_vel
    (N, D) m/s with D = 2 or 3 components.  Each grain's c on its own: the threaded
    variant gives the same bits.
    """
    for i in prange(vel.shape[0]):
        w2 = 0.0
        v2 = 0.0
        for k in range(vel.shape[1]):
            wk = vel[i, k] - fluid_vel[i, k]
            w2 += wk * wk
            v2 += vel[i, k] ** 2
        w = math.sqrt(w2)
        speed = w if re_from_relative else math.sqrt(v2)
        re = max(rho_f * diameter[i] * speed / mu, re_min)
        eps = max(1.0 - phi[i], min_voidage)
        cd = drag_coefficient(re, squared)
        out[i] = 0.5 * cd * rho_f * 0.25 * math.pi * diameter[i] ** 2 \
            * eps ** (-voidage_exponent(re, log10)) * w


#: eq. 8 on one thread, and on all (a log, an exp and a power a grain: 15 ms a call for 10^5
#: grains on one thread), the latter from dem.engine.THREADED_FROM grains on
_RESISTANCE_LOOPS = one_and_all_threads(_hydrodynamic_resistance)


def hydrodynamic_resistance(vel, fluid_vel, phi, diameter, rho_f, mu, squared, log10,
                            re_from_relative, re_min, min_voidage, out):
    """See _hydrodynamic_resistance: on numba's threads from THREADED_FROM grains on."""
    loop = _RESISTANCE_LOOPS[vel.shape[0] >= THREADED_FROM]
    loop(vel, fluid_vel, phi, diameter, rho_f, mu, squared, log10, re_from_relative, re_min,
         min_voidage, out)


@DRAG_LAWS.register("hydrodynamic")
@dataclass(frozen=True)
class HydrodynamicDrag:
    """Concentration-dependent hydrodynamic drag of Di Felice (1994), paper eqs. 6-9.

    cd_form: "paper" (eq. 6 as printed) or "dallavalle" (squared);
    beta_log: "log10" or "ln" in eq. 9; reynolds_velocity: "particle" (|v_i|,
    eq. 7) or "relative" (|v_i - u_i|); re_min: floor of Re (-);
    min_voidage: floor of eps = 1 - phi (-), in (0, 1).
    """
    cd_form: str = "paper"
    beta_log: str = "log10"
    reynolds_velocity: str = "particle"
    re_min: float = 1e-3
    min_voidage: float = 0.05
    name = "hydrodynamic"
    uses_solid_fraction = True

    def __post_init__(self):
        check_choice("hydrodynamic drag: cd_form", self.cd_form, CD_FORMS)
        check_choice("hydrodynamic drag: beta_log", self.beta_log, BETA_LOGS)
        check_choice("hydrodynamic drag: reynolds_velocity", self.reynolds_velocity,
                     REYNOLDS_VELOCITIES)
        if not self.re_min > 0:
            raise ValueError(f"hydrodynamic drag: re_min = {self.re_min!r} must be positive")
        if not 0 < self.min_voidage < 1:
            raise ValueError(f"hydrodynamic drag: min_voidage = {self.min_voidage!r} must be "
                             f"in (0, 1)")

    @classmethod
    def from_case(cls, case):
        """The law of a case's [drag] section (its keys are this class's fields)."""
        return cls(**case.drag.to_dict())

    def resistance(self, vel, fluid_vel, phi, diameter, rho_f, mu, out):
        hydrodynamic_resistance(vel, fluid_vel, phi, diameter, rho_f, mu,
                                self.cd_form == "dallavalle", self.beta_log == "log10",
                                self.reynolds_velocity == "relative", self.re_min,
                                self.min_voidage, out)

    def force(self, vel, fluid_vel, phi, diameter, rho_f, mu):
        """Drag force (N,D) in N, for reports and tests."""
        c = np.empty(len(diameter))
        self.resistance(vel, fluid_vel, phi, diameter, rho_f, mu, c)
        return -c[:, None] * (vel - fluid_vel)


@DRAG_LAWS.register("stokes")
@dataclass(frozen=True)
class StokesDrag:
    """Stokes drag F = -3 pi mu d (v - u), eq. 16 (independent of phi)."""
    name = "stokes"
    uses_solid_fraction = False
    steady = True                   # c = 3 pi mu d: the diameters and the fluid only

    @classmethod
    def from_case(cls, case):
        """Stokes drag has no options."""
        return cls()

    def resistance(self, vel, fluid_vel, phi, diameter, rho_f, mu, out):
        out[:] = 3.0 * math.pi * mu * diameter

    def force(self, vel, fluid_vel, phi, diameter, rho_f, mu):
        return -(3.0 * math.pi * mu * diameter)[:, None] * (vel - fluid_vel)


#: grain Reynolds number above which Stokes drag fails: it errs by Oseen's correction 3/16 Re,
#: 19 % at Re = 1 (the advice's finite-Re section and the reference's choice of physics)
STOKES_RE_LIMIT = 1.0
#: Bracket of the terminal relative velocity search (m/s) and its bisection steps
#: (geometric: 2^-60 of 11 decades, far below any tolerance that matters here).
TERMINAL_BRACKET = (1e-9, 1e2)
TERMINAL_BISECTIONS = 60


def terminal_resistance(drag, phi, diameter, weight, rho_f, mu, drag_weight=1.0) -> np.ndarray:
    """Resistance c (kg/s) of each grain at its hindered terminal relative velocity w, where
    drag_weight c w = weight (N, the buoyant weight), for a drag law ``drag`` at solid
    fraction phi (-); diameter (m), rho_f (kg/m^3), mu (Pa s).  Bisection in log w (for a
    law whose c does not depend on w, as Stokes drag, every step finds the same c).  The laws
    read the speed |v - u| only, so w is passed as a velocity (0, -w) in the plane in 2D and
    3D alike."""
    n = len(phi)
    c = np.empty(n)
    rest = np.zeros((n, 2))
    lo, hi = np.full(n, TERMINAL_BRACKET[0]), np.full(n, TERMINAL_BRACKET[1])
    for _ in range(TERMINAL_BISECTIONS):
        w = np.sqrt(lo * hi)
        drag.resistance(np.column_stack([np.zeros(n), -w]), rest, phi, diameter, rho_f, mu, c)
        heavy = drag_weight * c * w < weight
        lo, hi = np.where(heavy, w, lo), np.where(heavy, hi, w)
    drag.resistance(np.column_stack([np.zeros(n), -np.sqrt(lo * hi)]), rest, phi, diameter,
                    rho_f, mu, c)
    return drag_weight * c
