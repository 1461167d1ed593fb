"""``hybrid sweep SWEEP.toml``: a grid or an ensemble of runs over case keys and seeds, on Dask.

A sweep file (docs/sweep.md) names a base case file, the seeds of the prepared beds, and
the case keys to vary, written ``"section.key"`` (or as TOML's dotted keys, section.key):

* ``[grid]``: every combination of the values of its keys (their product);
* ``[ensemble]``: lists of one length, taken together (the k-th value of each key in the
  k-th point: a zip), combined with the grid;
* ``[vary]``: one at a time: each listed value alone, every other key of the table at the
  base case's value, plus the base point itself, for every grid x ensemble point.  A change
  that leaves a point's run as it was (a key its force model does not read: a Stokeslet key
  for a model without the disturbance, a drag key for Stokes drag, eq. 3's options where no
  part reads phi) is left out and listed (:meth:`Sweep.not_applicable`);
* ``[set]``: single values applied to every run (e.g. ``"run.t_end" = 1.0``).

Every point x seed is one run of :func:`simulate_run`, the same run ``hybrid run`` makes of
that case and seed (its summary.json numbers, bit for bit), in its own folder
``OUT/runs/<point>/seed<k>/``, named to the workers by absolute paths (a cluster's workers
must see the same file system).  The runs go through :func:`hybrid.studies.ensemble.run_tasks` (its
cache: a rerun reuses every finished run; its progress line with an ETA; a failed run is a row
with its reason) on Dask (:mod:`hybrid.studies.cluster`).  The tables and plots are written by
:mod:`hybrid.studies.sweep_report`.
"""
from __future__ import annotations

import difflib
import itertools
import json
import logging
import shutil
import time
import tomllib
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numba
import numpy as np

from dem.timestep import TimeStepError
from hybrid.core import case as casefile
from hybrid.core import results
from hybrid.studies.ensemble import Task, run_tasks
from hybrid.core.layout import SweepFolder
from hybrid.core.runner import SceneRun, continue_run
from hybrid.core.scene import bed_path, check_time_step_of, load_or_prepare_bed
from hybrid.forces.from_case import force_model
from hybrid.forces.solid_fraction import SolidFraction
from hybrid.studies.pareto import warm_up

log = logging.getLogger(__name__)

#: the tables of a sweep file, and its top-level keys
TABLES = ("grid", "ensemble", "vary", "set")
TOP_KEYS = ("case", "seeds") + TABLES
#: outcome numbers of a run (summary.json keys) and its Table 4 features
OUTCOMES = ("T1", "T2", "T2-T1", "radius_all", "radius_90")
FEATURES = ("bouncing", "concentration_faster", "wall_effect")
COSTS = ("simulated_time", "wall_seconds", "seconds_per_simulated_second")
#: the key the seeds set; a sweep gives seeds with ``seeds``, never in a table
SEED_KEY = "preparation.seed"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: base case (validated, [set] applied), seeds, and the varied keys
    ("section.key" -> values) of the grid, of the ensemble and of the one-at-a-time table
    (vary: the values other than the base case's)."""
    name: str
    case_path: Path
    base: dict
    seeds: tuple[int, ...]
    grid: dict[str, list]
    ensemble: dict[str, list]
    fixed: dict[str, Any]
    vary: dict[str, list] = field(default_factory=dict)

    @property
    def varied(self) -> tuple[str, ...]:
        return tuple(self.grid) + tuple(self.ensemble) + tuple(self.vary)

    @property
    def vary_base(self) -> dict[str, Any]:
        """The base case's value of each [vary] key."""
        return {key: self.base.value(*_split(key, "[vary]")) for key in self.vary}

    def values(self, key: str) -> list:
        """The values a varied key takes, in order (a [vary] key: its base value first)."""
        if key in self.vary:
            return [self.vary_base[key], *self.vary[key]]
        return list((self.grid | self.ensemble)[key])

    def _crossed(self) -> list[dict[str, Any]]:
        grid = [dict(zip(self.grid, vs)) for vs in itertools.product(*self.grid.values())]
        ens = [dict(zip(self.ensemble, vs)) for vs in zip(*self.ensemble.values())] or [{}]
        return [{**g, **e} for g in grid for e in ens]

    def _one_at_a_time(self) -> tuple[list[dict], list[dict]]:
        """(points, left out): every grid x ensemble point at the [vary] base values, then each
        [vary] value alone; a change that does not alter the point's run is left out."""
        base = self.vary_base
        points, left = [], []
        for crossed in self._crossed():
            centre = {**crossed, **base}
            points.append(centre)
            if not self.vary:
                continue
            physics = run_physics(self.case_of(centre, self.seeds[0]))
            for key, values in self.vary.items():
                for value in values:
                    p = {**centre, key: value}
                    same = run_physics(self.case_of(p, self.seeds[0])) == physics
                    (left if same else points).append(p)
        return points, left

    def points(self) -> list[dict[str, Any]]:
        """Every point {key: value} (every varied key, base values included): the grid's
        product times the ensemble's zip, each with the [vary] changes one at a time."""
        return self._one_at_a_time()[0]

    def not_applicable(self) -> list[dict[str, Any]]:
        """The one-at-a-time points left out: their change does not alter the run."""
        return self._one_at_a_time()[1]

    def shown(self, point: dict) -> dict:
        """The point less its [vary] keys at their base value: what names it."""
        base = self.vary_base
        return {k: v for k, v in point.items() if not (k in base and v == base[k])}

    def case_of(self, point: dict, seed: int) -> dict:
        """The validated case of one run (CaseError naming the key if a value is refused)."""
        case = self.base
        for key, value in point.items():
            case = _set(case, key, value, f"point {describe(self.shown(point))}")
        return case.replace({"preparation": {"seed": seed}})

    def record(self) -> dict:
        """What the sweep is, as stored in its SweepFolder.record (a rerun with the same record continues)."""
        record = {"format": "hybrid-sweep", "case": str(self.case_path.resolve()),
                  "base": self.base.to_dict(), "seeds": list(self.seeds), "grid": self.grid,
                  "ensemble": self.ensemble, "set": self.fixed}
        return record | ({"vary": self.vary} if self.vary else {})   # earlier records hold


def run_physics(case: dict) -> str:
    """What a run of ``case`` computes, as text: equal for two cases whose runs are the same.
    The case less the sections read only through the force model ([force_model], [drag],
    [disturbance]), the force model built from them, and eq. 3's rule where a part reads phi."""
    fm = force_model(case)
    rest = {s: v for s, v in case.to_dict().items() if s not in ("force_model", "drag", "disturbance")}
    reads_phi = fm.drag.uses_solid_fraction or fm.added_mass.uses_solid_fraction
    return (json.dumps(rest, sort_keys=True) + repr(fm)
            + (repr(SolidFraction.from_case(case.force_model)) if reads_phi else ""))


def describe(point: dict) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in point.items()) or "the base case"


def slug(point: dict) -> str:
    """A point's folder name: key=value pairs, characters other than letters, digits, '.',
    '=', '-' and '+' made '_'; 'base' for the base case."""
    text = "_".join(f"{k}={v}" for k, v in point.items()) or "base"
    return "".join(c if c.isalnum() or c in ".=-+" else "_" for c in text)


# -- reading ------------------------------------------------------------------------------
def _split(key: str, where: str) -> tuple[str, str]:
    """("section", "key") of a "section.key" of the case schema; CaseError naming it if not."""
    section, _, name = key.partition(".")
    if key == SEED_KEY:
        raise casefile.CaseError(f"{where} \"{key}\": the seeds are given by the top-level key "
                                 f"seeds (e.g. seeds = 8 or seeds = [1, 2, 3]); remove it here")
    if section not in casefile.SCHEMA or name not in casefile.SCHEMA[section]:
        known = [f"{s}.{k}" for s, fields in casefile.SCHEMA.items() for k in fields]
        near = difflib.get_close_matches(key, known, n=1)
        hint = f" Did you mean \"{near[0]}\"?" if near else ""
        raise casefile.CaseError(f"{where} \"{key}\" is not a case key: write "
                                 f"\"section.key\" of the case file, e.g. \"disturbance.zones\" "
                                 f"or \"run.model\".{hint}")
    return section, name


def _set(case: casefile.Case, key: str, value: Any, where: str) -> casefile.Case:
    """``case`` with the sweep key "section.key" set to ``value``."""
    section, name = _split(key, where)
    try:
        return case.replace({section: {name: value}})
    except casefile.CaseError as exc:
        raise casefile.CaseError(f"{where}: {exc}") from None


def _flat(table: dict, name: str) -> dict[str, Any]:
    """{"section.key": value} of a table written with quoted or dotted keys."""
    out = {}
    for k, v in table.items():
        items = ({f"{k}.{k2}": v2 for k2, v2 in v.items()} if isinstance(v, dict) else {k: v})
        for key, value in items.items():
            if isinstance(value, dict):
                raise casefile.CaseError(f"[{name}] \"{key}\" is a table: give \"section.key\" "
                                         f"= a value (or a list of values)")
            out[key] = value
    return out


def _seeds(raw) -> tuple[int, ...]:
    fix = "give seeds = K (seeds 1..K) or a list of distinct whole numbers >= 0, e.g. [1, 2, 3]"
    if isinstance(raw, int) and not isinstance(raw, bool):
        if raw < 1:
            raise casefile.CaseError(f"seeds = {raw}: at least one seed is needed; {fix}")
        return tuple(range(1, raw + 1))
    if (isinstance(raw, list) and raw and all(isinstance(s, int) and not isinstance(s, bool)
                                              and s >= 0 for s in raw)
            and len(set(raw)) == len(raw)):
        return tuple(raw)
    raise casefile.CaseError(f"seeds = {raw!r} is not a seed count or a list of seeds; {fix}")


def load(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every value is checked through the case schema, and
    every point's case (with each seed) for consistency and its time step, before any run."""
    path = Path(path)
    if not path.is_file():
        raise casefile.CaseError(f"sweep file '{path}' does not exist; give the path of a TOML "
                                 f"sweep file, e.g. cases/sweep_quick.toml")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise casefile.CaseError(f"sweep file '{path}' is not valid TOML: {exc}. Fix the line "
                                 f"it names.") from None
    for key in raw:
        if key not in TOP_KEYS:
            near = difflib.get_close_matches(key, TOP_KEYS, n=1)
            hint = f" Did you mean '{near[0]}'?" if near else ""
            raise casefile.CaseError(f"unknown key '{key}' in the sweep file.{hint} Known keys: "
                                     + ", ".join(TOP_KEYS) + " (docs/sweep.md)")
    if not isinstance(raw.get("case"), str):
        raise casefile.CaseError("the sweep file needs case = \"CASE.toml\": the base case file, "
                                 "relative to the sweep file")
    case_path = (path.parent / raw["case"])
    try:
        base = casefile.load(case_path)
    except casefile.CaseError as exc:
        raise casefile.CaseError(f"case = \"{raw['case']}\": {exc}") from None
    seeds = _seeds(raw.get("seeds", 1))
    tables = {}
    for name in TABLES:
        table = raw.get(name, {})
        if not isinstance(table, dict):
            raise casefile.CaseError(f"'{name}' must be a table: write [{name}] followed by "
                                     f"\"section.key\" = ... lines")
        tables[name] = _flat(table, name)
    seen = {}
    for name, table in tables.items():
        for key in table:
            if key in seen:
                raise casefile.CaseError(f"\"{key}\" is in both [{seen[key]}] and [{name}]; "
                                         f"give each key in one table")
            seen[key] = name
    fixed = tables["set"]
    for key, value in fixed.items():
        base = _set(base, key, value, f"[set] \"{key}\"")
    for name in ("grid", "ensemble", "vary"):
        for key, values in tables[name].items():
            where = f"[{name}] \"{key}\""
            _split(key, where)
            if not isinstance(values, list) or not values:
                raise casefile.CaseError(f"{where} = {values!r}: give a non-empty list of "
                                         f"values, e.g. [\"i\", \"ii\"] (a single value goes in "
                                         f"[set])")
            if name != "ensemble" and len({json.dumps(v) for v in values}) != len(values):
                raise casefile.CaseError(f"{where} = {values!r} names a value twice; name each "
                                         f"once")
            for v in values:                       # each value alone, so the message names it
                _set(base, key, v, f"{where} value {v!r}")
                section, field_name = _split(key, where)
                if name == "vary" and json.dumps(v) == json.dumps(base.value(section, field_name)):
                    raise casefile.CaseError(f"{where} value {v!r} is the base case's value: "
                                             f"the base point runs it already; list only the "
                                             f"other values")
    lengths = {len(v) for v in tables["ensemble"].values()}
    if len(lengths) > 1:
        raise casefile.CaseError("the lists of [ensemble] are taken together (k-th values in "
                                 "the k-th point) and must have one length; they have "
                                 + ", ".join(f"\"{k}\": {len(v)}" for k, v in
                                             tables["ensemble"].items()))
    zipped = [json.dumps(vs) for vs in zip(*tables["ensemble"].values())]
    if len(set(zipped)) != len(zipped):          # a value may repeat in one list, not a point
        raise casefile.CaseError("[ensemble] names a point twice (the same k-th values of "
                                 "every list): " + ", ".join(sorted({z for z in zipped
                                                                     if zipped.count(z) > 1}))
                                 + "; name each point once")
    sweep = Sweep(path.stem, case_path, base, seeds, tables["grid"], tables["ensemble"], fixed,
                  tables["vary"])
    _check_points(sweep)
    return sweep


def _check_points(sweep: Sweep) -> None:
    for point in sweep.points():
        case = sweep.case_of(point, sweep.seeds[0])
        try:
            check_time_step_of(case)
        except TimeStepError as exc:
            raise casefile.CaseError(f"point {describe(sweep.shown(point))}: [run] dt: "
                                     f"{exc}") from None


# -- worker side --------------------------------------------------------------------------
def simulate_run(out_dir: str, case: dict, bed: str, case_name: str) -> dict:
    """Worker: the run ``hybrid run`` makes of ``case`` (a Case's to_dict(): a task's
    arguments are JSON) from the bed file ``bed`` (the same
    SceneRun, continued with continue_run into out_dir: series.csv, summary.json, frames,
    final or last good state).  Returns its status, message, outcomes, features (yes and the
    deciding value), costs and the numba thread count of this worker process; a case the
    pre-run stability check refuses is status "refused" with its reason (hybrid run: exit 2).
    """
    threads = {"numba_threads": int(numba.config.NUMBA_NUM_THREADS)}
    case = casefile.Case.from_dict(case)
    pos = np.load(bed)["pos"]
    run = SceneRun(case, pos, case_name=case_name)
    refused = [f["message"] for f in (run.preflight or {}).get("findings", [])
               if f["severity"] == "refuse"]
    if refused:
        return {"status": "refused", "message": " ".join(refused), **threads}
    warm_up(case, pos, run.model, "model", case_name)
    s = continue_run(run, Path(out_dir), show_progress=False).summary
    feats = s.get("features") or {}
    return {"status": s["status"], "message": s["message"], **{k: s.get(k) for k in OUTCOMES},
            **{k: (feats.get(k) or {}).get("yes") for k in FEATURES},
            **{f"{k}_value": (feats.get(k) or {}).get("value") for k in FEATURES},
            **{k: s.get(k) for k in COSTS}, **threads}


# -- the sweep ----------------------------------------------------------------------------
def claim(out: Path, sweep: Sweep, overwrite: bool, extend: bool = False) -> bool:
    """Open ``out`` for ``sweep``: a new or empty folder, the folder of the same sweep (it
    continues: True), with ``extend`` the folder of another sweep (its tables are removed, its
    runs kept for reuse: True), or with ``overwrite`` a results folder whose earlier contents
    hybrid wrote are removed.  Anything else is refused (DataFileError)."""
    folder = SweepFolder(out)
    record = None
    if folder.is_marked():
        folder.format_version()
        try:
            record = json.loads(folder.record.read_text())
        except (OSError, ValueError):
            record = None
        if record == json.loads(json.dumps(sweep.record())):
            return True
        if record is not None and extend and not overwrite:
            _remove_tables(folder)
            return True
        if not overwrite and folder.holds_results():
            what = ("the results of a run, not of a sweep" if record is None else
                    "another sweep (a different sweep file, base case or values)")
            fix = "" if record is None else ("--extend to reuse its finished runs that this "
                                             "sweep also has, ")
            raise results.DataFileError(f"{out} already holds {what}; add {fix}--overwrite to "
                                        f"replace it, or give --out a new folder")
        if record is not None:
            folder.remove_runs()
            _remove_tables(folder)
        folder.clear()
    folder.open()
    return False


def _remove_tables(folder: SweepFolder) -> None:
    """Remove a sweep folder's tables, plots, report and sweep record (not its runs)."""
    for p in folder.tables():
        p.unlink()


def prune_runs(out: Path, todo: list[Task]) -> list[str]:
    """Remove the run folders under out/runs/ that no task of ``todo`` has (the runs of the
    sweep an --extend replaced that this one lacks); their keys."""
    keep = {t.key for t in todo}
    gone = []
    for folder in SweepFolder(out).run_folders():
        key = folder.relative_to(out).as_posix()
        if key not in keep and folder.is_dir():
            shutil.rmtree(folder)
            gone.append(key)
    for point in SweepFolder(out).points():
        if point.is_dir() and not any(point.iterdir()):
            point.rmdir()
    return gone


def prepare_bed(case: dict, case_dir: str) -> float:
    """Worker: prepare and cache the bed of ``case`` in case_dir/beds/; its wall time (s)."""
    t0 = time.perf_counter()
    load_or_prepare_bed(case, Path(case_dir))
    return time.perf_counter() - t0


def prepare_beds(sweep: Sweep, progress: Callable[[str], None],
                 executor: Executor | None = None) -> dict[tuple[str, int], Path]:
    """{(point slug, seed): bed file}, preparing (and caching beside the base case) each
    distinct bed once (a point that varies a [grains] or [preparation] key has its own).  The
    missing beds are prepared on ``executor`` side by side (in this process without one)."""
    case_dir = sweep.case_path.parent.resolve()    # workers elsewhere read the beds by name
    beds, missing = {}, {}
    for point in sweep.points():
        for seed in sweep.seeds:
            case = sweep.case_of(point, seed)
            path = bed_path(case, case_dir)
            if not path.is_file():
                missing.setdefault(path, case)
            beds[slug(sweep.shown(point)), seed] = path
    progress(f"beds: {len(set(beds.values()))} in all, {len(missing)} to prepare")
    if executor is None:
        done = {path: prepare_bed(case, str(case_dir)) for path, case in missing.items()}
    else:
        futures = {path: executor.submit(prepare_bed, case, str(case_dir))
                   for path, case in missing.items()}
        done = {path: fut.result() for path, fut in futures.items()}
    for path, seconds in done.items():
        if not path.is_file():
            raise casefile.CaseError(f"the bed {path.name} could not be cached in {path.parent} "
                                     f"(the sweep's workers read it from there); make that "
                                     f"folder writable")
        progress(f"bed of seed {missing[path].preparation.seed} prepared in "
                 f"{seconds:.1f} s ({path})")
    return beds


def tasks(sweep: Sweep, beds: dict) -> list[Task]:
    """One task per point and seed, key runs/<point>/seed<k>, grouped by point (the ETA)."""
    out = []
    for point in sweep.points():
        s = slug(sweep.shown(point))
        for seed in sweep.seeds:
            out.append(Task(SweepFolder.task_key(s, seed), s, simulate_run,
                            {"case": sweep.case_of(point, seed).to_dict(),
                             "bed": str(beds[s, seed]),
                             "case_name": sweep.case_path.stem}))
    return out


def run_rows(sweep: Sweep, out: Path, executor: Executor, workers: int,
             overwrite: bool = False, progress: Callable[[str], None] = log.info,
             extend: bool = False) -> list[dict]:
    """Claim ``out`` (``claim``), prepare the beds, run (or reuse) every run; one row per run
    (the point's values, seed, simulate_run's result, reused, folder), in the order of the
    points."""
    out = Path(out)
    if claim(out, sweep, overwrite, extend):
        progress(f"continuing the sweep in {out}/: finished runs are reused")
    results.write_text(SweepFolder(out).record, json.dumps(sweep.record(), indent=1))
    beds = prepare_beds(sweep, progress, executor)
    todo = tasks(sweep, beds)
    gone = prune_runs(out, todo)
    if gone:
        progress(f"removed {len(gone)} runs this sweep does not have: {', '.join(gone)}")
    outcomes = run_tasks(todo, out.resolve(), executor=executor, workers=workers, progress=progress,
                         label="sweep runs")
    points = {slug(sweep.shown(p)): p for p in sweep.points()}
    rows = []
    for o in outcomes:
        s, seed = o.task.key.split("/")[1], int(o.task.key.rsplit("seed", 1)[1])
        rows.append({**points[s], "seed": seed, **o.result, "reused": o.cached,
                     "folder": str(Path(o.task.key))})
    return rows
