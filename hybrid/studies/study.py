"""``hybrid study``: the preset force models (PRESETS, paper Table 2) from one prepared bed,
set beside the paper.

Runs each model with :func:`hybrid.core.runner.run_scene` into ``out_dir/model<N>/`` (each with
its own figures, :func:`hybrid.post.figures.run_figures`), then writes into ``out_dir``:

* fig5.png: xrange, mean y and mean v_y of all models overlaid (paper Fig. 5);
* fig6.png: max / min y, one panel per model (paper Fig. 6);
* report.md: the runs (status, reason, wall time), Tables 3, 4 and 5 of the paper with our
  numbers, the paper's, the experiment's and the differences, and how to read them;
* report.json: the same numbers.

A run that fails (run_scene's status "failed", e.g. a diverging disturbance) is reported as
failed with its reason and whatever it measured before stopping; a run whose run_scene raised
is reported with status "error" and the exception text; Ctrl-C (status "interrupted") ends
the study, the models not run are listed as "skipped".  Nothing is left out.
"""
from __future__ import annotations

import json
import math
import traceback
from pathlib import Path

import numpy as np

from hybrid.core import paper, results, runner
from hybrid.post.figures import fig5, fig6, frame_files, run_figures
from hybrid.forces import PRESETS, numbers_text
from hybrid.core.layout import RunFolder, StudyFolder, SweepFolder
from hybrid.core.metrics import RADII_MEASURE
from hybrid.core.observers.progress import PROGRESS
from hybrid.core.status import FINISHED
from hybrid.errors import CaseError
from hybrid.studies.sweep import Sweep, run_rows
from hybrid.studies.sweep_report import plot, stats, write_csv

TIMES = ("T1", "T2", "T2-T1")
FEATURES = (("bouncing", "bouncing"),
            ("concentration_faster", "higher concentration moves faster"),
            ("wall_effect", "wall effect"))
RADII = (("radius_all", "all grains"), ("radius_90", "90 % of the grains"))


def _num(v):
    """A JSON-safe float (None for missing or non-finite)."""
    if v is None or isinstance(v, bool):
        return v
    v = float(v)
    return v if math.isfinite(v) else None


def _diff(a, b):
    return None if a is None or b is None else a - b


def _outside(v, rng):
    """Distance (same units) of v outside the interval rng = (lo, hi); 0 inside; signed."""
    if v is None:
        return None
    lo, hi = rng
    return v - hi if v > hi else v - lo if v < lo else 0.0


def _run_one(case, bed, m, out_dir, t_end, show_progress, case_name) -> dict:
    run_dir = StudyFolder(out_dir).run(m).path
    try:
        result = runner.run_scene(case, bed, model=m, out_dir=run_dir, t_end=t_end,  # (tests
                                  show_progress=show_progress, case_name=case_name)  # replace it)
    except Exception as exc:                      # noqa: BLE001 - reported, the study goes on
        return {"model": m, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(), "summary": None, "series": None,
                "dir": str(run_dir)}
    s = result.summary
    return {"model": m, "status": s["status"], "message": s["message"], "summary": s,
            "series": result.series, "dir": str(run_dir)}


def _figures_of(run: dict) -> tuple[list[str], str | None]:
    """Per-run figures; (names written, note on why snapshots are missing or None)."""
    d = Path(run["dir"])
    if not d.is_dir():
        return [], "no results folder"
    try:
        written = [p.name for p in run_figures(d)]
    except Exception as exc:                      # noqa: BLE001 - a figure must not end a study
        return [], f"figures failed: {type(exc).__name__}: {exc}"
    note = None if frame_files(d) else (f"no {RunFolder.FRAMES}/ folder in the results, so no "
                                        f"snapshots")
    return written, note


def _tables(runs: list[dict]) -> dict:
    exp = paper.values("experiment")
    t3, t4, t5 = {}, {}, {}
    for r in runs:
        m = r["model"]
        s = r["summary"] or {}
        p = paper.values(m)
        t3[m] = {k: {"ours": _num(s.get(k)), "paper": p[k], "experiment": exp[k],
                     "ours_minus_paper": _diff(_num(s.get(k)), p[k]),
                     "ours_minus_experiment": _diff(_num(s.get(k)), exp[k])} for k in TIMES}
        feats = s.get("features") or {}
        t4[m] = {}
        for k, _ in FEATURES:
            f = feats.get(k) or {}
            ours = f.get("yes") if f else None
            t4[m][k] = {"ours": ours, "value": _num(f.get("value")), "unit": f.get("unit"),
                        "threshold": _num(f.get("threshold")), "paper": p[k],
                        "experiment": exp[k],
                        "agrees_with_paper": None if ours is None else ours == p[k],
                        "agrees_with_experiment": None if ours is None else ours == exp[k]}
        t5[m] = {}
        for k, _ in RADII:
            ours = _num(s.get(k))
            t5[m][k] = {"ours": ours, "paper": p[k], "experiment": list(exp[k]),
                        "ours_minus_paper": _diff(ours, p[k]),
                        "outside_experiment": _outside(ours, exp[k]),
                        "final": bool(s.get("radii_final", False))}
    return {"table3": t3, "table4": t4, "table5": t5}


def run_study(case: dict, bed: np.ndarray, out_dir, models=tuple(PRESETS),
              t_end: float | None = None, show_progress: bool = True,
              case_name: str = "case") -> dict:
    """Run ``models`` from the same bed into out_dir/model<N>/ and write the study report
    (report.md, report.json, fig5.png, fig6.png) into out_dir.  Returns the report dict.

    out_dir becomes a results folder (hybrid.core.layout.StudyFolder.open: a non-empty folder that
    is not one is refused, DataFileError); ``hybrid study`` claims it first (--overwrite)."""
    folder = StudyFolder(out_dir).open()
    out_dir = folder.path
    models = [int(m) for m in models]
    for m in models:
        if m not in PRESETS:
            raise ValueError(f"model {m} is not one of the presets {numbers_text()} (paper Table 2)")
    runs = []
    interrupted = None
    for m in models:
        if interrupted is not None:
            runs.append({"model": m, "status": "skipped", "summary": None, "series": None,
                         "message": f"not run: the study was interrupted during model {interrupted}",
                         "dir": str(folder.run(m).path)})
            continue
        if show_progress:
            PROGRESS.info("[study] model %s", m)
        run = _run_one(case, bed, m, out_dir, t_end, show_progress, case_name)
        run["figures"], run["snapshots_note"] = (_figures_of(run) if run["status"] != "error"
                                                 else ([], "the run raised an error"))
        if show_progress and run["status"] not in FINISHED:
            PROGRESS.info("[study] model %s: %s: %s", m, run["status"], run["message"])
        if run["status"] == "interrupted":
            interrupted = m
        runs.append(run)

    plotted = [(f"model {r['model']}", r["series"]) for r in runs
               if r["series"] is not None and len(r["series"])]
    figures = []
    if plotted:
        figures.append(fig5(plotted, folder.fig5).name)
        figures.append(fig6(plotted, folder.fig6).name)

    report = {
        "case": case_name, "grains": case.grains.count, "models": models,
        "dimension": case.scene.dimension,
        "t_end": case.run.t_end if t_end is None else t_end,
        "interrupted": interrupted, "figures": figures,
        "runs": {str(r["model"]): {
            "status": r["status"], "message": r["message"], "dir": r["dir"],
            "force_model": (r["summary"] or {}).get("force_model"),
            "wall_seconds": _num((r["summary"] or {}).get("wall_seconds")),
            "simulated_time": _num((r["summary"] or {}).get("simulated_time")),
            "seconds_per_simulated_second":
                _num((r["summary"] or {}).get("seconds_per_simulated_second")),
            "figures": r.get("figures", []), "snapshots_note": r.get("snapshots_note"),
            **({"traceback": r["traceback"]} if "traceback" in r else {}),
        } for r in runs},
    }
    report.update({k: {str(m): v for m, v in t.items()} for k, t in _tables(runs).items()})
    results.write_text(folder.report_data, json.dumps(report, indent=2))
    results.write_text(folder.report, markdown(report))
    return report


# -- markdown -------------------------------------------------------------------------
def _f(v, scale=1.0, digits=3, signed=False):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (list, tuple)):
        return "-".join(_f(x, scale, digits) for x in v)
    x = v * scale
    if signed:
        return f"{x:+.{digits}g}"
    return f"{x:.{digits}g}"


def _yn(v):
    return "-" if v is None else ("yes" if v else "no")


def _label(report, m):
    st = report["runs"][m]["status"]
    return f"{m}" if st in FINISHED else f"{m} ({st})"


def markdown(r: dict) -> str:
    """report.md from the report dict run_study returns."""
    ms = [str(m) for m in r["models"]]
    L = [f"# Force-model study: {r['case']}", "",
         f"{r['grains']} grains released from the same prepared bed, force models "
         f"{', '.join(ms)} of the paper's Table 2, each run to settling or t_end = "
         f"{_f(r['t_end'])} s. The paper's numbers are for its scene (450 grains, 0.1 m drop); "
         f"see docs/study.md.", ""]
    if r["interrupted"] is not None:
        L += [f"**The study was interrupted during model {r['interrupted']}**; later models "
              f"were not run.", ""]
    L += ["## Runs", "",
          "| model | force model | status | reason | simulated (s) | wall time (s) | "
          "wall s per simulated s |", "|---|---|---|---|---|---|---|"]
    for m in ms:
        x = r["runs"][m]
        msg = (x["message"] or "").replace("|", "\\|").replace("\n", " ")
        L.append(f"| {m} | {x['force_model'] or '-'} | {x['status']} | {msg} | "
                 f"{_f(x['simulated_time'])} | {_f(x['wall_seconds'])} | "
                 f"{_f(x['seconds_per_simulated_second'])} |")
    bad = [m for m in ms if r["runs"][m]["status"] not in FINISHED]
    if bad:
        L += ["", "Runs marked failed, error, interrupted or skipped did not finish: their numbers "
              "below are what they measured before stopping (or none), not results."]

    L += ["", "## Figures", ""]
    if r["figures"]:
        L += ["Fig. 5 (all models): horizontal spread, mean height and mean vertical velocity "
              "against time.", "", f"![Fig. 5]({RunFolder.FIG5})", "",
              "Fig. 6: highest (thick) and lowest (thin) grain centre against time, one panel "
              "per model.", "", f"![Fig. 6]({RunFolder.FIG6})", ""]
    else:
        L += ["No run produced a time series, so there are no figures.", ""]
    L += ["Per model (Figs. 7-8 style snapshots where the run wrote frames):", ""]
    for m in ms:
        x = r["runs"][m]
        d = StudyFolder.RUN.format(m)
        figs = ", ".join(f"[{n}]({d}/{n})" for n in x["figures"]) or "none"
        note = f" ({x['snapshots_note']})" if x["snapshots_note"] else ""
        L.append(f"- model {m}: {figs}{note}")

    t3 = r["table3"]
    L += ["", "## Table 3: settling times (s)", "",
          "T1: first contact with the base; T2: all grains settled. Experiment: T1 0.47 s, "
          "T2 0.95 s, T2 - T1 0.47 s (the paper compares T1 only: some sand jams in the "
          "experiment's container).", "",
          "| quantity | model | ours | paper | experiment | ours - paper | ours - experiment |",
          "|---|---|---|---|---|---|---|"]
    for k in TIMES:
        for m in ms:
            c = t3[m][k]
            L.append(f"| {k} | {_label(r, m)} | {_f(c['ours'])} | {_f(c['paper'])} | "
                     f"{_f(c['experiment'])} | {_f(c['ours_minus_paper'], signed=True)} | "
                     f"{_f(c['ours_minus_experiment'], signed=True)} |")

    t4 = r["table4"]
    L += ["", "## Table 4: features", "",
          "Ours: yes/no with the number that decided it (threshold in brackets; criteria in "
          "hybrid/core/metrics.py). The experiment shows no bouncing, higher concentration moving "
          "faster, and a wall effect.", "",
          "| model | feature | ours (number; threshold) | paper | experiment | agrees with paper "
          "| agrees with experiment |", "|---|---|---|---|---|---|---|"]
    for m in ms:
        for k, name in FEATURES:
            c = t4[m][k]
            num = "" if c["ours"] is None else f" ({_f(c['value'], digits=2)}; {_f(c['threshold'])})"
            L.append(f"| {_label(r, m)} | {name} | {_yn(c['ours'])}{num} | {_yn(c['paper'])} | "
                     f"{_yn(c['experiment'])} | {_yn(c['agrees_with_paper'])} | "
                     f"{_yn(c['agrees_with_experiment'])} |")

    t5 = r["table5"]
    L += ["", "## Table 5: radii of the settled pile (mm)", "",
          f"Ours: {RADII_MEASURE[r.get('dimension', 2)]}. "
          "'outside experiment': how far ours lies beyond the experiment's range (0 inside). "
          "A * marks radii of a run that did not settle (its last state).", "",
          "| radius | model | ours | paper | experiment | ours - paper | outside experiment |",
          "|---|---|---|---|---|---|---|"]
    for k, name in RADII:
        for m in ms:
            c = t5[m][k]
            star = "" if c["final"] or c["ours"] is None else " *"
            L.append(f"| {name} | {_label(r, m)} | {_f(c['ours'], 1e3)}{star} | "
                     f"{_f(c['paper'], 1e3)} | {_f(c['experiment'], 1e3)} | "
                     f"{_f(c['ours_minus_paper'], 1e3, signed=True)} | "
                     f"{_f(c['outside_experiment'], 1e3, signed=True)} |")

    L += ["", "## How to read this", "",
          "Each row sets one of our runs beside the paper's published value for the same force "
          "model and beside the laboratory experiment; 'ours - paper' is positive where our run "
          "is slower (times) or wider (radii) than the paper's. The paper's Table 3-5 numbers "
          "belong to its 450-grain scene; on a smaller or differently prepared case only the "
          "ordering between models and the features (Table 4) are comparable, not the values. "
          "A feature is decided by one number against a fixed threshold, so a number close to "
          "its threshold is a weak yes or no. The paper's own reading: the most realistic model "
          "shows all three experimental features (model 4 in the paper), while models 1-3 come "
          "closest to the experiment's radii. A run that failed or was not settled by t_end is "
          "marked in the model column; its T2 and radii are missing or provisional.", ""]
    return "\n".join(L)


# -- over prepared beds: hybrid study --seeds K -----------------------------------------------
def seeds_sweep(case: dict, case_path: Path, models, seeds: int):
    """The sweep of ``hybrid study --seeds K``: ``models`` ([run] model) x beds 1..K of ``case``."""
    if seeds < 1:
        raise CaseError(f"--seeds {seeds}: at least one prepared bed is needed; e.g. --seeds 8")
    return Sweep(f"{Path(case_path).stem}-study", Path(case_path), case,
                 tuple(range(1, seeds + 1)), {"run.model": [int(m) for m in models]}, {}, {})


def _seed_tables(rows: list[dict], models) -> dict:
    """Tables 3-5 over the finished seeds of each model: mean, sd, n beside the paper."""
    exp = paper.values("experiment")
    out = {"runs": {}, "table3": {}, "table4": {}, "table5": {}}
    for m in models:
        mine = [r for r in rows if r["run.model"] == m]
        ok = [r for r in mine if r.get("status") in FINISHED]
        p = paper.values(m)
        out["runs"][str(m)] = {
            "runs": len(mine), "finished": len(ok),
            "cost": stats(r.get("seconds_per_simulated_second") for r in ok),
            "failed": [{"seed": r["seed"], "status": r.get("status"), "message": r.get("message")}
                       for r in mine if r.get("status") not in FINISHED]}
        out["table3"][str(m)] = {k: {**stats(r.get(k) for r in ok), "paper": p[k],
                                     "experiment": exp[k]} for k in TIMES}
        out["table4"][str(m)] = {k: {"yes": sum(r.get(k) is True for r in ok),
                                     "n": sum(r.get(k) is not None for r in ok),
                                     "value": stats(r.get(f"{k}_value") for r in ok),
                                     "paper": p[k], "experiment": exp[k]} for k, _ in FEATURES}
        out["table5"][str(m)] = {k: {**stats(r.get(k) for r in ok), "paper": p[k],
                                     "experiment": list(exp[k])} for k, _ in RADII}
    return out


def run_seed_study(sweep, out_dir, executor, workers: int, overwrite: bool = False,
                   progress=None) -> dict:
    """Run (or reuse) the sweep of :func:`seeds_sweep` and write report.md and report.json
    (Tables 3-5, mean +- sd over the beds) with the sweep's table and plot (sweep.csv,
    sweep_run.model.png) into out_dir.  Returns the report dict."""
    out_dir = Path(out_dir)
    rows = run_rows(sweep, out_dir, executor, workers, overwrite,
                    progress or (lambda msg: PROGRESS.info("[study] %s", msg)))
    models = sweep.grid["run.model"]
    folder = SweepFolder(out_dir)
    write_csv(folder.table, sweep.varied, rows)
    report = {"case": sweep.case_path.stem, "grains": sweep.base.grains.count,
              "models": models, "seeds": list(sweep.seeds), "t_end": sweep.base.run.t_end,
              "figures": plot(sweep, rows, out_dir), **_seed_tables(rows, models)}
    results.write_text(folder.report_data, json.dumps(report, indent=2))
    results.write_text(folder.report, seeds_markdown(report))
    return report


def _ms(s: dict, scale: float = 1.0) -> str:
    """mean +- sd (n) of a stats dict."""
    if s["mean"] is None:
        return "-"
    return f"{s['mean'] * scale:.3g} +- {s['sd'] * scale:.2g} ({s['n']})"


def seeds_markdown(r: dict) -> str:
    """report.md of :func:`run_seed_study`."""
    ms = [str(m) for m in r["models"]]
    k = len(r["seeds"])
    L = [f"# Force-model study over {k} prepared beds: {r['case']}", "",
         f"{r['grains']} grains; force models {', '.join(ms)} of the paper's Table 2, each "
         f"released from the beds of seeds {r['seeds'][0]}..{r['seeds'][-1]} and run to settling "
         f"or t_end = {_f(r['t_end'])} s. Each number is the mean +- the sample standard "
         f"deviation over the finished runs, with their count in brackets (T2: the runs that "
         f"settled). One row per run: {SweepFolder.TABLE}. The paper's numbers are for its 450-grain "
         f"scene (docs/study.md).", "",
         "## Runs", "", "| model | finished | wall s per simulated s | failed (seed: reason) |",
         "|---|---|---|---|"]
    for m in ms:
        x = r["runs"][m]
        bad = "; ".join(f"{f['seed']}: {f['status']}: {f['message']}" for f in x["failed"])
        L.append(f"| {m} | {x['finished']}/{x['runs']} | {_ms(x['cost'])} | "
                 f"{bad.replace('|', chr(92) + '|') or '-'} |")
    L += ["", "## Table 3: settling times (s)", "",
          "| quantity | model | ours | paper | experiment | mean - paper |", "|---|---|---|---|---|---|"]
    for q in TIMES:
        for m in ms:
            c = r["table3"][m][q]
            L.append(f"| {q} | {m} | {_ms(c)} | {_f(c['paper'])} | {_f(c['experiment'])} | "
                     f"{_f(_diff(c['mean'], c['paper']), signed=True)} |")
    L += ["", "## Table 4: features", "",
          "Ours: the finished runs that show it, and the deciding number (mean +- sd; "
          "hybrid/core/metrics.py).", "",
          "| model | feature | ours (yes / runs) | number | paper | experiment |",
          "|---|---|---|---|---|---|"]
    for m in ms:
        for q, name in FEATURES:
            c = r["table4"][m][q]
            L.append(f"| {m} | {name} | {c['yes']}/{c['n']} | {_ms(c['value'])} | "
                     f"{_yn(c['paper'])} | {_yn(c['experiment'])} |")
    L += ["", "## Table 5: radii of the settled pile (mm)", "",
          "| radius | model | ours | paper | experiment | mean - paper |", "|---|---|---|---|---|---|"]
    for q, name in RADII:
        for m in ms:
            c = r["table5"][m][q]
            L.append(f"| {name} | {m} | {_ms(c, 1e3)} | {_f(c['paper'], 1e3)} | "
                     f"{_f(c['experiment'], 1e3)} | "
                     f"{_f(_diff(c['mean'], c['paper']), 1e3, signed=True)} |")
    L += [""] + [f"![{n}]({n})" for n in r["figures"]] + [""]
    return "\n".join(L)
