"""Fluid-velocity sources by their case-file name ([force_model] disturbance).

A source gives the disturbed fluid velocity u at the grains that the drag pulls
them towards (hybrid.forces.model.FluidForces calls it on its update clock).
"none" is still fluid (u = 0, no source object); "stokeslet" is the Stokeslet
superposition of eq. 13 (hybrid.forces.disturbance), "oseenlet" its finite-Reynolds-number
form, Oseen's far field of each grain (hybrid.forces.oseenlet).  The resolved reference
fluid (hybrid.reference) is a source too, chosen with ``--fluid reference``
rather than by the case's name, since it replaces whatever the case names.

A new source is one module and one registration: a class decorated
``@FLUID_VELOCITY_SOURCES.register("name")`` whose classmethod
``from_case(case)`` builds it from a validated case (or returns None for still
fluid), providing what FluidForces uses: ``schedule`` (an UpdateClock),
``updates``, ``fluid_velocity(pos, vel, diameter, u_prev, resistance, impulse)``,
``mark()``/``restore(mark)``, ``to_state()``/``from_state(state)``,
``report()`` and ``describe()``; it checks its own options where it is
constructed.
"""
from __future__ import annotations

from dem.registry import Registry

#: fluid-velocity sources by their case-file name ([force_model] disturbance)
FLUID_VELOCITY_SOURCES: Registry = Registry("fluid-velocity source")


@FLUID_VELOCITY_SOURCES.register("none")
class StillFluid:
    """No disturbance: the grains' drag is towards u = 0."""

    @classmethod
    def from_case(cls, case):
        """No source object: a force model without a disturbance."""
        return None
