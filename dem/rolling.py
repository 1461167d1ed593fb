"""Rolling resistance models (dem.submodels, kind "rolling"; none: no rolling resistance).

"sds" is LAMMPS ``granular`` ``rolling sds`` (Luding 2008): the relative rolling velocity
v_r = R_eff (omega_i - omega_j) x n (m/s); the rolling displacement xi_r = int v_r dt; the
pseudo-force F_r = -k_r xi_r - gamma_r v_r, capped at mu_r |F_n| (xi_r rescaled to the cap),
gives the torque R_eff n x F_r to i and its opposite to j, and no force (dem.contacts applies
the slider).  In 2D v_r = R_eff (omega_i - omega_j) along t is a scalar, so xi_r needs no
frame correction and the torque is R_eff F_r about z; in 3D xi_r is a vector kept in the
tangent plane as the tangential one is (dem.submodels.slider3).  k_r and gamma_r are the
contact's tangential spring and dashpot (with Hertz k_t delta^{1/2} and gamma_t delta^{1/4};
our choice, LAMMPS leaves them to the user): the rolling mode is then no stiffer than the sliding one, so the time step of the
law is stable for it too.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from dem.submodels import SubModel, register


@njit(cache=True, inline="always")
def sds_cap(fn, c):
    """The cap mu_r |F_n| (N) of F_r = -k xi_r - g v_r."""
    return c[0] * abs(fn)


@register("rolling", "sds")
@dataclass(frozen=True)
class SDSRolling(SubModel):
    """Spring-dashpot-slider rolling resistance; rolling_friction: mu_r (-, > 0)."""
    rolling_friction: float
    history = 1
    cap = staticmethod(sds_cap)

    def __post_init__(self):
        if not self.rolling_friction > 0:
            self.fail("rolling_friction", "positive (no rolling resistance: rolling = 'none')")

    def coefficients(self) -> np.ndarray:
        return np.array([self.rolling_friction])
