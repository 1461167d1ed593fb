"""A fluid force model: drag + added mass + neighbour disturbance + buoyancy (paper Table 2).

:class:`FluidForces` is the dem coupling provider.  Each refresh it computes,
for the mobile grains, the local solid fraction (eq. 3), the disturbed fluid
velocity u (on its own clock, from a fluid-velocity source: the Stokeslet
superposition of eq. 13, or the resolved reference fluid of fluid_ref), the drag resistance (eqs. 8 or 16,
times the drag weight of sect. 5.2), the added mass C_m m_f (eq. 11) and the
buoyancy -m_f g (eqs. 5, 12, 15, 17 with g the gravity vector).  Positions, velocities and
forces are (N, D), D = pos.shape[1] = 2 or 3 ([scene] dimension; docs/forces3d.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dem.coupling import Coupling
from hybrid.forces.added_mass import AddedMass
from hybrid.forces.disturbance import StokesletDisturbance
from hybrid.forces.drag import HydrodynamicDrag, StokesDrag, terminal_resistance
from hybrid.forces.solid_fraction import SolidFraction
from hybrid.forces.update_clock import HoldRejected, hold_stability_limit

#: the shortest disturbance interval, in coupling intervals: a redo must start after the
#: state it returns to, which is marked one coupling interval after an accepted update
MIN_INTERVAL_CHUNKS = 2
#: eq. 3 is not re-evaluated while no mobile grain has moved this many (smallest) diameters
#: since it last was: the box window's phi can then differ only where a centre sits within
#: that distance of a window edge, the smooth window's by ~that fraction of one grain.  A pile
#: at rest (0.6-1.5 s of the paper run) then skips its ~4500 evaluations (0.1 ms each)
SOLID_FRACTION_REUSE_DISPLACEMENT = 1e-3

class Preset(NamedTuple):
    """One force model of paper Table 2, as the registered names of its three parts."""
    drag: str            # a name in DRAG_LAWS
    added_mass: str      # a name in ADDED_MASS_LAWS
    disturbance: str     # a name in FLUID_VELOCITY_SOURCES


#: Paper Table 2, the one home of the preset force models: every module that lists, checks
#: or describes the models reads it (their numbers, "1-6", come from here).
PRESETS: dict[int, Preset] = {
    1: Preset("hydrodynamic", "none", "none"),
    2: Preset("hydrodynamic", "constant", "none"),
    3: Preset("hydrodynamic", "paper", "none"),
    4: Preset("hydrodynamic", "constant", "stokeslet"),
    5: Preset("stokes", "none", "none"),
    6: Preset("stokes", "constant", "stokeslet"),
}


def parts_of(number: int, overrides) -> Preset:
    """The parts a case runs: preset ``number``'s, each replaced by its [force_model]
    override (``overrides``: the case's force_model section; "preset": the preset's own)."""
    chosen = {part: getattr(overrides, part) for part in Preset._fields}
    return Preset(**{part: name if chosen[part] == "preset" else chosen[part]
                     for part, name in PRESETS[number]._asdict().items()})


def preset_number(parts: Preset) -> int | None:
    """The number of the preset (paper Table 2) with exactly these parts, None for none."""
    return next((number for number, preset in PRESETS.items() if preset == parts), None)


def composition(parts: Preset) -> str:
    """Parts in words, e.g. "stokes drag, no added mass, Stokeslet disturbance": the name of
    a composition that is no preset (an advised or hand-made configuration)."""
    return (f"{parts.drag} drag, "
            + ("no added mass" if parts.added_mass == "none" else f"added mass {parts.added_mass}")
            + (", no disturbance" if parts.disturbance == "none"
               else f", {parts.disturbance.capitalize()} disturbance"))


def run_name(parts: Preset) -> str:
    """How figures and reports name a run of these parts: "model N" for preset N, else the
    composition (a run of ``--model auto``'s advice keeps [run] model = 4 only as the preset
    its overrides start from: it is not model 4)."""
    number = preset_number(parts)
    return composition(parts) if number is None else f"model {number}"


def presets_with(drag: str | None = None, added_mass: str | None = None,
                 disturbance: str | None = None, disturbed: bool | None = None) -> tuple[int, ...]:
    """The preset numbers whose parts are those named (None: any); disturbed: with a
    fluid-velocity source other than "none" (True) or without one (False)."""
    return tuple(k for k, p in PRESETS.items()
                 if drag in (None, p.drag) and added_mass in (None, p.added_mass)
                 and disturbance in (None, p.disturbance)
                 and disturbed in (None, p.disturbance != "none"))


def numbers_text(numbers=None, through: str = "-", between: str = ", ") -> str:
    """Model numbers as a reader writes them (default: all presets): a run of three or more
    as "1-6" (``through`` between its ends), others as "5, 6" (``between`` them)."""
    numbers = sorted(PRESETS if numbers is None else numbers)
    if len(numbers) >= 3 and numbers == list(range(numbers[0], numbers[-1] + 1)):
        return f"{numbers[0]}{through}{numbers[-1]}"
    return between.join(map(str, numbers))


def models_text(numbers, between: str = ", ") -> str:
    """ "model 4", "models 5, 6", "models 1-4": the numbers with their noun."""
    return ("model " if len(numbers) == 1 else "models ") + numbers_text(numbers, between=between)


@dataclass
class ForceModel:
    """The three composable parts and the drag weight (-) of paper sect. 5.2."""
    drag: HydrodynamicDrag | StokesDrag                 # or any law of DRAG_LAWS
    added_mass: AddedMass
    disturbance: StokesletDisturbance | None = None     # or any fluid-velocity source
    drag_weight: float = 1.0

    def describe(self) -> str:
        parts = [f"drag={self.drag.name}"]
        if self.drag_weight != 1.0:
            parts.append(f"drag_weight={self.drag_weight:g}")
        am = self.added_mass
        parts.append("added_mass=" + (f"constant({am.coefficient:g})" if am.law == "constant" else am.law))
        d = self.disturbance
        parts.append("disturbance=" + ("none" if d is None else d.describe()))
        return ", ".join(parts)


@dataclass
class FluidState:
    """What the fluid model last computed for the mobile grains: phi (-), u (m/s)."""
    solid_fraction: np.ndarray
    fluid_velocity: np.ndarray


class FluidForces:
    """dem coupling provider for a ForceModel in a still fluid.

    fluid_density (kg/m^3), viscosity (Pa s); solid_fraction_interval (s):
    eq. 3 is re-evaluated on this clock (grains move a tiny fraction of the
    10 d window in it) unless no grain has moved SOLID_FRACTION_REUSE_DISPLACEMENT since,
    the drag every coupling interval; solid_fraction_rule: eq. 3's
    definitions (self term, window).
    """

    def __init__(self, model: ForceModel, fluid_density: float, viscosity: float,
                 solid_fraction_interval: float = 2e-4, sample_interval: float = math.inf,
                 solid_fraction_rule: SolidFraction = SolidFraction()):
        self.model = model
        self.solid_fraction_rule = solid_fraction_rule
        self.rho_f = float(fluid_density)
        self.mu = float(viscosity)
        self.solid_fraction_interval = float(solid_fraction_interval)
        #: disturbance updates fall on every multiple of this (s): the driver's output
        #: times, so that a rejected interval is redone without undoing an output
        self.sample_interval = float(sample_interval)
        self._next_disturbance = 0.0
        self._last_disturbance = 0.0
        self._next_phi = 0.0
        self._phi_at: np.ndarray | None = None      # positions (m) eq. 3 was last evaluated at
        self._sel = None
        self._buoyancy: np.ndarray | None = None     # (N, D) N, the mobile grains' buoyancy
        self.state: FluidState | None = None
        #: True after an accepted disturbance update: the driver should mark the state
        self.mark_due = False
        self._fresh = False         # an update has set the arrays for the current selection
        self._hold_limit, self._hold_limit_key = math.inf, None

    def _selection(self, grains):
        """The mobile rows: a slice when they lead the arrays (the usual layout), else indices."""
        if self._sel is None:
            idx = np.flatnonzero(grains.mobile)
            n = len(idx)
            self._sel = slice(0, n) if n and idx[-1] == n - 1 else idx
            d = 2.0 * grains.radius[self._sel]
            self._d = d
            self._fluid_mass = self.rho_f * np.pi / 6.0 * d ** 3
            self._counted = np.ones(len(d), np.uint8)
            self._c = np.zeros(len(d))
        return self._sel

    def select_mobile(self, grains) -> None:
        """Take up grains that turned mobile (a discharge, hybrid.core.discharge): the selection
        and its per-grain arrays anew; the fluid state keeps its rows (the old mobile rows lead
        the new ones), phi and u zero on the new; eq. 3 evaluated again at the next refresh."""
        old = self.state
        self._sel = self._buoyancy = self._phi_at = None
        self._fresh = False
        self._next_phi = 0.0
        self._selection(grains)
        n = len(self._d)
        if old is not None:
            k = len(old.solid_fraction)
            self.state = FluidState(np.zeros(n), np.zeros((n, old.fluid_velocity.shape[1])))
            self.state.solid_fraction[:k] = old.solid_fraction
            self.state.fluid_velocity[:k] = old.fluid_velocity

    @property
    def steady(self) -> bool:
        """The coupling arrays do not change with the state or the time (a steady drag law,
        dem.coupling.CouplingProvider.steady, no added mass, no disturbance: model 5) and an
        update has set them for the current selection: the engine need not ask again."""
        m = self.model
        return (self._fresh and m.disturbance is None and m.added_mass.law == "none"
                and getattr(m.drag, "steady", False))

    def update(self, sim, coupling: Coupling) -> None:
        g = sim.grains
        m = self._selection(g)
        pos, vel, d = g.pos[m], g.vel[m], self._d
        n = len(d)
        model = self.model
        st = self.state
        if st is None:
            st = self.state = FluidState(np.zeros(n), np.zeros(pos.shape))
        half = 0.5 * sim.dt
        needs_phi = model.drag.uses_solid_fraction or model.added_mass.uses_solid_fraction
        if needs_phi and sim.time >= self._next_phi - half:
            if self._phi_at is None or (np.abs(pos - self._phi_at).max(initial=0.0)
                                        > SOLID_FRACTION_REUSE_DISPLACEMENT * float(d.min())):
                st.solid_fraction = self.solid_fraction_rule.of(pos, d, self._counted)
                self._phi_at = np.array(pos, copy=True)
            self._next_phi = sim.time + self.solid_fraction_interval
        dist = model.disturbance
        if dist is not None and sim.time >= self._next_disturbance - half:
            self._update_disturbance(sim, dist, pos, vel, d, m)
        c = self._c
        model.drag.resistance(vel, st.fluid_velocity, st.solid_fraction, d, self.rho_f, self.mu, c)
        c *= model.drag_weight
        coupling.resistance[m] = c
        coupling.ref_velocity[m] = st.fluid_velocity
        if model.added_mass.law != "none":
            coupling.added_mass[m] = model.added_mass.coefficient_of(st.solid_fraction) * self._fluid_mass
        if self._buoyancy is None:      # like the selection, fixed for the provider's scene
            self._buoyancy = -self._fluid_mass[:, None] * sim.gravity[None, :]
        # a source that also pushes the grains (the Navier-Stokes reference's -V grad p)
        extra = getattr(dist, "grain_force", None)
        coupling.force[m] = self._buoyancy if extra is None else self._buoyancy + extra
        self._fresh = True

    def _update_disturbance(self, sim, dist, pos, vel, d, m) -> None:
        """A new u from the fluid-velocity source; raises HoldRejected when the clock
        rejects the interval the old u was held for."""
        st = self.state
        clock = dist.schedule
        clock.bound(sim.coupling_steps * sim.dt, MIN_INTERVAL_CHUNKS, self.sample_interval,
                    self._hold_stability_limit(dist, sim, m))
        first = dist.updates == 0
        u = dist.fluid_velocity(pos, vel, d, st.fluid_velocity, self._c, sim.resistance_impulse[m])
        held_for = sim.time - self._last_disturbance
        if not first:
            # what the held u did to the grains: each took up 1 - exp(-D/tau_i) of its error
            tau = self._effective_mass(sim, m) / np.maximum(self._c, np.finfo(float).tiny)
            error = clock.hold_error(u, st.fluid_velocity, vel, -np.expm1(-held_for / tau))
            change = float(np.linalg.norm(u - st.fluid_velocity)) / max(
                float(np.linalg.norm(u)), np.finfo(float).tiny)
            if not clock.judge(error, held_for, change):
                raise HoldRejected(f"hold error over {clock.hold_tolerance:g} at t = {sim.time:.5f} s")
        st.fluid_velocity = u
        self._last_disturbance = sim.time
        self._plan_next(sim.dt)
        self.mark_due = clock.adaptive

    def _effective_mass(self, sim, m) -> np.ndarray:
        """m* = m + C_m(phi) m_f of the mobile grains (kg)."""
        added = self.model.added_mass
        mass = sim.grains.mass[m]
        return mass if added.law == "none" else mass + added.coefficient_of(self.state.solid_fraction) * self._fluid_mass

    def _hold_stability_limit(self, dist, sim, m) -> float:
        """The hold's stability limit (s), hold_stability_limit for the source's smallest
        eigenvalue of I + W and the shortest drag relaxation time m*/c of a grain, c at its
        hindered terminal velocity (the stiffest the drag gets once a mode grows; the
        current c can be far smaller while grains and fluid move together).  Renewed when
        the source renews its eigenvalue estimate."""
        lam = getattr(dist, "min_eigenvalue", None)
        if lam is None:
            return math.inf
        key = getattr(dist, "factorisations", 0)
        if self._hold_limit_key != key:
            model = self.model
            weight = (sim.grains.mass[m] - self._fluid_mass) * float(np.linalg.norm(sim.gravity))
            c = terminal_resistance(model.drag, self.state.solid_fraction, self._d, weight,
                                    self.rho_f, self.mu, model.drag_weight)
            self._hold_limit = hold_stability_limit(float(np.min(self._effective_mass(sim, m) / c)), lam)
            self._hold_limit_key = key
        return self._hold_limit

    def _plan_next(self, dt: float) -> None:
        """The next update: one clock interval on; an adaptive one not past the next sample time."""
        clock = self.model.disturbance.schedule
        nxt = self._last_disturbance + clock.current
        if clock.adaptive and math.isfinite(self.sample_interval):
            boundary = (math.floor(self._last_disturbance / self.sample_interval + 0.5 * dt / self.sample_interval)
                        + 1) * self.sample_interval
            nxt = min(nxt, boundary)
        self._next_disturbance = nxt

    def mark(self) -> dict:
        """The state to redo a rejected interval from (see :class:`HoldRejected`)."""
        st = self.state
        return {"solid_fraction": st.solid_fraction.copy(), "fluid_velocity": st.fluid_velocity.copy(),
                "c": self._c.copy(), "next_phi": self._next_phi, "phi_at": self._phi_at,
                "last_disturbance": self._last_disturbance,
                "source": self.model.disturbance.mark()}

    def restore(self, mark: dict, dt: float) -> None:
        """Back to ``mark``, with the next update planned from the clock's shorter interval."""
        st = self.state
        st.solid_fraction = mark["solid_fraction"].copy()
        st.fluid_velocity = mark["fluid_velocity"].copy()
        np.copyto(self._c, mark["c"])
        self._next_phi, self._phi_at = mark["next_phi"], mark["phi_at"]
        self._last_disturbance = mark["last_disturbance"]
        self.model.disturbance.restore(mark["source"])
        self._plan_next(dt)
        self.mark_due = False

    def to_state(self) -> dict:
        """Everything that evolves here and in the fluid-velocity source (its ``to_state()``),
        for a checkpoint: phi (-), u (m/s), drag coefficients c (kg/s), the clocks (s)."""
        st = self.state
        dist = self.model.disturbance
        return {"solid_fraction": None if st is None else st.solid_fraction,
                "fluid_velocity": None if st is None else st.fluid_velocity,
                "c": getattr(self, "_c", None), "next_phi": self._next_phi, "phi_at": self._phi_at,
                "next_disturbance": self._next_disturbance,
                "last_disturbance": self._last_disturbance, "mark_due": self.mark_due,
                "hold_limit": self._hold_limit, "hold_limit_key": self._hold_limit_key,
                "fresh": self._fresh, "source": None if dist is None else dist.to_state()}

    def from_state(self, state: dict) -> None:
        """Back to ``to_state()``; this provider built from the same case and already
        attached to its simulation (so its grain selection is set)."""
        if state["fluid_velocity"] is None:
            self.state = None
        else:
            self.state = FluidState(state["solid_fraction"].copy(), state["fluid_velocity"].copy())
        if state["c"] is not None:
            np.copyto(self._c, state["c"])
        self._next_phi, self._phi_at = state["next_phi"], state["phi_at"]
        self._next_disturbance = state["next_disturbance"]
        self._last_disturbance = state["last_disturbance"]
        self.mark_due = state["mark_due"]
        self._hold_limit, self._hold_limit_key = state["hold_limit"], state["hold_limit_key"]
        # whether the arrays were set for the selection (steady); a checkpoint of an earlier
        # version has not said: asking once more is then safe
        self._fresh = state.get("fresh", False)
        if self.model.disturbance is not None:
            self.model.disturbance.from_state(state["source"])

    def drag_force(self, sim) -> np.ndarray:
        """Drag force (n,D) in N on the mobile grains at the last refresh."""
        st = self.state
        m = self._selection(sim.grains)
        return -self._c[:, None] * (sim.grains.vel[m] - st.fluid_velocity)

    def solid_fraction(self, sim) -> np.ndarray:
        """Eq. 3 for the current state of the mobile grains."""
        m = self._selection(sim.grains)
        return self.solid_fraction_rule.of(sim.grains.pos[m], self._d, self._counted)
