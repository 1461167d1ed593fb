"""The tidy table, plots and report.md of a sweep (hybrid.studies.sweep).

* sweep.csv: one row per run: the varied keys ("section.key" columns), seed, status,
  T1, T2, T2-T1 (s), radius_all, radius_90 (m), the Table 4 features (yes/no, and the number
  that decided each, ``<feature>_value``), costs (simulated time s, wall time s, wall s per
  simulated s), the numba threads of the run's worker, its folder and message.  Floats are
  written as Python's repr, so they read back to the numbers of the run's summary.json.
* sweep_<key>.png per varied key: each outcome and the cost against that key's values, the
  mean over the seeds with error bars of one standard deviation and the seeds' own points,
  one series per combination of the other varied keys.  Only finished runs count.
* report.md: the runs, the failed ones with their reason, mean +- sd per point, and the
  one-at-a-time points left out as not applicable.
"""
from __future__ import annotations

import csv
import json
import logging
import math
import time
from concurrent.futures import Executor
from pathlib import Path
from typing import Callable

import numpy as np

from hybrid.core import results
from hybrid.core.layout import SweepFolder
from hybrid.core.status import FINISHED
from hybrid.studies.sweep import (COSTS, FEATURES, OUTCOMES, Sweep, describe, run_rows,
                                   slug)

log = logging.getLogger(__name__)

#: the quantities plotted and averaged (row keys) with their label and scale to the unit shown
PLOTTED = (("T1", "T1 (s)", 1.0), ("T2", "T2 (s)", 1.0), ("radius_all", "radius, all (mm)", 1e3),
           ("radius_90", "radius, 90 % (mm)", 1e3),
           ("seconds_per_simulated_second", "wall s per simulated s", 1.0))


def columns(varied) -> list[str]:
    return (list(varied) + ["seed", "status"] + list(OUTCOMES) + list(FEATURES)
            + [f"{k}_value" for k in FEATURES] + list(COSTS) + ["numba_threads", "folder",
                                                              "message"])


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(path: Path, varied, rows: list[dict]) -> None:
    cols = columns(varied)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in rows:
            w.writerow([_cell(row.get(c)) for c in cols])


def stats(values) -> dict:
    """mean, sample sd (0 for one value) and n of the finite values; None's without any."""
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not vals:
        return {"mean": None, "sd": None, "n": 0}
    return {"mean": float(np.mean(vals)), "sd": float(np.std(vals, ddof=1)) if len(vals) > 1
            else 0.0, "n": len(vals)}


def summarise(sweep, rows: list[dict]) -> list[dict]:
    """Per point: runs, failed runs, and mean / sd / n over the finished seeds of PLOTTED and
    the count of each feature's yes."""
    out = []
    for point in sweep.points():
        mine = [r for r in rows if all(r.get(k) == v for k, v in point.items())]
        ok = [r for r in mine if r.get("status") in FINISHED]
        shown = sweep.shown(point)
        out.append({"point": point, "label": describe(shown), "slug": slug(shown),
                    "runs": len(mine), "finished": len(ok),
                    **{q: stats(r.get(q) for r in ok) for q, _, _ in PLOTTED},
                    "features": {k: sum(bool(r.get(k)) for r in ok) for k in FEATURES}})
    return out


def plot(sweep, rows: list[dict], out: Path) -> list[str]:
    """sweep_<key>.png for each varied key; the names written."""
    import matplotlib  # matplotlib: ~1.6 s to import, only figures need it
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib: ~1.6 s to import, only figures need it
    base = sweep.vary_base
    written = []
    for key in sweep.varied:
        values = sweep.values(key)
        others = [k for k in sweep.varied if k != key and k not in base]
        # against a [vary] key (or a crossed key): the runs with the other [vary] keys at base
        ok = [r for r in rows if r.get("status") in FINISHED
              and all(r.get(k) == v for k, v in base.items() if k != key)]
        series = sorted({tuple(r[k] for k in others) for r in rows}, key=str)
        fig, axes = plt.subplots(1, len(PLOTTED), figsize=(3.2 * len(PLOTTED), 3.2),
                                 squeeze=False)
        for ax, (q, label, scale) in zip(axes[0], PLOTTED):
            for j, combo in enumerate(series):
                shift = 0.08 * (j - 0.5 * (len(series) - 1))
                name = ", ".join(f"{k}={v}" for k, v in zip(others, combo)) or "runs"
                xs, means, sds = [], [], []
                for i, v in enumerate(values):
                    ys = [r[q] * scale for r in ok if r[key] == v and r.get(q) is not None
                          and tuple(r[k] for k in others) == combo]
                    if not ys:
                        continue
                    ax.plot([i + shift] * len(ys), ys, ".", alpha=0.35, color=f"C{j}")
                    xs.append(i + shift)
                    means.append(float(np.mean(ys)))
                    sds.append(float(np.std(ys, ddof=1)) if len(ys) > 1 else 0.0)
                if xs:
                    ax.errorbar(xs, means, yerr=sds, fmt="o-", capsize=3, color=f"C{j}",
                                label=name)
            ax.set_xticks(range(len(values)), [str(v) for v in values])
            ax.set_xlabel(key)
            ax.set_ylabel(label)
        if series and any(others):
            axes[0][0].legend(fontsize=7)
        fig.suptitle(f"{sweep.name}: outcomes against {key} (mean +- sd over seeds; dots: "
                     f"seeds)", fontsize=9)
        fig.tight_layout()
        path = SweepFolder(out).plot(slug({key: ''}).rstrip('='))
        name = path.name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(name)
    return written


def _ms(s: dict, scale: float) -> str:
    if s["mean"] is None:
        return "-"
    return f"{s['mean'] * scale:.4g} +- {s['sd'] * scale:.2g} ({s['n']})"


def markdown(report: dict) -> str:
    L = [f"# Sweep {report['name']}", "",
         f"Base case {report['case']}; seeds {', '.join(map(str, report['seeds']))}; "
         f"varied: {', '.join(report['varied']) or 'nothing'}; set: "
         f"{', '.join(f'{k} = {v!r}' for k, v in report['set'].items()) or 'nothing'}.", "",
         f"{report['runs']} runs: {report['finished']} finished, {len(report['failed'])} "
         f"failed, {report['reused']} reused from an earlier call; {report['seconds']:.0f} s "
         f"wall time for this call. One row per run: {SweepFolder.TABLE}.", ""]
    if report["numba_threads"] not in ([], [1]):
        L += [f"**Numba threads per worker: {report['numba_threads']}** (expected 1: start "
              f"hand-made workers with NUMBA_NUM_THREADS=1; docs/sweep.md).", ""]
    if report.get("not_applicable"):
        L += ["Left out of the one-at-a-time design, as they would rerun the point they change "
              "(the force model does not read the key): "
              + "; ".join(report["not_applicable"]) + ".", ""]
    if report["failed"]:
        L += ["## Failed runs", "", "| run | status | reason |", "|---|---|---|"]
        for f in report["failed"]:
            msg = (f["message"] or "").replace("|", "\\|").replace("\n", " ")
            L.append(f"| {f['folder']} | {f['status']} | {msg} |")
        L.append("")
    L += ["## Per point (mean +- sd (finished seeds))", "",
          "| point | finished | " + " | ".join(label for _, label, _ in PLOTTED)
          + " | bouncing | conc. faster | wall effect |",
          "|---" * (len(PLOTTED) + 5) + "|"]
    for p in report["points"]:
        f = p["features"]
        L.append(f"| {p['label']} | {p['finished']}/{p['runs']} | "
                 + " | ".join(_ms(p[q], scale) for q, _, scale in PLOTTED)
                 + f" | {f['bouncing']} | {f['concentration_faster']} | {f['wall_effect']} |")
    L += ["", "Features: how many finished seeds show it (hybrid/core/metrics.py criteria).", ""]
    for name in report["figures"]:
        L += [f"![{name}]({name})", ""]
    return "\n".join(L)


def write(sweep, rows: list[dict], out: Path, seconds: float) -> dict:
    """sweep.csv, the plots, report.md and report.json in ``out``; the report dict."""
    out = Path(out)
    folder = SweepFolder(out)
    write_csv(folder.table, sweep.varied, rows)
    figures = plot(sweep, rows, out)
    report = {"name": sweep.name, "case": str(sweep.case_path), "seeds": list(sweep.seeds),
              "varied": list(sweep.varied), "set": sweep.fixed, "runs": len(rows),
              "finished": sum(r.get("status") in FINISHED for r in rows),
              "reused": sum(bool(r.get("reused")) for r in rows),
              "failed": [{"folder": r["folder"], "status": r.get("status"),
                          "message": r.get("message")} for r in rows
                         if r.get("status") not in FINISHED],
              "numba_threads": sorted({r["numba_threads"] for r in rows
                                       if r.get("numba_threads") is not None}),
              "seconds": seconds, "figures": figures, "points": summarise(sweep, rows),
              "not_applicable": [describe(sweep.shown(p)) for p in sweep.not_applicable()]}
    results.write_text(folder.report_data, json.dumps(report, indent=1))
    results.write_text(folder.report, markdown(report))
    return report


def run_sweep(sweep: Sweep, out: Path, executor: Executor, workers: int,
              overwrite: bool = False, progress: Callable[[str], None] = log.info,
              extend: bool = False) -> dict:
    """Run (or reuse) every run of the sweep on ``executor`` (hybrid.studies.sweep.run_rows)
    and write the table, plots and report into ``out``; returns the report dict (write)."""
    t0 = time.perf_counter()
    rows = run_rows(sweep, out, executor, workers, overwrite, progress, extend)
    return write(sweep, rows, Path(out), time.perf_counter() - t0)
