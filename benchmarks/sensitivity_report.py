"""Tables and plots of the sensitivity study (issue 9 item 4, docs/sensitivity.md).

    python benchmarks/sensitivity_report.py [SWEEP.toml ...] [--results DIR] [--out DIR]

Reads the tables of finished sensitivity sweeps (default: the cases/sweep_sensitivity*.toml
files, their tables in results/<sweep name>/sweep.csv as ``hybrid sweep`` writes them) and
writes into --out (default docs/sensitivity/):

* ``tables.md``: per force model, one row per setting (the base case and each change):
  T1, T2, both radii as mean +- sample sd over the beds (n), bouncing beds, the cost, and
  beside them the paper's Tables 3-5 (hybrid.core.paper) and the experiment.  A value is marked
  ``P`` where it reproduces the paper's and ``E`` the experiment's (criteria: MATCH below);
* ``model<N>.png``: the same per model, each setting's mean +- sd and its beds' points, the
  paper's value (red) and the experiment's value or range (green);
* ``<sweep name>.csv``: a copy of each sweep's table (one row per run).

A run in which some grain moved faster than free fall in vacuum from the top of the
preparation container (its series.csv max_speed against :func:`speed_bound`) gained energy
from nowhere: it is listed as "unphysical" under its model's table and left out of the means.

Nothing is run here: run the sweeps first (README, docs/sensitivity.md).
"""
from __future__ import annotations

import argparse
import csv
import shutil
import sys
from pathlib import Path

import numpy as np

from hybrid.core import paper
from hybrid.core.layout import RunFolder, SweepFolder
from hybrid.core.status import FINISHED
from hybrid.studies.sweep import describe, load, slug
from hybrid.studies.sweep_report import stats

ROOT = Path(__file__).resolve().parent.parent
#: outcome, label, scale to the unit shown, digits
QUANTITIES = (("T1", "T1 (s)", 1.0, 3), ("T2", "T2 (s)", 1.0, 2),
              ("radius_all", "R_all (mm)", 1e3, 1), ("radius_90", "R_90 (mm)", 1e3, 1))
#: "reproduces" a published number: within this fraction of it, or within two sample sd of
#: the beds' mean (the paper's numbers come from one run); an experiment's range: inside it,
#: widened by two sd
MATCH = 0.10
SPREAD = 2.0
#: the highest speed a grain can reach (m/s) without energy from nowhere: free fall in vacuum
#: from the top of the preparation container, sqrt(2 g (release height + container height));
#: a run whose series shows a faster grain blew up (the tool did not stop it) and is left out
def speed_bound(case: dict) -> float:
    return float(np.sqrt(2 * case.scene.gravity * (case.scene.release_height
                                                   + case.preparation.container_height)))


#: the label of the base case (no key changed, nothing [set])
BASE = "base (the tool's preset)"


def target_matches(mean: float, sd: float, target) -> bool:
    """Is the mean within MATCH of a value (or inside a (low, high) range), or SPREAD sd?"""
    if isinstance(target, tuple):
        low, high = target
        return low - SPREAD * sd <= mean <= high + SPREAD * sd
    return abs(mean - target) <= max(MATCH * abs(target), SPREAD * sd)


def rows_by_point(sweep, table: Path) -> dict[str, list[dict]]:
    """{point slug: its rows} of a sweep's sweep.csv, each with "max_speed" (m/s), the
    largest of its series.csv, and "status" "unphysical" where that exceeds speed_bound."""
    out: dict[str, list[dict]] = {}
    bound = speed_bound(sweep.base)
    with open(table, newline="") as fh:
        for r in csv.DictReader(fh):
            series = RunFolder(table.parent / r["folder"]).series
            if series.is_file():
                speeds = np.genfromtxt(series, delimiter=",", names=True)["max_speed"]
                r["max_speed"] = float(np.nanmax(speeds))
                if r["max_speed"] > bound and r["status"] in FINISHED:
                    r["status"] = "unphysical"
                    r["message"] = (f"a grain at {r['max_speed']:.1f} m/s, faster than free fall "
                                    f"from the container's top ({bound:.2f} m/s)")
            out.setdefault(Path(r["folder"]).parts[1], []).append(r)
    return out


def changed(sweep, point: dict) -> dict:
    """The point's keys (other than the model) whose value is not the base case's."""
    return {k: v for k, v in point.items()
            if k != "run.model" and v != sweep.base.value(*k.split(".", 1))}


def settings(sweeps: list[tuple], model: int) -> list[dict]:
    """Every setting of ``model`` over the sweeps: its label, stats of QUANTITIES, beds."""
    out = []
    for sweep, rows in sweeps:
        for point in sweep.points():
            if point.get("run.model") != model:
                continue
            shown = {**sweep.fixed, **changed(sweep, point)}
            mine = rows.get(slug(sweep.shown(point)), [])
            ok = [r for r in mine if r["status"] in FINISHED]
            label = describe(shown) if shown else BASE
            if label in (o["label"] for o in out):
                continue                                 # the same setting in a second sweep
            out.append({"label": label, "sweep": sweep.name, "runs": len(mine),
                        "finished": len(ok),
                        "failed": [f"seed {r['seed']}: {r['status']} ({r['message']})"
                                   for r in mine if r["status"] not in FINISHED],
                        "bouncing": sum(r["bouncing"] == "True" for r in ok),
                        "wall": stats(float(r["wall_seconds"]) for r in ok),
                        **{q: stats(float(r[q]) if r[q] else None for r in ok)
                           for q, *_ in QUANTITIES},
                        "values": {q: [float(r[q]) for r in ok if r[q]] for q, *_ in QUANTITIES}})
    return out


def _cell(s: dict, scale: float, digits: int, marks: str) -> str:
    if s["mean"] is None:
        return "-"
    text = f"{s['mean'] * scale:.{digits}f} +- {s['sd'] * scale:.{digits}f}"
    return text + (f" **{marks}**" if marks else "")


def _marks(s: dict, q: str, model: int) -> str:
    if s["mean"] is None:
        return ""
    ours = paper.values(model)[q]
    exp = paper.values("experiment")[q]
    return (("P" if target_matches(s["mean"], s["sd"], ours) else "")
            + ("E" if target_matches(s["mean"], s["sd"], exp) else ""))


def _published(model) -> str:
    v = paper.values(model)

    def one(q, scale, digits):
        x = v[q]
        if isinstance(x, tuple):
            return f"{x[0] * scale:.{digits}f}-{x[1] * scale:.{digits}f}"
        return f"{x * scale:.{digits}f}"
    return " | ".join(one(q, scale, d) for q, _, scale, d in QUANTITIES)


def markdown(models: dict[int, list[dict]], seeds: int) -> str:
    L = [f"Mean +- sample sd over the beds (seeds 1-{seeds}); **P**: reproduces the paper's "
         f"value (within {MATCH:.0%} or {SPREAD:g} sd), **E**: the experiment's (its range, or "
         f"within {MATCH:.0%} of its T1, T2, widened by {SPREAD:g} sd). Wall: one run's wall "
         f"time on one worker (s).", ""]
    head = ("| setting | " + " | ".join(label for _, label, _, _ in QUANTITIES)
            + " | bouncing beds | wall (s) |")
    for model, rows in models.items():
        L += [f"### Model {model}", "", head, "|---" * (len(QUANTITIES) + 3) + "|",
              f"| *paper (Tables 3, 5)* | {_published(model)} | "
              f"{'yes' if paper.values(model)['bouncing'] else 'no'} | |",
              f"| *experiment* | {_published('experiment')} | no | |"]
        for r in rows:
            n = f" ({r['finished']}/{r['runs']} beds)" if r["finished"] != r["runs"] else ""
            cells = " | ".join(_cell(r[q], scale, d, _marks(r[q], q, model))
                               for q, _, scale, d in QUANTITIES)
            wall = f"{r['wall']['mean']:.0f}" if r["wall"]["mean"] is not None else "-"
            L.append(f"| {r['label']}{n} | {cells} | {r['bouncing']}/{r['finished']} | {wall} |")
        failed = [f"{r['label']}: " + ", ".join(r["failed"]) for r in rows if r["failed"]]
        L += [""] + ([f"Left out of the means: {'; '.join(failed)}.", ""] if failed else [])
    return "\n".join(L)


def plot(model: int, rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(QUANTITIES), figsize=(3.3 * len(QUANTITIES),
                                                          1.2 + 0.32 * len(rows)), sharey=True)
    ys = np.arange(len(rows))[::-1]
    for ax, (q, label, scale, _) in zip(axes, QUANTITIES):
        for y, r in zip(ys, rows):
            vals = np.asarray(r["values"][q]) * scale
            if len(vals):
                ax.plot(vals, [y] * len(vals), ".", color="0.6", ms=4)
                ax.errorbar([vals.mean()], [y], xerr=[vals.std(ddof=1) if len(vals) > 1 else 0],
                            fmt="o", color="C0", capsize=3, ms=5)
        ax.axvline(paper.values(model)[q] * scale, color="C3", ls="--", label="paper")
        exp = paper.values("experiment")[q]
        if isinstance(exp, tuple):
            ax.axvspan(exp[0] * scale, exp[1] * scale, color="C2", alpha=0.25, label="experiment")
        else:
            ax.axvline(exp * scale, color="C2", ls=":", lw=2, label="experiment")
        ax.set_xlabel(label)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(ys, [r["label"] for r in rows], fontsize=8)
    axes[-1].legend(fontsize=7, loc="best")
    fig.suptitle(f"Model {model}: one choice at a time (mean +- sd over beds; grey: beds)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweeps", nargs="*", type=Path,
                    default=sorted((ROOT / "cases").glob("sweep_sensitivity*.toml")))
    ap.add_argument("--results", type=Path, default=Path("results"),
                    help="folder holding each sweep's results folder (default results/)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "sensitivity")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    sweeps, seeds = [], 0
    for path in args.sweeps:
        sweep = load(path)
        table = SweepFolder(args.results / sweep.name).table
        if not table.is_file():
            print(f"{table} is missing: run hybrid sweep {path} first", file=sys.stderr)
            return 2
        shutil.copyfile(table, args.out / f"{sweep.name}.csv")
        sweeps.append((sweep, rows_by_point(sweep, table)))
        seeds = max(seeds, len(sweep.seeds))
    sweeps.sort(key=lambda s: not s[0].vary)     # one at a time first (base first), then the rest
    numbers = sorted({p["run.model"] for s, _ in sweeps for p in s.points()})
    models = {m: settings(sweeps, m) for m in numbers}
    for m, rows in models.items():
        plot(m, rows, args.out / f"model{m}.png")
    (args.out / "tables.md").write_text(markdown(models, seeds) + "\n")
    print(markdown(models, seeds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
