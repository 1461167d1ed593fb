"""Run one scene with one force model: the scene's state, its intervals, its outputs.

SceneRun holds a run's state (the simulation, the force model, the metrics, the counters;
what a checkpoint holds) and advances it one output interval at a time; the run loop
(hybrid.core.run_loop) calls it and the observers (hybrid.core.observers: health checks, series,
frames, progress, checkpoints, ...) in their order (hybrid.core.observers.ORDER).

A run ends when the pile has settled (T2 criterion held for settle_hold) or
at t_end.  A run that goes wrong (NaN, energy blow-up, a grain leaving the
base, a diverging disturbance, Ctrl-C) stops with a message and keeps what it
had: the series up to then, a summary saying why, and the last good state.
"""
from __future__ import annotations

import io
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dem import Simulation
from dem.elastic import contact_state
from hybrid.core import discharge, observers, paper, results, stability
from hybrid.core.case import Case
from hybrid.core.layout import RunFolder
from hybrid.core.status import FINISHED
from hybrid.errors import CaseError
from hybrid.forces import HoldRejected
from hybrid.core.metrics import Recorder, pile_radii, series_columns
from hybrid.core.observers.checkpoint import CHECKPOINT_INTERVAL
from hybrid.core.observers.health import Health
from hybrid.core.reference import FluidDomainError, write_fluid_history
from hybrid.core.run_loop import RunLoop
from hybrid.core.reference_checks import check_reference
from hybrid.core.scene import fluid_forces, gravity_vector, material, release, release_walls

log = logging.getLogger(__name__)
_FIX_CHECKPOINT = ("It may have been cut short by a kill or a full disk while it was written "
                   "(hybrid writes it atomically, so that only happens to a file copied or "
                   "edited by hand), or come from another program. Start the run again with "
                   "hybrid run CASE --out NEW_FOLDER (or --overwrite).")


@dataclass
class RunResult:
    summary: dict
    series: np.ndarray
    final: dict           # arrays of the final (or last good) state
    out_dir: Path | None


def _snapshot(sim, forces, active, n, phi) -> dict:
    """The state of the ``active`` mobile grains and of the base (the rows from ``n`` on);
    a discharge's parked grains, between them, are left out."""
    g = sim.grains
    st = forces.state
    k = active
    return {"time": sim.time, "pos": g.pos[:k].copy(), "vel": g.vel[:k].copy(),
            "omega": g.omega[:k].copy(), "radius": g.radius[:k].copy(),
            "solid_fraction": np.array(phi, copy=True),
            "fluid_velocity": None if st is None else st.fluid_velocity.copy(),
            "drag": None if st is None else forces.drag_force(sim),
            "contacts": sim.n_contacts[:k].copy(),
            "base_pos": g.pos[n:].copy(), "base_radius": g.radius[n:].copy()}


class SceneRun:
    """One scene with one force model, advanced in output intervals; can be checkpointed.

    The whole state (grains, pair list and contact history, fluid model and its
    clocks, metrics so far, the redo mark) goes to a data-only checkpoint
    (``to_state``/``checkpoint``; docs/formats.md), so a resumed run continues bit
    for bit as an uninterrupted one.  With check_stability, the pre-run stability check
    (hybrid.core.stability, < 1 s for 450 grains) logs its findings and its numbers go
    to the summary ("preflight"); it never stops the run (``hybrid run`` refuses).
    """

    def __init__(self, case: dict, bed_pos: np.ndarray, model: int | None = None,
                 t_end: float | None = None, fluid: str = "model",
                 cell_size: float | None = None, case_name: str = "case",
                 stop_when_settled: bool = True, check_stability: bool = True):
        self.case = case
        self.model = case.run.model if model is None else model
        self.t_end = case.run.t_end if t_end is None else t_end
        self.case_name = case_name
        self.stop_when_settled = stop_when_settled
        self.fluid, self.cell_size = fluid, cell_size
        self.bed_pos = np.array(bed_pos, dtype=np.float64)
        self.torn = False           # True after a KeyboardInterrupt inside an interval
        r = case.run
        n = self.n = case.grains.count
        if len(bed_pos) != n:
            raise ValueError(f"the bed holds {len(bed_pos)} grains but [grains] count = {n}")
        t_setup = time.perf_counter()
        if fluid == "reference" and not discharge.active(case):   # before the fluid is built
            check_reference(case, bed_pos, cell_size)
        self.preflight = (stability.check(case, bed_pos, self.model)
                          if check_stability and fluid == "model" else None)
        self.forces = fluid_forces(case, self.model, fluid, cell_size)
        grains = release(case, bed_pos)
        self.release_state = None if discharge.active(case) else release_state(case, grains, n)
        self.source = None
        if discharge.active(case):
            if fluid != "model":
                raise CaseError(f"[source] with --fluid {fluid}: the resolved fluid couples a "
                                f"fixed set of grains; run the discharge with --fluid model")
            dist = self.forces.model.disturbance
            if dist is not None:            # the case checks its [run] model; a study runs others
                raise CaseError(discharge.disturbance_refusal(self.model, dist.describe()))
            self.source = discharge.Discharge.from_case(case, self.forces, grains.pos.shape[1])
            self.source.enter(grains, 0.0, r.dt)
        try:
            self.sim = Simulation(grains, material(case), r.dt,
                                  gravity=gravity_vector(case), walls=release_walls(case, grains),
                                  provider=self.forces,
                                  coupling_steps=r.coupling_steps,
                                  density=case.grains.density)
        except FluidDomainError as exc:       # at the release: the case put it there
            raise CaseError(f"at the release, {exc}") from None
        self.recorder = Recorder(self.active, case.grains.diameter, r.settle_speed,
                                 r.settle_hold)
        self.health = Health(self.sim, n, case, None if self.source is None else
                              self.source.height + self.source.exit_speed ** 2
                              / (2.0 * case.scene.gravity))
        if self.source is not None:
            self.recorder.waiting = self.source.waiting
            self.health.n = self.active
        chunk = r.coupling_steps
        self.per_output = max(chunk, int(round(r.output_interval / r.dt / chunk)) * chunk)
        self.frame_every = max(1, int(round(r.frame_interval / (self.per_output * r.dt))))
        self.n_end = int(round(self.t_end / r.dt))
        self.sample()
        self.samples = 0
        self.frames = 0
        self._mark = None
        self.status = "t_end"
        self.message = f"reached t_end = {self.t_end:g} s before the pile settled"
        self.wall = 0.0
        self.clock_start = None     # wall clock (s) the last account_wall counted to
        self.setup_seconds = time.perf_counter() - t_setup

    @property
    def active(self) -> int:
        """Mobile grains now: all n, or those a discharge has let in."""
        return self.n if self.source is None else self.source.entered

    @property
    def particle_steps(self) -> int:
        """Grain-steps integrated so far, counting only the grains in play: n x steps, or
        with a discharge each entered grain's steps since its entry (the parked grains, not
        yet released, are left out)."""
        if self.source is None:
            return self.n * self.sim.step
        return self.source.mobile_steps(self.sim.step, self.sim.dt)

    def _take_up(self) -> None:
        """The grains the source has let in since the last call, into the pair list (a
        rebuild), the force model's selection, the metrics and the health checks.  Each
        entered clear of every grain, so its force is its weight (its fluid force follows at
        the coupling refresh); set here, since recomputing every force would advance the
        contacts' tangential history a second time."""
        sim, k = self.sim, self.active
        new = slice(self.health.n, k)
        sim.rebuild()
        sim.force[new] = sim.grains.mass[new, None] * sim.gravity[None, :]
        sim.torque[new] = 0.0
        self.forces.select_mobile(sim.grains)
        self.recorder.enter(k, self.source.waiting)
        self.health.n = k

    def _phi(self):
        st = self.forces.state
        if st is not None and self.forces.model.drag.uses_solid_fraction:
            return st.solid_fraction
        return self.forces.solid_fraction(self.sim)

    def sample(self) -> None:
        """A row of the series (and of the discharge's) and the last good state, now."""
        phi = self._phi()
        self.recorder.sample(self.sim, phi)
        if self.source is not None:
            self.source.sample(self.sim)
        self.last_good = _snapshot(self.sim, self.forces, self.active, self.n, phi)

    @property
    def fluid_solver(self):
        """The resolved fluid's grid solver of a reference run (its frames are written), or
        None."""
        return getattr(self.forces.model.disturbance, "solver", None)

    def account_wall(self) -> None:
        """Add the wall time since the last call (or the loop's start) to ``wall``."""
        now = time.perf_counter()
        self.wall += now - self.clock_start
        self.clock_start = now

    @property
    def done(self) -> bool:
        return self.status not in FINISHED or self.sim.step >= self.n_end or (
            self.status == "settled" and self.stop_when_settled)

    def advance(self, until_step: int | None = None, out_dir: Path | None = None,
                on_sample=None, checkpoint_every: float | None = None,
                stop_request=None) -> None:
        """Run output intervals until done (or until ``until_step``) with the observers of
        hybrid.core.observers.build: frames to out_dir/frames, a checkpoint FIRST_CHECKPOINT s of
        wall time after the start and then every ``checkpoint_every`` s.

        stop_request: an object whose ``requested`` attribute becomes true (e.g. the name of
        a signal, set by a signal handler) to stop at the next output boundary, a state a
        checkpoint resumes bit for bit from; status "interrupted".  A KeyboardInterrupt
        instead stops at once, inside an interval: that state is not checkpointed.
        """
        RunLoop(self, observers.build(self, out_dir, on_sample, checkpoint_every=checkpoint_every,
                                      stop_request=stop_request), out_dir).advance(until_step)

    def run_interval(self, steps: int) -> None:
        """Advance ``steps`` steps (fewer if the pile settles); an interval the disturbance's
        adaptive clock rejects is redone, shorter, from the state marked after the last
        accepted update (never before the last output sample: see FluidForces)."""
        sim = self.sim
        target = sim.step + steps
        while True:
            try:
                sim.run(target - sim.step, observer=self._observe)
                return
            except HoldRejected:
                snap, forces_mark, recorder_mark = self._mark
                sim.restore(snap)
                self.forces.restore(forces_mark, sim.dt)
                self.recorder.restore(recorder_mark)
                sim.refresh_coupling()            # as the interrupted run did at this point

    def _observe(self, sim) -> bool:
        """After every coupling interval: the source's grains due; events; the redo mark
        after an accepted update."""
        if (self.source is not None and self.source.waiting
                and self.source.enter(sim.grains, sim.time, sim.dt)):
            self._take_up()
        settled = self.recorder.observe(sim)
        if self.forces.mark_due:
            self._mark = (sim.snapshot(), self.forces.mark(), self.recorder.mark())
            self.forces.mark_due = False
        return settled and self.stop_when_settled

    # -- checkpoints --------------------------------------------------------
    def to_state(self) -> dict:
        """The data of this run: what rebuilds it (case, bed, model, options) and everything
        that evolves (the simulation's snapshot, the force model's and the recorder's state,
        counters, the last good state, the adaptive clock's redo mark)."""
        mark = None if self._mark is None else dict(zip(("sim", "forces", "recorder"), self._mark))
        return {"case": self.case.to_dict(), "bed": self.bed_pos, "model": self.model, "t_end": self.t_end,
                "fluid": self.fluid, "cell_size": self.cell_size, "case_name": self.case_name,
                "stop_when_settled": self.stop_when_settled,
                "samples": self.samples, "frames": self.frames, "status": self.status,
                "message": self.message, "wall": self.wall, "setup_seconds": self.setup_seconds,
                "preflight": _jsonable(self.preflight),
                "traceback": getattr(self, "traceback", None),
                "sim": self.sim.snapshot(), "forces": self.forces.to_state(),
                "recorder": self.recorder.to_state(), "last_good": self.last_good, "mark": mark,
                "source": None if self.source is None else self.source.to_state()}

    @classmethod
    def from_state(cls, state: dict) -> "SceneRun":
        """The run of ``to_state()``: rebuilt from its case and bed, then its state loaded."""
        run = cls(Case.from_dict(state["case"]), state["bed"], state["model"], state["t_end"], state["fluid"],
                  state["cell_size"], state["case_name"], state["stop_when_settled"],
                  check_stability=False)
        run.preflight = state["preflight"]
        run.sim.restore(state["sim"])
        if run.source is not None:
            run.source.from_state(state["source"])
            run.forces.select_mobile(run.sim.grains)
        run.forces.from_state(state["forces"])
        run.recorder.from_state(state["recorder"])
        if run.source is not None:
            run.recorder.enter(run.active, run.source.waiting)
            run.health.n = run.active
        run.last_good = state["last_good"]
        mark = state["mark"]
        run._mark = None if mark is None else (mark["sim"], mark["forces"], mark["recorder"])
        for name in ("samples", "frames", "status", "message", "wall", "setup_seconds"):
            setattr(run, name, state[name])
        if state["traceback"] is not None:
            run.traceback = state["traceback"]
        return run

    def checkpoint(self, out_dir: Path) -> Path:
        """Write the run's data to out_dir/checkpoint.npz, atomically (docs/formats.md)."""
        t0 = time.perf_counter()
        arrays = {}
        tree = results.flatten(self.to_state(), arrays)
        path = results.save_npz(RunFolder(out_dir).open().checkpoint,
                                results.CHECKPOINT_FORMAT, arrays, {"state": tree})
        log.debug("checkpoint %s at t = %.4f s in %.3f s", path, self.sim.time,
                  time.perf_counter() - t0)
        return path

    @classmethod
    def resume(cls, out_dir: Path) -> "SceneRun":
        """The run checkpointed in out_dir, ready to continue; an interrupted run continues
        from where it stopped, a failed or crashed one from its last checkpoint.  Refuses
        (results.DataFileError) a missing, damaged or foreign checkpoint; never unpickles."""
        path = RunFolder(out_dir).check_resume()
        arrays, meta = results.load_npz(path, results.CHECKPOINT_FORMAT, "hybrid checkpoint",
                                        _FIX_CHECKPOINT)
        try:
            run = cls.from_state(results.unflatten(meta["state"], arrays))
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            raise results.DataFileError(f"{path} is not a readable hybrid checkpoint: its data "
                                        f"do not fit this scene ({type(exc).__name__}: {exc}). "
                                        f"{_FIX_CHECKPOINT}") from None
        if run.status == "interrupted":
            run.status = "t_end"
            run.message = f"reached t_end = {run.t_end:g} s before the pile settled"
        return run

    def result(self, out_dir: Path | None = None) -> RunResult:
        series = self.recorder.series()
        summary = _summary(self.case, self.case_name, self.model, self.forces, self.recorder,
                           self.last_good, series, self.status, self.message, self.wall,
                           self.setup_seconds, self.sim, getattr(self, "preflight", None),
                           self.particle_steps)
        if self.release_state is not None:
            summary["release_state"] = self.release_state
        if self.source is not None:
            summary["source"] = report = self.source.report(self.sim.time)
            if report["waits"]:
                log.warning(self.source.shortfall(report))
        if out_dir is not None:
            write_outputs(Path(out_dir), self.case, summary, series, self.last_good, self.status)
            if self.source is not None:
                folder = RunFolder(out_dir)
                self.source.write(folder.discharge_table, folder.discharge_figure,
                                  results.write_text)
            if self.fluid_solver is not None:
                write_fluid_history(Path(out_dir), self.fluid_solver)
            if getattr(self, "traceback", None):
                results.write_text(RunFolder(out_dir).crash, self.traceback)
        return RunResult(summary, series, self.last_good, None if out_dir is None else Path(out_dir))


def run_scene(case: dict, bed_pos: np.ndarray, model: int | None = None,
              out_dir: Path | None = None, t_end: float | None = None,
              show_progress: bool = True, case_name: str = "case",
              stop_when_settled: bool = True, fluid: str = "model",
              on_sample=None, cell_size: float | None = None,
              checkpoint_every: float | None = CHECKPOINT_INTERVAL) -> RunResult:
    """Release the bed and run it with force model ``model`` (default [run] model).

    fluid="reference": two-way coupled with the resolved fluid (fluid_ref), which
    replaces the model's disturbance.  on_sample(sim, forces) is called at every
    row of the series.  With stop_when_settled=False the run goes on to t_end
    after T2 (benchmarks).  With out_dir, frames go to out_dir/frames and a
    checkpoint is written every ``checkpoint_every`` s of wall time and at the end.
    """
    run = SceneRun(case, bed_pos, model, t_end, fluid, cell_size, case_name, stop_when_settled)
    return continue_run(run, out_dir, show_progress, on_sample, checkpoint_every)


def continue_run(run: SceneRun, out_dir: Path | None = None, show_progress: bool = True,
                 on_sample=None, checkpoint_every: float | None = CHECKPOINT_INTERVAL,
                 stop_request=None) -> RunResult:
    """Advance ``run`` to its end with its observers (hybrid.core.observers.build: progress with
    show_progress; with out_dir frames and checkpoints, the last at the end), finish them,
    and write its outputs.

    A run that failed, crashed or was interrupted inside an interval keeps its last
    periodic checkpoint.  stop_request: see SceneRun.advance.  Raises
    results.ResultsWriteError when a file cannot be written (the previous one intact).
    """
    loop = RunLoop(run, observers.build(run, out_dir, on_sample, show_progress, checkpoint_every,
                                        stop_request), out_dir)
    loop.advance()
    loop.finish()
    return run.result(out_dir)


def release_state(case, grains, n: int) -> dict:
    """The bed's elastic state at release (dem.elastic.contact_state of its ``n`` mobile
    grains under the case's contact law): contacts, stored energy (J), the largest contact
    force (N, and in grain weights m g), how the bed was prepared and stored ("pressed" or
    "relaxed", a pour's [preparation] release_state) and how it is let go ([scene] release)."""
    g, p = grains, case.preparation
    weight = float(g.mass[0]) * case.scene.gravity
    state = contact_state(g.pos[:n], g.radius[:n], material(case), weight)
    stored = p.release_state if p.method == "pour" else None
    return {"preparation": p.method, "stored": stored, "release": case.scene.release,
            **state}


def _summary(case, case_name, model, forces, rec, final, series, status, message, wall,
             setup_seconds, sim, preflight=None, particle_steps=None) -> dict:
    """summary.json's dict; particle_steps: the grain-steps integrated (default n x steps),
    over wall for particle_steps_per_second."""
    n = case.grains.count
    d = case.grains.diameter
    rho_f, mu = case.fluid.density, case.fluid.viscosity
    steps = sim.step
    if particle_steps is None:
        particle_steps = n * steps
    fm = forces.model
    out = {
        "case": case_name, "model": model, "force_model": fm.describe(), "status": status,
        "message": message, "grains": n, "simulated_time": sim.time, "steps": steps,
        "T1": rec.t1, "T2": rec.t2,
        "T2-T1": None if rec.t1 is None or rec.t2 is None else rec.t2 - rec.t1,
        **pile_radii(final["pos"]),
        "radii_final": status == "settled",
        "features": rec.features(),
        "wall_seconds": wall, "setup_seconds": setup_seconds,
        "particle_steps_per_second": particle_steps / wall if wall > 0 else None,
        "seconds_per_simulated_second": wall / sim.time if sim.time > 0 else None,
        "paper": paper.values(model), "experiment": paper.values("experiment"),
    }
    if len(series):
        vmax = float(series[:, 7].max())
        i = int(np.argmax(np.abs(series[:, 3])))
        out["validity"] = {
            "grain_reynolds_max": rho_f * d * vmax / mu,
            "cloud_reynolds": rho_f * abs(series[i, 3]) * max(series[i, 1], d) / mu,
            "note": "Stokes-flow assumptions (Stokeslets, Stokes drag) need Re << 1",
        }
    if preflight is not None:
        out["preflight"] = preflight
    dist = fm.disturbance
    if hasattr(dist, "fluid_impulse"):
        out["momentum_exchange"] = {"grains": dist.grain_impulse, "fluid": dist.fluid_impulse,
                                    "owed": dist.owed()}
        if hasattr(dist, "pressure_impulse"):
            out["momentum_exchange"].update({"pressure_grains": dist.pressure_impulse,
                                             "pressure_fluid": dist.pressure_reaction})
    if dist is not None:
        out["disturbance"] = dist.report()
    return out


def _jsonable(x):
    """``x`` with numpy values as Python ones and non-finite floats as None (for json)."""
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def write_outputs(out_dir: Path, case, summary, series, state, status) -> None:
    """series.csv, summary.json, case.json and the final (or last good) state as npz, each
    written atomically (results.ResultsWriteError if one cannot be)."""
    folder = RunFolder(out_dir).open()
    text = io.StringIO()
    np.savetxt(text, series, delimiter=",", header=",".join(series_columns(state["pos"].shape[1])), comments="",
               fmt="%.9g")
    results.write_text(folder.series, text.getvalue())
    results.write_text(folder.summary, json.dumps(_jsonable(summary), indent=2))
    results.write_text(folder.case, json.dumps(case.to_dict(), indent=2))
    results.save_npz(folder.end_state(status), results.STATE_FORMAT, state)
