"""Normal contact models: the elastic normal force and how the contact's springs and dashpots
scale with the overlap (dem.submodels, kind "normal")."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from dem.submodels import SubModel, register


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
