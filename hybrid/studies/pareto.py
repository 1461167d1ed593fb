"""``hybrid pareto``: the speed-accuracy chart over configurations (docs/pareto.md).

A configuration is a force model (a preset of Table 2, or the two-way coupled reference) plus
overrides of case keys; :data:`GRID` lists them, one factor at a time around
each model's defaults.  Every configuration runs on an ensemble of prepared
beds (``[preparation] seed`` = 1..K) in worker processes
(:mod:`hybrid.studies.ensemble`: cached per run, progress with ETA, a failed run is a
point marked failed).  Its cost is the wall time per simulated second
(``seconds_per_simulated_second`` of the run's summary.json); its error is
measured against three references, each a panel of the chart:

(a) ``tight``: the same model, tightly converged (:data:`TIGHT_RUN`,
    :data:`TIGHT_DISTURBANCE`) on the same bed: the numerical error;
(b) ``reference``: the two-way coupled resolved fluid with the case's
    [run] model's drag and added mass, default grid, same bed: the modelling
    error against a resolved fluid -- the Stokes/Brinkman or the Navier-Stokes one, as
    [reference] physics chooses (hybrid.core.ns_reference.choose_physics: Navier-Stokes at the
    paper scene's Re ~ 120), named in the panel's title and in pareto.json;
(c) ``experiment``: the paper's laboratory values (T1 0.47 s, T2 0.95 s,
    radii 38-42 and 32-36 mm).  Panel (b) also draws, as a dashed line, the reference's own
    error against the experiment (:func:`reference_vs_experiment`): a configuration below
    it is closer to the reference than the reference is to the laboratory.

Quantities: T1, T2 (s), radius_all, radius_90 (m) as relative errors, and the
fluid velocity at the grains (pooled relative L2 over the fall, see
:func:`fluid_velocity_error`).  The "outcome" error of a run is the largest of
its four relative errors in T1, T2 and the radii.  Per configuration the chart
shows the mean over the seeds, with bars from the smallest to the largest seed
value, and marks the Pareto front (no other configuration both cheaper and
more accurate).

Outputs in the chart's folder: pareto.png (outcome error, panels (a)-(c)),
pareto_quantities.png (every quantity), pareto.csv (one row per run),
pareto.json and report.md.
"""
from __future__ import annotations

import csv
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from hybrid.core import case as casefile
from hybrid.core import paper, results
from hybrid.studies.ensemble import Executor, Outcome, Task, run_tasks
from hybrid.forces import presets_with
from hybrid.core.layout import ChartRunFolder, ParetoFolder
from hybrid.studies.pareto_report import FLUID, OUTCOME, write_report
from hybrid.core.reference_checks import check_reference
from hybrid.core.runner import SceneRun
from hybrid.core.scene import _cached_bed, bed_path, load_or_prepare_bed, material
from hybrid.core.status import FINISHED
from hybrid.studies.fluid_errors import reference_mobility

log = logging.getLogger(__name__)

#: Configuration.fluid of runs two-way coupled with the resolved fluid.
REFERENCE_FLUID = "reference"
#: Outcome quantities (summary.json keys) and the fluid velocity at the grains.
OUTCOMES = ("T1", "T2", "radius_all", "radius_90")
QUANTITIES = OUTCOMES + (FLUID,)
PANELS = {"a": "tightly converged run of the same model (numerical error)",
          "b": "two-way coupled resolved-fluid reference (modelling error)",
          "c": "paper's experiment"}
#: the reference's physics in the panel titles
PHYSICS_NAMES = {"stokes": "Stokes/Brinkman", "navier-stokes": "Navier-Stokes"}
#: "Within 5 %" of a reference: the mean outcome error over the seeds at most this.
GOOD_ENOUGH = 0.05
#: Simulated time between two records of the fluid velocity at the grains (s).
SNAPSHOT_INTERVAL = 0.01


@dataclass(frozen=True)
class RayleighFraction:
    """A time step given as a fraction of the Rayleigh time of the case's grains (dem.timestep)."""
    fraction: float

    def resolve(self, case: dict) -> float:
        g = case.grains
        return self.fraction * material(case).rayleigh_time(0.5 * g.diameter, g.density)


@dataclass(frozen=True)
class Configuration:
    """One point of the chart: model (a preset number; None: the case's [run] model),
    case-key overrides {section: {key: value}}, fluid ("model" or REFERENCE_FLUID), tight:
    a reference (a) run."""
    name: str
    model: int | None
    overrides: dict = field(default_factory=dict)
    fluid: str = "model"
    tight: bool = False

    @property
    def slug(self) -> str:
        """The configuration's folder name."""
        return "".join(c if c.isalnum() else "-" for c in self.name.lower()).strip("-")


def _c(name, model, fluid="model", **sections) -> Configuration:
    return Configuration(name, model, sections, fluid)


#: The tight settings (reference (a)) of every model: half the paper's dt (the drag refreshed
#: every 10 steps, 25 us, twice as often as the default), and for the disturbance models an
#: update every 0.1 ms on the fixed clock, solved to a relative residual of 1e-5
#: (docs/pareto.md: why not 0.05 ms and 1e-8, the chart's budget).
TIGHT_RUN = {"dt": 2.5e-6, "coupling_steps": 10}
TIGHT_DISTURBANCE = {"clock": "fixed", "interval": 1e-4, "tolerance": 1e-5}
#: The models with a disturbance (paper Table 2).
DISTURBED = presets_with(disturbed=True)

#: The chart's grid, one factor at a time around each model's defaults (docs/pareto.md):
#: the disturbance clock and kernel where there is a disturbance (models 4, 6), dt up to the
#: contact stability limit 0.3 T_R and the drag refresh interval where the contacts cost most
#: (models 1, 5), dt for model 4, the reference's grid.
GRID: tuple[Configuration, ...] = (
    _c("model 1", 1), _c("model 2", 2), _c("model 3", 3),
    _c("model 4", 4), _c("model 5", 5), _c("model 6", 6),
    _c("model 4, hold 10 %", 4, disturbance={"hold_tolerance": 0.1}),
    _c("model 4, fixed 0.25 ms", 4, disturbance={"clock": "fixed", "interval": 2.5e-4}),
    _c("model 4, fixed 1 ms", 4, disturbance={"clock": "fixed", "interval": 1e-3}),
    _c("model 4, oseen", 4, disturbance={"kernel": "oseen"}),
    _c("model 4, lagged", 4, disturbance={"solve": "lagged"}),
    _c("model 4, dt 0.3 T_R", 4, run={"dt": RayleighFraction(0.3)}),
    _c("model 6, hold 10 %", 6, disturbance={"hold_tolerance": 0.1}),
    _c("model 1, dt 0.3 T_R", 1, run={"dt": RayleighFraction(0.3)}),
    _c("model 1, coupling 50", 1, run={"coupling_steps": 50}),
    _c("model 5, dt 0.3 T_R", 5, run={"dt": RayleighFraction(0.3)}),
    _c("reference", None, REFERENCE_FLUID),
    _c("reference, 5 mm", None, REFERENCE_FLUID, reference={"cell_size": 5e-3}),
)
#: A tiny grid for trying the command and for the tests (``--quick``); the paper's literal
#: lagged update diverges on any packed bed (spectral radius of W > 1): a failed point.
QUICK_GRID: tuple[Configuration, ...] = (
    _c("model 1", 1), _c("model 4", 4),
    _c("model 4, hold 10 %", 4, disturbance={"hold_tolerance": 0.1}),
    _c("model 4, dt 0.3 T_R", 4, run={"dt": RayleighFraction(0.3)}),
    _c("model 4, lagged", 4, disturbance={"solve": "lagged"}),
    _c("reference", None, REFERENCE_FLUID),
)
#: Name of the configuration that is reference (b).
REFERENCE_NAME = "reference"


def tight_configuration(model: int) -> Configuration:
    """Reference (a) of ``model``: the model with TIGHT_RUN (and TIGHT_DISTURBANCE)."""
    over = {"run": dict(TIGHT_RUN)}
    if model in DISTURBED:
        over["disturbance"] = dict(TIGHT_DISTURBANCE)
    return Configuration(f"model {model}, tight", model, over, tight=True)


def with_tight_runs(grid) -> tuple[Configuration, ...]:
    """The grid plus the tight run of every model whose numerics it varies (a configuration
    with overrides); a model met only at its defaults gets none (the reference neither)."""
    models = sorted({c.model for c in grid
                     if c.fluid != REFERENCE_FLUID and not c.tight and c.overrides})
    names = {c.name for c in grid}
    return tuple(grid) + tuple(t for t in map(tight_configuration, models) if t.name not in names)


def configuration_case(base: casefile.Case, config: Configuration, seed: int) -> casefile.Case:
    """The validated case of one run: ``base`` with the seed and the configuration's overrides
    (CaseError naming the key if an override is not a valid case value)."""
    case = base.replace({"preparation": {"seed": seed}})
    for section, values in config.overrides.items():
        if section not in casefile.SCHEMA:
            raise casefile.CaseError(f"configuration '{config.name}' overrides an unknown section "
                                     f"[{section}]; known sections: " + ", ".join(casefile.SCHEMA))
        for key, value in values.items():
            if key not in casefile.SCHEMA[section]:
                raise casefile.CaseError(f"configuration '{config.name}' overrides [{section}] "
                                         f"{key}, which the case schema does not have; known keys: "
                                         + ", ".join(casefile.SCHEMA[section]))
            if isinstance(value, RayleighFraction):
                value = value.resolve(case)
            case = case.replace({section: {key: value}})
    return case


# -- worker side --------------------------------------------------------------------------
class _FluidRecorder:
    """The fluid velocity at the grains (m/s) at t = k SNAPSHOT_INTERVAL, k = 1, 2, ... until
    the run's T1, linearly interpolated between the two samples of the series around each t
    (runs of different dt sample at different times).

    For the reference, each grain's own contribution is removed as hybrid.studies.compare does:
    u = u_grid - s F / depth, F = -drag the force the grain puts on the fluid, s the
    reference fluid's self-mobility at its last step (hybrid.studies.fluid_errors.reference_mobility;
    None for a model run), depth: [reference] grain_depth (m).
    """

    def __init__(self, run, mobility=None, depth: float = 1.0):
        self.run = run
        self.mobility, self.depth = mobility, depth
        self.k = 1
        self.last: tuple[float, np.ndarray] | None = None
        self.index, self.u = [], []

    def __call__(self, sim, forces) -> None:
        if self.run.recorder.t1 is not None or forces.state is None:
            return
        u = forces.state.fluid_velocity.copy()
        if self.mobility is not None:
            s = self.mobility.at(forces.model.disturbance) / self.depth
            u += s * forces.drag_force(sim)
        while self.last is not None and sim.time >= self.k * SNAPSHOT_INTERVAL:
            t0, u0 = self.last
            w = (self.k * SNAPSHOT_INTERVAL - t0) / (sim.time - t0)
            self.index.append(self.k)
            self.u.append((u0 + w * (u - u0)).astype(np.float32))
            self.k += 1
        self.last = (sim.time, u)

    def save(self, path: Path) -> None:
        index = np.array(self.index, dtype=np.int64)
        np.savez_compressed(path, index=index, time=index * SNAPSHOT_INTERVAL,
                            u=np.array(self.u, dtype=np.float32).reshape(-1, self.run.n, 2))


#: (model, fluid) pairs this worker process has already run once (see warm_up).
_WARMED: set[tuple[int, str]] = set()


def warm_up(case: dict, pos: np.ndarray, model: int, fluid: str, case_name: str) -> None:
    """Run one output interval of the scene, thrown away, the first time a worker process
    meets (model, fluid): loading the compiled kernels is then not in a timed run's cost."""
    if (model, fluid) not in _WARMED:
        warm = SceneRun(case, pos, model=model, fluid=fluid, case_name=case_name)
        warm.advance(until_step=warm.per_output)
        _WARMED.add((model, fluid))


def simulate(out_dir: str, case: dict, bed: str, model: int, fluid: str, case_name: str) -> dict:
    """Worker: one run of the chart into out_dir (series.csv, summary.json, case.json, final
    or last good state, ChartRunFolder.fluid_at_grains); returns the summary's status, message
    and numbers.  ``case``: the run's Case as to_dict() (a task's arguments are JSON).

    The first run of a (model, fluid) in a worker process is preceded by :func:`warm_up`.
    """
    out = Path(out_dir)
    case = casefile.Case.from_dict(case)
    pos = np.load(bed)["pos"]
    warm_up(case, pos, model, fluid, case_name)
    run = SceneRun(case, pos, model=model, fluid=fluid, case_name=case_name)
    mobility = reference_mobility(case, model=model) if fluid == REFERENCE_FLUID else None
    recorder = _FluidRecorder(run, mobility, case.reference.grain_depth)
    run.advance(on_sample=recorder)
    summary = run.result(out).summary
    recorder.save(ChartRunFolder(out).fluid_at_grains)
    keep = ("status", "message", "simulated_time", "wall_seconds", "seconds_per_simulated_second",
            "force_model") + OUTCOMES
    findings = (summary.get("preflight") or {}).get("findings", [])
    return {**{k: summary.get(k) for k in keep},
            "preflight": "; ".join(f"{f['severity']} {f['key']}" for f in findings)}


# -- errors -------------------------------------------------------------------------------
def relative_error(value: float | None, ref: float | None) -> float | None:
    """|value - ref| / |ref| (-); None if either is missing or ref is 0."""
    if value is None or ref is None or ref == 0:
        return None
    return abs(value - ref) / abs(ref)


def range_error(value: float | None, lo: float, hi: float) -> float | None:
    """Relative distance of value outside [lo, hi] (-): 0 inside, (value - hi)/hi above,
    (lo - value)/lo below; None if value is missing."""
    if value is None:
        return None
    return (value - hi) / hi if value > hi else (lo - value) / lo if value < lo else 0.0


def fluid_velocity_error(run: dict, ref: dict, window_end: float) -> float | None:
    """Pooled relative L2 error of the fluid velocity at the grains (-).

    run, ref: {"index": (m,), "time": (m,), "u": (m, n, 2)} records (a run's
    ChartRunFolder.fluid_at_grains); snapshots pair by index (the same grain by its row: both start from the same bed) and count while
    both records' times are before window_end (s), the end of the fall.  Error:
    sqrt(sum |u_run - u_ref|^2) / sqrt(sum |u_ref|^2) over the paired snapshots and grains;
    None if nothing pairs or the reference velocity is zero throughout.
    """
    rows_r = {int(k): i for i, (k, t) in enumerate(zip(run["index"], run["time"])) if t < window_end}
    rows_f = {int(k): i for i, (k, t) in enumerate(zip(ref["index"], ref["time"])) if t < window_end}
    common = sorted(rows_r.keys() & rows_f.keys())
    if not common:
        return None
    a = np.asarray(run["u"], dtype=np.float64)[[rows_r[k] for k in common]]
    b = np.asarray(ref["u"], dtype=np.float64)[[rows_f[k] for k in common]]
    norm = float(np.sqrt(np.sum(b * b)))
    return float(np.sqrt(np.sum((a - b) ** 2))) / norm if norm > 0 else None


def outcome_error(errors: dict) -> float | None:
    """The largest relative error over OUTCOMES (-); None if any is missing."""
    vals = [errors.get(q) for q in OUTCOMES]
    return None if any(v is None for v in vals) else max(vals)


def run_errors(summary: dict, fluid: dict | None, ref_summary: dict | None,
               ref_fluid: dict | None) -> dict:
    """Errors of one run against a run reference (a) or (b): {quantity: relative error}."""
    if ref_summary is None or ref_summary.get("status") not in FINISHED:
        return {q: None for q in QUANTITIES + (OUTCOME,)}
    out = {q: relative_error(summary.get(q), ref_summary.get(q)) for q in OUTCOMES}
    t1s = [t for t in (summary.get("T1"), ref_summary.get("T1")) if t is not None]
    end = min(t1s) if t1s else math.inf
    out[FLUID] = (None if fluid is None or ref_fluid is None else
                  fluid_velocity_error(fluid, ref_fluid, end))
    out[OUTCOME] = outcome_error(out)
    return out


def experiment_errors(summary: dict) -> dict:
    """Errors of one run against the paper's experiment (c); no fluid velocity was measured."""
    exp = paper.values("experiment")
    out = {q: relative_error(summary.get(q), exp[q]) for q in ("T1", "T2")}
    for q in ("radius_all", "radius_90"):
        out[q] = range_error(summary.get(q), *exp[q])
    out[FLUID] = None
    out[OUTCOME] = outcome_error(out)
    return out


def reference_vs_experiment(points: dict) -> dict:
    """{quantity: mean error} of the reference (b) configuration against the experiment
    (panel c): how far the resolved fluid itself is from the laboratory; {} if it failed."""
    ref = points.get(REFERENCE_NAME, {}).get("errors", {}).get("c", {})
    return {q: v["mean"] for q, v in ref.items() if v.get("mean") is not None}


def pareto_front(points: list[tuple[float, float]]) -> list[int]:
    """Indices of the non-dominated points (cost, error), cheapest first.

    A point is dominated when another is no costlier and no less accurate and better in at
    least one; of exact duplicates the first is kept.  Points with a None or non-finite
    coordinate take no part.
    """
    ok = [i for i, (c, e) in enumerate(points)
          if c is not None and e is not None and math.isfinite(c) and math.isfinite(e)]
    order = sorted(ok, key=lambda i: (points[i][0], points[i][1], i))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def _stats(values: list) -> dict:
    vals = [v for v in values if v is not None]
    if not vals:
        return {"mean": None, "min": None, "max": None, "n": 0}
    return {"mean": float(np.mean(vals)), "min": float(min(vals)), "max": float(max(vals)),
            "n": len(vals)}


# -- the chart ----------------------------------------------------------------------------
@dataclass
class _Run:
    config: Configuration
    seed: int
    outcome: Outcome
    folder: Path

    @property
    def result(self) -> dict:
        return self.outcome.result

    @property
    def ok(self) -> bool:
        return self.result.get("status") in FINISHED

    def fluid(self) -> dict | None:
        path = ChartRunFolder(self.folder).fluid_at_grains
        if not path.is_file():
            return None
        with np.load(path) as z:
            return {k: z[k] for k in ("index", "time", "u")}


def _tasks(case, grid, beds, case_name) -> list[Task]:
    tasks = []
    weight = lambda c: (c.tight, c.fluid == REFERENCE_FLUID, c.model in DISTURBED)
    for seed, bed in beds.items():
        for cfg in sorted(grid, key=weight, reverse=True):      # costliest first, per seed
            run_case = configuration_case(case, cfg, seed)
            model = run_case.run.model if cfg.model is None else cfg.model
            tasks.append(Task(ParetoFolder.task_key(cfg.slug, seed), cfg.name, simulate,
                              {"case": run_case.to_dict(), "bed": str(bed), "model": model,
                               "fluid": cfg.fluid, "case_name": case_name}))
    return tasks


def prepare_beds(case: dict, case_dir: Path, seeds, progress: Callable[[str], None]) -> dict:
    """{seed: bed file} for every seed, preparing (and caching) the missing ones; each
    preparation's wall time (s) is logged and returned as "seconds" per seed."""
    beds, seconds = {}, {}
    for seed in seeds:
        c = case.replace({"preparation": {"seed": seed}})
        path = bed_path(c, case_dir)
        cached = path.is_file()
        t0 = time.perf_counter()
        load_or_prepare_bed(c, case_dir)
        seconds[seed] = time.perf_counter() - t0
        if not path.is_file():
            raise casefile.CaseError(f"the bed of seed {seed} could not be cached in {path.parent} "
                                     f"(the chart's workers read it from there); make that folder "
                                     f"writable")
        beds[seed] = path
        progress(f"bed of seed {seed}: " + ("cached" if cached else
                                            f"prepared in {seconds[seed]:.1f} s") + f" ({path})")
    return {"beds": beds, "seconds": seconds}


def check_reference_beds(case: dict, grid, beds: dict) -> None:
    """Refuse (CaseError, hybrid.core.reference_checks) a grid with a run of the resolved fluid
    on a bed it cannot hold, before any run starts; ``beds``: {seed: bed positions (or their
    .npz file, or None: not prepared yet, not checked)}."""
    for cfg in (c for c in grid if c.fluid == REFERENCE_FLUID):
        for seed, bed in beds.items():
            if bed is None:
                continue
            run_case = configuration_case(case, cfg, seed)
            pos = (_cached_bed(bed, run_case.grains.count, run_case.scene.dimension)
                   if isinstance(bed, Path) else bed)
            check_reference(run_case, pos)


def check_options(seeds: int, workers: int | None) -> None:
    """Refuse (casefile.OptionError) fewer than one seed or worker."""
    if seeds < 1:
        raise casefile.OptionError(f"--seeds {seeds}: the chart needs at least one prepared "
                                   f"bed, and its error bars several; e.g. --seeds 5 (the default)")
    if workers is not None and workers < 1:
        raise casefile.OptionError(f"--workers {workers}: at least one worker process is "
                                   f"needed; leave it out to use every core")


def run_pareto(case: dict, case_dir: Path, out_dir: Path, seeds: int = 5,
               grid: tuple[Configuration, ...] = GRID, case_name: str = "case",
               workers: int | None = None, executor: Executor | None = None,
               progress: Callable[[str], None] = log.info) -> dict:
    """Run the grid (with its tight runs) on seeds 1..``seeds`` and write the chart into out_dir.

    Returns the pareto.json dict.  A rerun reuses every finished run in out_dir/runs/.
    """
    check_options(seeds, workers)
    if not any(c.name == REFERENCE_NAME for c in grid):
        raise ValueError(f"the grid needs a configuration named {REFERENCE_NAME!r} (reference (b))")
    slugs = [c.slug for c in with_tight_runs(grid)]
    if len(set(slugs)) != len(slugs):
        raise ValueError("two configurations of the grid share a folder name: " + ", ".join(slugs))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    grid = with_tight_runs(grid)
    prepared = prepare_beds(case, Path(case_dir), range(1, seeds + 1), progress)
    check_reference_beds(case, grid, prepared["beds"])
    tasks = _tasks(case, grid, prepared["beds"], case_name)
    outcomes = run_tasks(tasks, out_dir, executor=executor, workers=workers, progress=progress,
                         label="pareto runs")
    by_key = {c.slug: c for c in grid}
    runs = [_Run(by_key[o.task.key.split("/")[1]], int(o.task.key.rsplit("seed", 1)[1]), o,
                 out_dir / o.task.key) for o in outcomes]
    report = _assemble(case, case_name, grid, runs, prepared, seeds)
    report["wall_seconds"] = time.perf_counter() - t0
    report["run_wall_seconds"] = sum(o.wall_seconds for o in outcomes if not o.cached)
    report["all_runs_wall_seconds"] = sum(o.wall_seconds for o in outcomes)
    folder = ParetoFolder(out_dir)
    _write_csv(folder.table, report["runs"])
    results.write_text(folder.data, json.dumps(report, indent=1))
    write_report(report, out_dir)
    return report


def _assemble(case, case_name, grid, runs: list[_Run], prepared, seeds) -> dict:
    """Errors of every run against the three references, per-configuration statistics and
    the Pareto fronts."""
    by = {(r.config.name, r.seed): r for r in runs}
    fluids: dict[tuple, dict | None] = {}

    def fluid_of(r: _Run):
        key = (r.config.name, r.seed)
        if key not in fluids:
            fluids[key] = r.fluid() if r.ok else None
        return fluids[key]

    rows = []
    for r in runs:
        res = r.result
        row = {"configuration": r.config.name, "model": r.config.model, "fluid": r.config.fluid,
               "tight": r.config.tight, "seed": r.seed, "status": res.get("status"),
               "message": res.get("message"), "preflight": res.get("preflight") or "",
               **{k: res.get(k) for k in ("simulated_time", "wall_seconds",
                                          "seconds_per_simulated_second") + OUTCOMES},
               "folder": str(r.folder), "cached": r.outcome.cached, "errors": {}}
        if r.ok:
            tight = (None if r.config.tight or r.config.fluid == REFERENCE_FLUID else
                     by.get((tight_configuration(r.config.model).name, r.seed)))
            ref = None if r.config.name == REFERENCE_NAME else by.get((REFERENCE_NAME, r.seed))
            for panel, other in (("a", tight), ("b", ref)):
                if other is None:
                    continue
                row["errors"][panel] = run_errors(res, fluid_of(r), other.result,
                                                  fluid_of(other) if other.ok else None)
            row["errors"]["c"] = experiment_errors(res)
        rows.append(row)

    points = {}
    for cfg in grid:
        mine = [row for row in rows if row["configuration"] == cfg.name]
        bad = [row for row in mine if row["status"] not in FINISHED]
        pt = {"configuration": cfg.name, "model": cfg.model, "fluid": cfg.fluid,
              "tight": cfg.tight, "overrides": _describe(cfg.overrides),
              "seeds": len(mine), "failed_seeds": len(bad),
              "status": "failed" if bad else "ok",
              "reason": bad[0]["message"] if bad else None,
              "failed_status": bad[0]["status"] if bad else None,
              "preflight": sorted({row["preflight"] for row in mine if row["preflight"]}),
              "cost": _stats([row["seconds_per_simulated_second"] for row in mine]),
              "errors": {}}
        for panel in PANELS:
            errs = [row["errors"].get(panel) for row in mine if not bad]
            if bad or not errs or any(e is None for e in errs):
                continue
            pt["errors"][panel] = {q: _stats([e[q] for e in errs]) for q in QUANTITIES + (OUTCOME,)}
        points[cfg.name] = pt

    fronts, cheapest = {}, {}
    names = list(points)
    for panel in PANELS:
        fronts[panel], cheapest[panel] = {}, {}
        for q in QUANTITIES + (OUTCOME,):
            xy = [(points[n]["cost"]["mean"], points[n]["errors"].get(panel, {}).get(q, {}).get("mean"))
                  for n in names]
            fronts[panel][q] = [names[i] for i in pareto_front(xy)]
            good = [i for i, (c, e) in enumerate(xy) if c is not None and e is not None
                    and e <= GOOD_ENOUGH]
            cheapest[panel][q] = names[min(good, key=lambda i: xy[i][0])] if good else None
    from hybrid.core.ns_reference import choose_physics  # py-pde: slow to import
    physics, why = choose_physics(case)
    panels = {**PANELS, "b": PANELS["b"].replace("resolved-fluid", f"{PHYSICS_NAMES[physics]}")}
    return {"case": case_name, "grains": case.grains.count, "seeds": list(range(1, seeds + 1)),
            "preparation_method": case.preparation.method,
            "bed_seconds": {str(k): v for k, v in prepared["seconds"].items()},
            "tight_settings": {"run": TIGHT_RUN, "disturbance (models 4, 6)": TIGHT_DISTURBANCE},
            "reference_model": case.run.model, "good_enough": GOOD_ENOUGH,
            "panels": panels, "reference_physics": {"physics": physics, "why": why},
            "reference_vs_experiment": reference_vs_experiment(points), "quantities": list(QUANTITIES) + [OUTCOME],
            "experiment": paper.values("experiment"),
            "points": points, "fronts": fronts, "cheapest_within": cheapest, "runs": rows}


def _describe(overrides: dict) -> str:
    parts = []
    for section, values in overrides.items():
        for key, value in values.items():
            v = f"{value.fraction:g} T_R" if isinstance(value, RayleighFraction) else f"{value!r}"
            parts.append(f"[{section}] {key} = {v}")
    return "; ".join(parts) or "defaults"


CSV_COLUMNS = ("configuration", "model", "fluid", "tight", "seed", "status", "preflight",
               "simulated_time", "wall_seconds", "seconds_per_simulated_second") + OUTCOMES


def _write_csv(path: Path, rows: list[dict]) -> None:
    """One row per run: its numbers and its error per reference and quantity (err_<panel>_<q>)."""
    err_cols = [f"err_{p}_{q}" for p in PANELS for q in QUANTITIES + (OUTCOME,)]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS + tuple(err_cols) + ("message",))
        for row in rows:
            errs = [row["errors"].get(p, {}).get(q) for p in PANELS for q in QUANTITIES + (OUTCOME,)]
            w.writerow([_cell(row[c]) for c in CSV_COLUMNS] + [_cell(e) for e in errs]
                       + [row["message"] or ""])


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
