"""Contact material: a contact law composed of sub-models by name (paper eqs. 1-2, Table 1).

The default composition is LAMMPS ``pair_style granular`` ``hertz/material E e nu damping
tsuji tangential mindlin``: for a contact of overlap delta (m)

    F_n = k_n delta^{3/2} - gamma_n delta^{1/4} d(delta)/dt            (eq. 1)
    F_t = min(|-k_t delta^{1/2} xi - gamma_t delta^{1/4} v_t|, mu |F_n|) (eq. 2)

with k_n = 4/3 sqrt(R_eff) E_eff, k_t = 8 sqrt(R_eff) G_eff,
gamma = alpha sqrt(m_eff k) (Table 1), alpha from the restitution by the normal model's
e -> alpha map (dem.normal).

:class:`Material` names one sub-model of each kind (``normal``, ``damping``, ``tangential``,
``rolling``; a case's [contact] section), registered in dem.submodels.SUB_MODELS, and holds
the coefficients they read by name (``SubModel.from_law``): the material's youngs_modulus,
poisson_ratio, restitution and friction, and those of the optional models:

- ``damping = "wet"``: the restitution of a collision in a liquid falls with
  its impact Stokes number St = m_eff v_n / (6 pi mu R_eff^2) (inertia over the
  lubrication force 6 pi mu R_eff^2 v / h of the closing gap; = rho_s v_n d / (9 mu) for a
  sphere on a plane), v_n the normal approach speed at first touch:
  e = e_dry exp(-dem.damping.WET_STOKES_SCALE / St) (Legendre et al. 2005) for St >= St_c
  (``critical_stokes``) and no rebound below (Gondret et al. 2002; Joseph et al. 2001); the
  contact's damping ratio is the alpha of that e by the same e -> alpha map as the dry law,
  and for e = 0 the critical damping (dem.normal.critical_damping: the least alpha whose
  overlap never closes).  The viscosity mu is a coefficient of the law
  (``restitution_viscosity``): the law knows no fluid.
- ``rolling = "sds"``: rolling resistance as LAMMPS ``granular`` ``rolling sds``, a
  spring-dashpot-slider on the relative rolling displacement whose torque is capped at
  mu_r |F_n| R_eff (``rolling_friction``; see dem.rolling).  ``rolling = "none"``: none.

A new sub-model is one class registered in its kind's table (dem.submodels), named by the
case; it reads its coefficients from the law by name, and touches neither this module (but
for a coefficient no model had) nor the loops (docs/contact.md).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Mapping

import numpy as np

# the built-in sub-models register themselves on import
import dem.damping  # noqa: F401
import dem.normal  # noqa: F401
import dem.rolling  # noqa: F401
import dem.tangential  # noqa: F401
from dem.registry import check_choice
from dem.submodels import KINDS, SUB_MODELS, ContactModel

#: the rolling choice of no rolling resistance (no rolling sub-model)
NO_ROLLING = "none"

__all__ = ["Material", "NO_ROLLING", "sub_model_choices"]


def sub_model_choices(kind: str) -> tuple[str, ...]:
    """The names a law may give for ``kind``: the registered models ("none" too for
    rolling, which is optional)."""
    names = SUB_MODELS[kind].names()
    return (NO_ROLLING, *names) if kind == "rolling" else names


@dataclass(frozen=True)
class Material:
    """One material for every grain, fixed grain and wall, and the contact law between them.

    youngs_modulus (Pa, > 0), poisson_ratio (-, in [0, 0.5)), restitution (-, normal,
    0 < e <= 1; the dry value e_dry with the wet model), friction (-, Coulomb mu^c, >= 0);
    normal, damping, tangential, rolling: the sub-model of each kind by its registered name
    (rolling "none": no rolling resistance); restitution_viscosity (Pa s: the mu of the wet
    model's St, > 0 when wet), critical_stokes (-, St_c of the wet model: no rebound below
    it, >= 0), rolling_friction (-, mu_r of the sds rolling model, > 0 when it is chosen).
    Each sub-model checks the coefficients it reads where it is built; the law builds them
    all at construction, so that a bad coefficient is refused here.
    """
    youngs_modulus: float
    poisson_ratio: float
    restitution: float
    friction: float
    normal: str = "hertz"
    damping: str = "tsuji"
    tangential: str = "mindlin"
    rolling: str = NO_ROLLING
    restitution_viscosity: float = 0.0
    critical_stokes: float = 10.0
    #: mu_r of the sds rolling model (the value of docs/sensitivity.md's study; LAMMPS has no
    #: default), read only with rolling = "sds"
    rolling_friction: float = 0.1

    def __post_init__(self):
        for name, ok, need in (("youngs_modulus", self.youngs_modulus > 0, "positive"),
                               ("poisson_ratio", 0 <= self.poisson_ratio < 0.5, "in [0, 0.5)"),
                               ("restitution", 0 < self.restitution <= 1, "in (0, 1]")):
            if not ok:
                raise ValueError(f"contact law: {name} = {getattr(self, name)!r} must be {need}")
        for kind in KINDS:
            check_choice(f"contact law: {kind}", getattr(self, kind), sub_model_choices(kind))
        self.contact_model()                     # each model checks its coefficients

    @classmethod
    def from_coefficients(cls, coefficients: Mapping) -> "Material":
        """The law of the coefficients named as its fields in ``coefficients`` (other keys
        ignored; a field with a default may be missing)."""
        return cls(**{f.name: coefficients[f.name] for f in fields(cls) if f.name in coefficients})

    @classmethod
    def from_case(cls, case) -> "Material":
        """The law of a validated case, its sections read by attribute (hybrid's Case, or a
        draft of one): the [contact] sub-models and coefficients, the [grains] material; the
        wet damping's viscosity is the [fluid] viscosity."""
        coefficients = {"restitution_viscosity": case.fluid.viscosity}
        for section in (case.grains, case.contact):
            coefficients.update({f.name: getattr(section, f.name) for f in fields(cls)
                                 if hasattr(section, f.name)})
        return cls.from_coefficients(coefficients)

    def _model(self, kind: str) -> type:
        return SUB_MODELS[kind][getattr(self, kind)]

    @property
    def alpha(self) -> float:
        """Damping ratio alpha of Table 1 (-): the normal model's for the restitution."""
        return self._model("normal").damping_ratio(self.restitution)

    @property
    def damping_table(self) -> np.ndarray:
        """The normal model's alpha at e = 0 .. 1 in uniform steps (the wet model's)."""
        return self._model("normal").damping_table()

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
        """The named sub-models, each built from this law's coefficients (rolling "none":
        None)."""
        return ContactModel(*(None if kind == "rolling" and self.rolling == NO_ROLLING
                              else self._model(kind).from_law(self) for kind in KINDS))

    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) (Pa)."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    def rayleigh_time(self, radius: float, density: float) -> float:
        """The time scale (s) dem.timestep limits dt by, for a grain of ``radius`` (m) and
        ``density`` (kg/m^3): the normal model's (Hertz: the Rayleigh wave time
        T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766))."""
        return self._model("normal").time_scale(self, radius, density)
