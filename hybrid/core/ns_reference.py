"""The volume-averaged Navier–Stokes reference as a fluid-velocity source: unresolved CFD-DEM.

Two-way coupling of fluid_ref.NavierStokes with the full DEM, in 2D and 3D, in the sense of
Anderson & Jackson 1967 and Zhou et al. 2010 (J. Fluid Mech. 661, "model A"): at each fluid
step of length D, with the grains at x_i, v_i and drag coefficients c_i (the case's drag law
on the slip to the fluid velocity held over the last step, computed by hybrid.forces.model):

1. the grains' solid fraction phi (fluid_ref.particle_grid: a cell-integrated cosine kernel
   of half-width 1.5 d) gives the fluid fraction eps = 1 - phi that enters the fluid's
   continuity and momentum for the step;
2. the drag's reaction enters the fluid implicitly, as in the Stokes reference
   (hybrid.core.reference): beta = spread(c), target U = spread(c v) / beta, per unit depth in 2D;
   the momentum the grains' sub-cycle actually exchanged is balanced one step late by an
   explicit correction force (TwoWayFluid's ledger, shared with ReferenceFluid);
3. after the step, the fluid velocity interpolated to the grains (the transpose of the
   spreading) is the u their drag sees over the next sub-cycle, and the pressure-gradient
   force -V_p grad p of the dynamic pressure (hydrostatic removed) is held on them with it.

Buoyancy: the DEM already applies -m_f g to each grain (FluidForces); that is -V_p grad of
the pure fluid's hydrostatic pressure, so with the dynamic pressure's -V_p grad p the grain
feels -V_p grad p_total and nothing is counted twice.  The pressure-gradient force's reaction
on the fluid: the fluid's momentum equation carries -eps grad p = -grad p + phi grad p, and
phi grad p is, summed over the faces, exactly minus what the grains receive (the grains'
grad p is interpolated with the fraction's own weights, from the face gradients averaged to
the cell centres: sum_i V_i (grad p)(x_i) = sum_faces phi_f grad p_f V_cell, with phi_f the
solver's face fraction).  Adding it again as a force would count it twice.  The ledger keeps
it beside the drag's: ``pressure_impulse`` (grains) and ``pressure_reaction`` (fluid).

The fluid step is CFL-adaptive: D = cfl x the solver's stable step, at most [reference] dt,
rounded down to whole coupling intervals (at least one), on the source's UpdateClock.

A grain whose centre lies within one diameter beyond the domain's boundary (nestled in the
hollows between the base's grains, its centre below the floor y = 0; thrown just above the
surface) is taken onto the boundary for the transfer.  Grains farther out (beyond a sub-domain
of the tank; thrown well above the water surface by the release) feel still fluid there (u = 0, no pressure force); the fluid does not
see them, and their drag goes to the ledger's walls entry (``outside_impulse``): the
momentum they exchange is with the still fluid beyond the domain.  The most grains outside
at once is reported.

2D: a grain is a sphere of diameter d; its volume and forces enter the fluid per unit depth
over ``depth`` ([reference] grain_depth), as the Stokes reference does.
"""
from __future__ import annotations

import math
import time

import numpy as np

from fluid_ref.particle_grid import ParticleGrid, centred_gradient
from hybrid.forces.drag import STOKES_RE_LIMIT, terminal_resistance
from hybrid.forces.from_case import force_model
from hybrid.forces.update_clock import UpdateClock
from hybrid.core.reference import TwoWayFluid, check_cell_size
from hybrid.errors import CaseError

#: the kernel's half-width in grain diameters: a support 3 d wide (fluid_ref.particle_grid)
KERNEL_HALF_WIDTH = 1.5
#: the least fluid fraction passed to the fluid: a packed bed's kernel-smoothed phi stays
#: near 0.6; a cell more than 90 % solid is a sign of a grid too fine for the grains (the
#: case check refuses a cell below ~1.5 d), and the floor keeps eps u well posed.  Where it
#: acts the pressure force's reaction is no longer exact; the count is reported
FRACTION_FLOOR = 0.1


class NavierStokesFluid(TwoWayFluid):
    """Fluid-velocity source backed by fluid_ref.NavierStokes and fluid_ref.ParticleGrid.

    solver: the fluid; transfer: the kernel transfer on its grid; cfl (-) and max_dt (s): the
    fluid step; depth: out-of-plane depth in 2D (m; 1 in 3D); why: the sentence saying why
    this physics was chosen (for the report).
    """

    def __init__(self, solver, transfer, cfl: float, max_dt: float, depth: float = 1.0,
                 why: str = ""):
        dim = solver.grid.dim
        super().__init__(dim)
        self.ns = solver     # not .solver: the runner writes 2D Stokes frames from that
        self.transfer = transfer
        self.cfl, self.max_dt = float(cfl), float(max_dt)
        self.depth = float(depth) if dim == 2 else 1.0
        self.why = why
        self.schedule = UpdateClock("fixed", self.max_dt)
        #: (N, D) N: the pressure-gradient force on the grains, held over the sub-cycle
        self.grain_force: np.ndarray | None = None
        self.pressure_impulse = np.zeros(dim)    # N s the grains received from -V grad p
        self.pressure_reaction = np.zeros(dim)   # N s the fluid's phi grad p gave back
        self.floored_cells = 0                   # cells where eps hit FRACTION_FLOOR
        #: N s of drag the grains outside the domain received (against still fluid)
        self.outside_impulse = np.zeros(dim)
        self.outside_max = 0                     # most grains outside at one update
        self._inside: np.ndarray | None = None   # which grains were inside at the last update
        self._last_dt = 0.0

    def describe(self) -> str:
        g = self.ns.grid
        cells = "x".join(map(str, g.shape))
        h = min(g.spacing)
        return (f"navier-stokes({cells} cells of {1e3 * h:.3g} mm, cfl {self.cfl:g}, "
                f"dt <= {self.max_dt:g} s" + (f", depth {self.depth:g} m" if g.dim == 2 else "")
                + ")")

    def report(self) -> dict:
        out = super().report()
        out.update({"physics": "navier-stokes", "why": self.why,
                    "pressure_impulse": self.pressure_impulse,
                    "pressure_reaction": self.pressure_reaction,
                    "floored_cells": self.floored_cells,
                    "outside_impulse": self.outside_impulse, "outside_max": self.outside_max})
        return out

    def to_state(self) -> dict:
        """The fluid (its to_state()), the held pressure force (N), the ledgers (N s) and
        the clock, for a checkpoint."""
        return {"fluid": self.ns.to_state(), "grain_force": self.grain_force,
                "pressure_impulse": self.pressure_impulse,
                "pressure_reaction": self.pressure_reaction,
                "floored_cells": self.floored_cells, "last_dt": self._last_dt,
                "outside_impulse": self.outside_impulse, "outside_max": self.outside_max,
                "inside": self._inside,
                **self._ledger_state()}

    def from_state(self, state: dict) -> None:
        """Back to ``to_state()`` (this source built from the same case)."""
        self.ns.from_state(state["fluid"])
        f = state["grain_force"]
        self.grain_force = None if f is None else np.array(f, dtype=np.float64)
        self.pressure_impulse = state["pressure_impulse"].copy()
        self.pressure_reaction = state["pressure_reaction"].copy()
        self.floored_cells = int(state["floored_cells"])
        self._last_dt = float(state["last_dt"])
        self.outside_impulse = state["outside_impulse"].copy()
        self.outside_max = int(state["outside_max"])
        inside = state["inside"]
        self._inside = None if inside is None else np.array(inside, dtype=bool)
        self._ledger_from_state(state)

    def _step_length(self) -> float:
        """The next fluid step D (s): cfl x stable step, at most max_dt, in whole quanta."""
        clock = self.schedule
        d = min(self.cfl * self.ns.stable_dt(1.0), self.max_dt)
        q = clock.quantum
        if q > 0:
            d = max(q, math.floor(d / q + 1e-9) * q)
        clock.current = d
        return d

    def fluid_velocity(self, pos, vel, diameter, u_prev, resistance, impulse):
        t0 = time.perf_counter()
        s, t = self.ns, self.transfer
        dim = s.grid.dim
        if self._inside is not None and self.updates > 0:
            # the drag of grains outside the domain was against still fluid beyond it: the
            # walls' entry of the ledger, not the fluid's
            self.outside_impulse += impulse[~self._inside].sum(axis=0)
            impulse[~self._inside] = 0.0
        self._take_impulse(impulse)
        if self.grain_force is not None and self.updates > 0:
            self.pressure_impulse += self.grain_force.sum(axis=0) * self._last_dt
        # a grain within one diameter beyond a boundary (nestled in the base's hollows, its
        # centre under the floor; thrown just above the surface) is taken onto it
        reach = float(np.max(diameter))
        lower, upper = np.asarray(s.grid.lower), np.asarray(s.grid.upper)
        inside = np.all((pos >= lower - reach) & (pos <= upper + reach), axis=1)
        self._inside = inside
        self.outside_max = max(self.outside_max, int((~inside).sum()))
        p_in = np.clip(pos[inside], lower, upper)
        st = t.stencils(p_in)
        volume = math.pi / 6.0 * np.asarray(diameter, dtype=np.float64) ** 3
        phi = t.solid_fraction(st, volume[inside] / self.depth)
        eps = 1.0 - phi
        low = eps < FRACTION_FLOOR
        if low.any():
            self.floored_cells += int(low.sum())
            eps = np.maximum(eps, FRACTION_FLOOR)
        if self.updates == 0:
            # the grains were there before t = 0: the fluid starts at their fraction, with no
            # d(eps)/dt (which would drive a spurious flow out of the bed at the first step)
            state = s.to_state()
            state["fraction"] = eps.reshape(np.shape(state["fraction"]))
            s.from_state(state)
        dt = self._step_length()
        c = np.asarray(resistance, dtype=np.float64)[inside]
        cd = c / self.depth
        beta = t.spread(st, cd)
        momentum_rate = t.spread(st, cd[:, None] * vel[inside])
        target = tuple(np.divide(m, b, out=np.zeros_like(m), where=b > 0)
                       for m, b in zip(momentum_rate, beta))
        weight = self._split(c)
        correction = t.spread(st, weight[:, None] * self._pending[None, :] / (dt * self.depth))
        s.step(dt, fraction=eps, force=correction, resistance=beta, target=target)
        vol = s.grid.cell_volume
        given = np.array([np.sum(b * (tg - u)) * vol
                          for b, tg, u in zip(beta, target, s.velocity)])
        self._book(given, dt, self.depth)
        u = np.zeros((len(pos), dim))
        u[inside] = t.interpolate(st, s.velocity)
        # -V_p grad p with the fraction's weights (see the module text), and its reaction
        grad = np.column_stack([t.interpolate_centres(st, centred_gradient(s.pressure_gradient(a), a))
                                for a in range(dim)])
        self.grain_force = np.zeros((len(pos), dim))
        self.grain_force[inside] = -volume[inside, None] * grad
        self.pressure_reaction += np.array(
            [np.sum((1.0 - s.face_fraction(a)) * s.pressure_gradient(a)) * vol
             for a in range(dim)]) * self.depth * dt
        self._last_dt = dt
        self.updates += 1
        self.seconds += time.perf_counter() - t0
        return u


# -- building it from a case ---------------------------------------------------------------
PHYSICS = ("auto", "stokes", "navier-stokes")


def grain_reynolds(case, model: int | None = None) -> float:
    """The lone grain's terminal Reynolds number rho_f d w / mu (-) under the drag law of
    preset ``model`` (default [run] model) with the case's drag weight: w solves
    drag_weight c(w) w = (m - m_f) g (hybrid.forces.drag.terminal_resistance)."""
    g, f = case.grains, case.fluid
    fm = force_model(case, model)
    d = g.diameter
    weight = (g.density - f.density) * math.pi / 6.0 * d ** 3 * case.scene.gravity
    c = terminal_resistance(fm.drag, np.zeros(1), np.array([d]), np.array([weight]),
                            f.density, f.viscosity, fm.drag_weight)
    w = weight / (fm.drag_weight * float(c[0]))
    return f.density * d * w / f.viscosity


def choose_physics(case, model: int | None = None) -> tuple[str, str]:
    """("stokes" | "navier-stokes", why): [reference] physics, "auto" resolved: Navier-Stokes
    in 3D (the Stokes reference is 2D only) and where the lone grain's terminal Reynolds
    number exceeds STOKES_RE_LIMIT (hybrid.forces.drag: at Re = 1 the inertial correction to the
    drag is already 15 %, Schiller & Naumann 1933, and the Oseen length d / Re reaches the
    grain size)."""
    chosen = case.reference.physics
    dim = case.scene.dimension
    if chosen != "auto":
        return chosen, f"[reference] physics = \"{chosen}\""
    if dim == 3:
        return "navier-stokes", "3D (the Stokes reference is 2D only)"
    re = grain_reynolds(case, model)
    if re > STOKES_RE_LIMIT:
        return "navier-stokes", (f"the lone grain's terminal Reynolds number {re:.3g} exceeds "
                                 f"{STOKES_RE_LIMIT:g}")
    return "stokes", f"the lone grain's terminal Reynolds number {re:.3g} is at most {STOKES_RE_LIMIT:g}"


def domain(case, cell_size: float | None = None):
    """(lower, upper, shape) of the fluid grid (m, m, cells): in 2D [scene] base_width x
    [reference] height; in 3D the tank, tank_x x water_depth x tank_z, centred on the
    release axis; cells of cell_size (default [reference] cell_size), rounded per axis."""
    r, s = case.reference, case.scene
    h = r.cell_size if cell_size is None else cell_size
    if s.dimension == 2:
        half = 0.5 * s.base_width
        lower, upper = (-half, 0.0), (half, r.height)
    else:
        lower = (-0.5 * r.tank_x, 0.0, -0.5 * r.tank_z)
        upper = (0.5 * r.tank_x, r.water_depth, 0.5 * r.tank_z)
    shape = tuple(max(2, int(round((u - l) / h))) for l, u in zip(lower, upper))
    return lower, upper, shape


def check_case(case, cell_size: float | None = None) -> None:
    """Refuse (CaseError naming the field and the fix) a Navier-Stokes reference that cannot
    represent the scene: a cell below MIN_CELL_DIAMETERS d or wider than the bed (the cloud
    at release), a domain that cuts the bed or leaves it no room, a fluid step over the
    output interval."""
    r, s, g, p = case.reference, case.scene, case.grains, case.preparation
    h = r.cell_size if cell_size is None else cell_size
    field = "[reference] cell_size" if cell_size is None else "--cell-size"
    d = g.diameter
    check_cell_size(case, h, field)
    width = p.container_width
    if h > width:
        raise CaseError(f"{field} = {h} m is wider than the bed ([preparation] "
                        f"container_width = {width} m): the cloud would fall inside one "
                        f"column of cells; make it at most {width:g} m (a fifth of it or less "
                        f"resolves the cloud).")
    if s.dimension == 2:
        extents = {"[scene] base_width": s.base_width}
    else:
        extents = {"[reference] tank_x": r.tank_x, "[reference] tank_z": r.tank_z}
    margin = width + 2 * KERNEL_HALF_WIDTH * d
    for name, extent in extents.items():
        if extent < margin:
            raise CaseError(f"{name} = {extent} m cuts the bed ([preparation] container_width "
                            f"= {width} m, plus the kernel's {KERNEL_HALF_WIDTH:g} d either "
                            f"side): make it at least {margin:.3g} m (the paper's tank is "
                            f"0.43 x 0.195 m).")
        if extent < 2 * h:
            raise CaseError(f"{name} = {extent} m is under two cells of {h} m; widen it or "
                            f"lower {field}.")
    top_name = "[reference] height" if s.dimension == 2 else "[reference] water_depth"
    top = r.height if s.dimension == 2 else r.water_depth
    if top < s.release_height + d:
        raise CaseError(f"{top_name} = {top} m is below the bed's bottom ([scene] "
                        f"release_height = {s.release_height} m plus a grain): the grains "
                        f"would start out of the water; raise it or lower the release.")


def source_of(case, why: str, cell_size: float | None = None) -> NavierStokesFluid:
    """The Navier-Stokes source of a validated case (check_case first)."""
    from fluid_ref import NavierStokes, UniformGrid  # py-pde: slow to import
    check_case(case, cell_size)
    lower, upper, shape = domain(case, cell_size)
    grid = UniformGrid(lower, upper, shape)
    r = case.reference
    solver = NavierStokes(grid, case.fluid.density, case.fluid.viscosity,
                          walls={"top": r.top})
    transfer = ParticleGrid(grid, KERNEL_HALF_WIDTH * case.grains.diameter)
    return NavierStokesFluid(solver, transfer, r.cfl, r.dt, r.grain_depth, why)
