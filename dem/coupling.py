"""The one narrow interface through which anything outside the DEM acts on grains.

Per grain i the compiled integrator adds to Newton's law (paper eq. 4, 11)

    (m_i + added_mass_i) dv_i/dt = F_contact + m_i g + force_i
                                   - resistance_i (v_i - ref_velocity_i)

The resistance term is integrated implicitly (trapezoidal), so it stays
stable however stiff it is.  A provider (a fluid force model, a settling
damper) refreshes these arrays on its own clock through ``update``; between
refreshes they are held.  ``dem`` never asks what they mean.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class Coupling:
    """force (N, D) N, resistance (N,) kg/s, ref_velocity (N, D) m/s, added_mass (N,) kg."""
    force: np.ndarray
    resistance: np.ndarray
    ref_velocity: np.ndarray
    added_mass: np.ndarray

    @classmethod
    def zeros(cls, n: int, dimension: int = 2) -> "Coupling":
        return cls(np.zeros((n, dimension)), np.zeros(n), np.zeros((n, dimension)), np.zeros(n))


class CouplingProvider(Protocol):
    """Anything that sets the coupling arrays from the grain state.  One may also have a
    ``steady`` attribute: True while the arrays it set do not change with the state or the
    time, so that the engine does not ask again (dem.engine.Simulation.run)."""

    def update(self, sim, coupling: Coupling) -> None:
        """Fill ``coupling`` (in place) for the state of ``sim`` (a dem.Simulation)."""
        ...


class ViscousDamper:
    """Resistance towards rest, c = m / relaxation_time: settles a bed quickly (preparation)."""

    def __init__(self, relaxation_time: float):
        self.relaxation_time = relaxation_time

    def update(self, sim, coupling: Coupling) -> None:
        g = sim.grains
        coupling.resistance[:] = np.where(g.mobile, g.mass / self.relaxation_time, 0.0)
        coupling.ref_velocity[:] = 0.0
        coupling.force[:] = 0.0
        coupling.added_mass[:] = 0.0
