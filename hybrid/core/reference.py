"""The resolved-fluid reference as a fluid-velocity source: two-way coupling with fluid_ref.

The fluid has its own time step ``fluid_dt``; the DEM is sub-cycled inside it.
At each fluid step, with the grains at x_i, v_i and drag coefficients c_i
(from the same drag law the grains feel):

1. the drag enters the fluid as its reaction, implicitly: the grains' c_i and
   c_i v_i are spread to the faces (the transpose of the interpolation) as a
   Brinkman resistance beta and target velocity U = (sum c v)/(sum c), per unit
   depth ``depth``; the fluid solves rho du/dt = ... - beta (u - U) + f;
2. the fluid velocity interpolated to each grain replaces the Stokeslet
   disturbance in the grains' drag for the next fluid step;
3. momentum: the DEM reports the drag impulse J each grain actually received
   during the sub-cycle; what the fluid received through beta differs (v
   changes inside the step), and the difference is given to the fluid at the
   next step as an explicit force, spread in proportion to c_i.  So the total
   momentum exchanged balances exactly, one fluid step late.

2D/3D: a grain is a sphere of diameter d; its force (N) enters the 2D fluid
as a force per unit depth over the out-of-plane depth ``depth`` (m), by
default d: the scene is read as a monolayer of grains one diameter thick.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from hybrid.core import results
from hybrid.core.layout import RunFolder
from hybrid.errors import CaseError
from hybrid.forces.update_clock import UpdateClock
from hybrid.core.frames import find_frames, load_fluid

#: the smallest reference cell, in grain diameters.  Unresolved CFD-DEM spreads each grain's
#: volume and force to the cells around it and takes its drag from a law on the slip to the
#: cell-averaged fluid; that average stands for the fluid around the grain only where a cell
#: is larger than the grain (Anderson & Jackson 1967's averaging volume; the rule used with
#: CFDEM and MFiX-DEM is a cell of a few d, and Peng et al. 2014, AIChE J. 60, 2000, show the
#: void-fraction error growing as the cell shrinks towards d).  1.5 d is issue 17's bound,
#: the smallest cell that still holds a whole grain with a margin.
MIN_CELL_DIAMETERS = 1.5

log = logging.getLogger(__name__)


class FluidDomainError(RuntimeError):
    """A grain left the reference fluid's domain."""


class TwoWayFluid:
    """The momentum ledger and the sub-cycle accounting every two-way fluid shares.

    dim: the grains' dimension (2 or 3).  A subclass steps its fluid in ``fluid_velocity``:
    it calls ``_take_impulse`` first and ``_book`` after the step.
    """

    def __init__(self, dim: int = 2):
        self.updates = 0
        self.seconds = 0.0
        self.fluid_impulse = np.zeros(dim)      # N s (in 2D: per unit depth x depth = N s)
        self.grain_impulse = np.zeros(dim)      # N s, what the grains received
        self._pending = np.zeros(dim)           # momentum the fluid still owes (N s)
        self._given = np.zeros(dim)             # resistance impulse of the last fluid step (N s)

    def owed(self) -> np.ndarray:
        """Momentum (N s) not yet balanced: grain_impulse + fluid_impulse.

        Right after a fluid step it equals that step's resistance impulse, which the
        grains take back during the coming sub-cycle; the mismatch left is corrected
        at the next step.  Over a run it stays at the size of one step's exchange.
        """
        return self.grain_impulse + self.fluid_impulse

    def report(self) -> dict:
        """Cost and hold error of this source for summary.json."""
        return {"source": self.describe(), "updates": self.updates, "seconds": self.seconds,
                **self.schedule.report()}

    def _ledger_state(self) -> dict:
        return {"updates": self.updates, "seconds": self.seconds,
                "fluid_impulse": self.fluid_impulse, "grain_impulse": self.grain_impulse,
                "pending": self._pending, "given": self._given,
                "schedule": self.schedule.to_state()}

    def _ledger_from_state(self, state: dict) -> None:
        self.updates, self.seconds = state["updates"], state["seconds"]
        self.fluid_impulse = state["fluid_impulse"].copy()
        self.grain_impulse = state["grain_impulse"].copy()
        self._pending, self._given = state["pending"].copy(), state["given"].copy()
        self.schedule.from_state(state["schedule"])

    def _take_impulse(self, impulse: np.ndarray) -> None:
        """The sub-cycle just finished: the grains received the drag ``impulse`` (N, D) N s
        (zeroed here for the next one); the fluid owed -impulse and got its resistance part
        ``self._given`` at the last step: the rest is pending, given at this step."""
        if self.updates > 0:
            j = impulse.sum(axis=0)
            self.grain_impulse += j
            self._pending = -j - self._given
        impulse[...] = 0.0

    @staticmethod
    def _split(c: np.ndarray) -> np.ndarray:
        """Each grain's share (N,) of the pending momentum: in proportion to its resistance."""
        return c / c.sum() if c.sum() > 0 else np.full(len(c), 1.0 / max(len(c), 1))

    def _book(self, given: np.ndarray, dt: float, depth: float) -> None:
        """The fluid received ``given`` (per unit depth, N s / dt) through the resistance and
        the pending correction at this step of ``dt`` s."""
        self._given = given * depth * dt
        self.fluid_impulse += self._given + self._pending


class ReferenceFluid(TwoWayFluid):
    """Fluid-velocity source backed by a fluid_ref.StokesBrinkman solver.

    solver: the fluid (its dt is the fluid step, s); depth: out-of-plane depth (m).
    """

    def __init__(self, solver, depth: float):
        super().__init__(2)
        self.solver = solver
        self.depth = float(depth)
        self.schedule = UpdateClock("fixed", float(solver.dt))     # one update per fluid step

    def describe(self) -> str:
        g = self.solver.grid
        return f"reference({g.nx}x{g.ny} cells, dt {self.solver.dt:g} s, depth {self.depth:g} m)"

    def to_state(self) -> dict:
        """The fluid (u, v, p on the MAC grid, m/s and Pa; its time, s), the momentum
        ledger (N s), counters and clock, for a checkpoint; the solver's factorisations
        are rebuilt from the case."""
        s = self.solver
        return {"u": s.u, "v": s.v, "p": s.p, "time": s.time, "iterations": list(s.iterations),
                **self._ledger_state()}

    def from_state(self, state: dict) -> None:
        """Back to ``to_state()`` (this source built from the same case)."""
        s = self.solver
        s.u, s.v, s.p = state["u"].copy(), state["v"].copy(), state["p"].copy()
        s.time, s.iterations = state["time"], tuple(state["iterations"])
        self._ledger_from_state(state)

    def fluid_velocity(self, pos, vel, diameter, u_prev, resistance, impulse):
        t0 = time.perf_counter()
        s = self.solver
        dt = s.dt
        self._take_impulse(impulse)
        inside = self.solver.grid.contains(pos)
        if not inside.all():
            i = int(np.flatnonzero(~inside)[0])
            raise FluidDomainError(
                f"grain {i} at ({pos[i, 0]:.4f}, {pos[i, 1]:.4f}) m left the reference fluid's "
                f"domain {self.solver.grid.x_range} x {self.solver.grid.y_range} m; raise "
                f"[reference] height or [scene] base_width")
        c = np.asarray(resistance, dtype=np.float64)
        cc = np.column_stack([c, c]) / self.depth
        beta = s.spread(pos, cc)
        momentum_rate = s.spread(pos, cc * vel)
        target = tuple(np.divide(m, b, out=np.zeros_like(m), where=b > 0)
                       for m, b in zip(momentum_rate, beta))
        weight = self._split(c)
        correction = s.spread(pos, weight[:, None] * self._pending[None, :] / (dt * self.depth))
        s.step(force=correction, resistance=beta, target=target)
        # impulse the fluid received this step: through beta, and the correction force
        areas = (s.grid.u_face_areas(), s.grid.v_face_areas())
        given = np.array([np.sum(b * (t - u) * a) for b, t, u, a in zip(beta, target, (s.u, s.v), areas)])
        self._book(given, dt, self.depth)
        u = s.interpolate(pos)
        self.updates += 1
        self.seconds += time.perf_counter() - t0
        return u


def write_fluid_history(out_dir: Path, solver) -> Path | None:
    """RESULTS/fluid.h5: the fluid frames (frames/fluid_*.npz, the data the run keeps) as
    py-pde fields in py-pde's HDF5 storage (fluid_ref.output.write_history), for py-pde's
    own tools; rebuilt whole, atomically, at the end of each run.  None without fluid frames.

    Raises ValueError naming a frame of another grid than ``solver``'s."""
    from fluid_ref.output import write_history  # py-pde: slow to import
    folder = RunFolder(out_dir)
    if not folder.frames.is_dir():
        return None
    _, _, fluid_files = find_frames(out_dir)
    if not fluid_files:
        return None
    g = solver.grid

    def states():
        for f in fluid_files.values():
            fr = load_fluid(f)
            if (fr["nx"], fr["ny"]) != (g.nx, g.ny):
                raise ValueError(f"fluid frame {f} has a grid of {fr['nx']} x {fr['ny']} "
                                 f"cells, not the run's {g.nx} x {g.ny}")
            yield fr["time"], fr["u"], fr["v"], fr["p"]

    info = {"source": "hybrid reference fluid (fluid_ref.StokesBrinkman)",
            "hybrid": results.code_version(), "top": solver.top,
            "frames": folder.FLUID_FRAMES}
    t0 = time.perf_counter()
    path = results.write_atomic_path(
        folder.fluid_history,
        lambda tmp: write_history(tmp, g, states(), solver.top, solver.lid_velocity, info))
    log.debug("%s: %d fluid frames in %.2f s", path, len(fluid_files), time.perf_counter() - t0)
    return path


def check_cell_size(case, h: float, field: str = "[reference] cell_size") -> None:
    """Refuse (CaseError) a reference cell ``h`` (m) under MIN_CELL_DIAMETERS grain diameters;
    ``field`` names where the value came from."""
    d = case.grains.diameter
    if h < MIN_CELL_DIAMETERS * d:
        raise CaseError(f"{field} = {h:g} m is {h / d:.3g} grain diameters ([grains] diameter = "
                        f"{d:g} m): the reference fluid is an unresolved coupling (a grain is a "
                        f"point force spread over the cells around it), valid for cells of at "
                        f"least {MIN_CELL_DIAMETERS:g} d. Set cell_size to at least "
                        f"{MIN_CELL_DIAMETERS * d:.3g} m.")
