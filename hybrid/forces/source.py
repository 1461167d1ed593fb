"""Fluid-velocity sources by their case-file name ([force_model] disturbance).

A source gives the disturbed fluid velocity u at the grains that the drag pulls
them towards (hybrid.forces.model.FluidForces calls it on its update clock).
"none" is still fluid (u = 0, no source object); "stokeslet" is the Stokeslet
superposition of eq. 13 (hybrid.forces.disturbance), "oseenlet" its finite-Reynolds-number
form, Oseen's far field of each grain (hybrid.forces.oseenlet).  The resolved reference
fluid (hybrid.core.reference) is a source too, chosen with ``--fluid reference``
rather than by the case's name, since it replaces whatever the case names.

A new source is one module and one registration: a class decorated
``@FLUID_VELOCITY_SOURCES.register("name")`` whose classmethod
``from_case(case)`` builds it from a validated case (or returns None for still
fluid), providing what FluidForces uses: ``schedule`` (an UpdateClock),
``updates``, ``fluid_velocity(pos, vel, diameter, u_prev, resistance, impulse)``,
``mark()``/``restore(mark)``, ``to_state()``/``from_state(state)``,
``report()`` and ``describe()`` (the :class:`FluidVelocitySource` Protocol); it checks
its own options where it is constructed.  The registry checks a class for ``from_case`` at
registration (:class:`SourceFactory`); :func:`build` checks what it builds for the rest
(a source's clock and counters are set up by its constructor, not class attributes).
"""
from __future__ import annotations

from typing import Any, Protocol

from dem.registry import Registry, missing_members


class FluidVelocitySource(Protocol):
    """What FluidForces uses of a source (SI units; positions m, velocities m/s)."""
    #: the clock of its updates (hybrid.forces.update_clock.UpdateClock)
    schedule: Any
    #: how many times u was computed
    updates: int

    def fluid_velocity(self, pos, vel, diameter, u_prev, resistance=None, impulse=None):
        """u (N, D) m/s at the grains, from their positions, velocities, diameters, the
        last u, the drag resistance c_i (kg/s) and the impulse of this interval."""

    def mark(self) -> dict:
        """What :meth:`restore` needs to undo a rejected interval."""

    def restore(self, mark: dict) -> None:
        """Return to the state of ``mark``."""

    def to_state(self) -> dict:
        """Its state for a checkpoint."""

    def from_state(self, state: dict) -> None:
        """Resume from a checkpoint's state."""

    def report(self) -> dict:
        """Its numbers for summary.json."""

    def describe(self) -> str:
        """One line for the run's header."""


class SourceFactory(Protocol):
    """What is registered: a class whose ``from_case`` builds the source of a validated
    case (None: still fluid)."""

    @classmethod
    def from_case(cls, case) -> FluidVelocitySource | None:
        """The source of ``case``, its options checked."""


#: fluid-velocity sources by their case-file name ([force_model] disturbance)
FLUID_VELOCITY_SOURCES: Registry = Registry("fluid-velocity source", SourceFactory)


def build(name: str, case) -> FluidVelocitySource | None:
    """The source registered under ``name``, built from ``case``; TypeError naming what it
    lacks if it is not a FluidVelocitySource."""
    source = FLUID_VELOCITY_SOURCES[name].from_case(case)
    missing = [] if source is None else missing_members(source, FluidVelocitySource)
    if missing:
        raise TypeError(f"fluid-velocity source {name!r} built {type(source).__name__}, which "
                        f"lacks {', '.join(missing)}: what a source provides is "
                        f"{__name__}.FluidVelocitySource")
    return source


@FLUID_VELOCITY_SOURCES.register("none")
class StillFluid:
    """No disturbance: the grains' drag is towards u = 0."""

    @classmethod
    def from_case(cls, case):
        """No source object: a force model without a disturbance."""
        return None
