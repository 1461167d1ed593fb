"""Added-mass laws (paper eqs. 10-12): C_m, so that the grain's inertia is m + C_m m_f.

:class:`AddedMass` is the part of a force model; its ``law`` names one of the
C_m laws registered by their case-file name ([force_model] added_mass) in
:data:`ADDED_MASS_LAWS`.  A new law is one module and one registration: a class
decorated ``@ADDED_MASS_LAWS.register("name")`` with ``uses_solid_fraction``
(whether C_m reads phi) and a static ``coefficient_of(phi, coefficient)`` giving
C_m (-) of each grain from its solid fraction phi (-, already capped at
AddedMass.max_solid_fraction) and the part's ``coefficient`` (the case's
added_mass_coefficient).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dem.registry import Registry, check_choice

#: C_m laws by their case-file name ([force_model] added_mass)
ADDED_MASS_LAWS: Registry = Registry("added-mass law")


@ADDED_MASS_LAWS.register("none")
class NoAddedMass:
    """C_m = 0."""
    uses_solid_fraction = False

    @staticmethod
    def coefficient_of(phi, coefficient):
        return np.zeros_like(phi)


@ADDED_MASS_LAWS.register("constant")
class ConstantAddedMass:
    """C_m = coefficient (0.5 in the paper's constant-C_m presets, eq. 10)."""
    uses_solid_fraction = False

    @staticmethod
    def coefficient_of(phi, coefficient):
        return np.full_like(phi, coefficient)


@ADDED_MASS_LAWS.register("paper")
class PaperAddedMass:
    """C_m = (1 + 2 phi)/(1 - phi), as the paper writes it for model 3 (sect. 3.3.2: Zuber's
    form without its 1/2)."""
    uses_solid_fraction = True

    @staticmethod
    def coefficient_of(phi, coefficient):
        return (1.0 + 2.0 * phi) / (1.0 - phi)


@ADDED_MASS_LAWS.register("zuber")
class ZuberAddedMass:
    """C_m = 1/2 (1 + 2 phi)/(1 - phi), Zuber's (1964) original."""
    uses_solid_fraction = True

    @staticmethod
    def coefficient_of(phi, coefficient):
        return 0.5 * PaperAddedMass.coefficient_of(phi, coefficient)


@dataclass(frozen=True)
class AddedMass:
    """law: a name in ADDED_MASS_LAWS; coefficient: C_m of the "constant" law (-, >= 0);
    max_solid_fraction: phi is capped here in the (1 - phi) denominators (-, in (0, 1))."""
    law: str = "none"
    coefficient: float = 0.5
    max_solid_fraction: float = 0.95

    def __post_init__(self):
        check_choice("added mass: law", self.law, ADDED_MASS_LAWS)
        if not self.coefficient >= 0:
            raise ValueError(f"added mass: coefficient = {self.coefficient!r} must be zero or "
                             f"positive")
        if not 0 < self.max_solid_fraction < 1:
            raise ValueError(f"added mass: max_solid_fraction = {self.max_solid_fraction!r} "
                             f"must be in (0, 1)")

    @classmethod
    def from_case(cls, force_model, law: str) -> "AddedMass":
        """The added mass of a case's [force_model] section (added_mass_coefficient), of
        ``law``: the section's added_mass resolved against the run's preset."""
        return cls(law, force_model.added_mass_coefficient)

    @property
    def uses_solid_fraction(self) -> bool:
        return ADDED_MASS_LAWS[self.law].uses_solid_fraction

    def coefficient_of(self, phi: np.ndarray) -> np.ndarray:
        """C_m for each grain (-)."""
        return ADDED_MASS_LAWS[self.law].coefficient_of(np.minimum(phi, self.max_solid_fraction),
                                                        self.coefficient)
