"""Rolling resistance models (dem.submodels, kind "rolling"; none: no rolling resistance).

"sds" is LAMMPS ``granular`` ``rolling sds`` (Luding 2008) in 2D: the relative rolling
velocity v_r = R_eff (omega_i - omega_j) (m/s, along t) is a scalar, so the rolling
displacement xi_r = int v_r dt needs no frame correction; the pseudo-force F_r = -k_r xi_r -
gamma_r v_r, capped at mu_r |F_n| (xi_r rescaled to the cap), gives the torque R_eff F_r to i
and -R_eff F_r to j and no force.  k_r and gamma_r are the contact's tangential spring and
dashpot (with Hertz k_t delta^{1/2} and gamma_t delta^{1/4}; our choice, LAMMPS leaves them to
the user): the rolling mode is then no stiffer than the sliding one, so the time step of the
law is stable for it too.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from dem.submodels import SubModel, register, slider


@njit(cache=True, inline="always")
def sds_torque(vr, xi, k, g, dt, fn, c):
    """F_r = -k xi_r - g v_r, capped at mu_r |F_n|."""
    return slider(vr, xi, k, g, dt, c[0] * abs(fn))


@register("rolling", "sds")
@dataclass(frozen=True)
class SDSRolling(SubModel):
    """Spring-dashpot-slider rolling resistance; friction: mu_r (-, > 0)."""
    friction: float
    history = 1
    torque = staticmethod(sds_torque)

    def __post_init__(self):
        if not self.friction > 0:
            self.fail("friction", "positive (no rolling resistance: no rolling model)")

    def coefficients(self) -> np.ndarray:
        return np.array([self.friction])
