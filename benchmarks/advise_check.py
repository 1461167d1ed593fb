"""Is `hybrid advise` right?  For four scenes, the advice, then every alternative run in full.

    python benchmarks/advise_check.py [--scenes single,viscous,dilute,paper] [--tolerance 0.05]

For each scene (cases/<scene>.toml, its prepared bed) it computes the advice, then runs the
reference (model 4) and every configuration of hybrid.studies.advise (the eight compositions and
model 3) to settling or t_end, and measures each one's error against the reference (the
largest relative difference of T1, T2, radius_all, radius_90; a single grain's terminal speed,
the largest max_speed of its series) and its cost (wall s per simulated s).  It prints one
table per scene and whether the advised configuration is (a) within the tolerance and (b) the
cheapest configuration within it (costs within hybrid.studies.advise.COST_TIE of each other are a tie,
broken by fewer parts, as the advice does).  Results also go to results/advise-check.json.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from hybrid.core import case as casefile
from hybrid.studies.advise import (CANDIDATES, COST_TIE, MODEL_3, REFERENCE, Configuration, advise,
                                   chosen_configuration)
from hybrid.core.runner import run_scene
from hybrid.core.scene import load_or_prepare_bed
from hybrid.core.status import FINISHED

ROOT = Path(__file__).resolve().parent.parent
OUTCOMES = ("T1", "T2", "radius_all", "radius_90")
#: series.csv columns of the mean height and the mean vertical speed (hybrid.core.metrics)
MEAN_Y, MEAN_VY = 2, 3
#: Runs shorter than this (s of wall time) are repeated, the fastest kept: a shared machine's
#: noise is tens of per cent of a 1 s run.
REPEAT_BELOW = 5.0
REPEATS = 3


def outcomes(result, case, single: bool) -> dict:
    """T1, T2, radii; a single grain's speed as it passes mid-fall (interpolated in height)."""
    s = result.summary
    if single:
        mid = 0.5 * case.scene.release_height + 0.5 * case.grains.diameter
        y, vy = result.series[:, MEAN_Y], result.series[:, MEAN_VY]
        return {"terminal_speed": float(-np.interp(mid, y[::-1], vy[::-1]))}
    return {k: s[k] for k in OUTCOMES}


def error(out: dict, ref: dict) -> float:
    """Largest relative difference over the outcomes the reference has (inf if one is missing)."""
    errs = []
    for k, r in ref.items():
        if r is None:
            continue
        v = out.get(k)
        errs.append(math.inf if v is None else abs(v / r - 1.0))
    return max(errs) if errs else math.inf


def check_scene(name: str, tol: float) -> dict:
    case = casefile.load(ROOT / "cases" / f"{name}.toml")
    bed = load_or_prepare_bed(case, ROOT / "cases")
    single = case.grains.count == 1
    t0 = time.perf_counter()
    advice = advise(case, bed, tol)
    advice_seconds = time.perf_counter() - t0
    chosen = chosen_configuration(advice)
    runs = {}
    for config in (REFERENCE,) + tuple(c for c in CANDIDATES if c != REFERENCE) + (MODEL_3,):
        t = time.perf_counter()
        res = run_scene(config.apply(case), bed, show_progress=False, checkpoint_every=None)
        wall = time.perf_counter() - t
        cost = res.summary["seconds_per_simulated_second"]
        if wall < REPEAT_BELOW:
            cost = min([cost] + [run_scene(config.apply(case), bed, show_progress=False,
                                           checkpoint_every=None).summary[
                                               "seconds_per_simulated_second"]
                                 for _ in range(REPEATS - 1)])
        runs[config] = {"status": res.summary["status"], "outcomes": outcomes(res, case, single),
                        "cost": cost, "wall": wall}
        print(f"  {name}: {config.label}: {runs[config]['status']}, "
              f"{runs[config]['wall']:.0f} s", file=sys.stderr, flush=True)
    ref = runs[REFERENCE]["outcomes"]
    for r in runs.values():
        r["error"] = error(r["outcomes"], ref) if r["status"] in FINISHED else math.inf
    within = [c for c, r in runs.items() if r["error"] < tol]
    cheapest = min(runs[c]["cost"] for c in within)
    best = min((c for c in within if runs[c]["cost"] <= cheapest * (1 + COST_TIE)),
               key=lambda c: (c.parts, runs[c]["cost"]))
    return {"scene": name, "tolerance": tol, "advice_seconds": advice_seconds,
            "advised": chosen, "advised_within": runs[chosen]["error"] < tol,
            "advised_is_cheapest": chosen == best, "cheapest_within": best, "runs": runs,
            "advice_error": advice["chosen"]["error"], "advice_cost": advice["chosen"]["cost"]}


def table(r: dict) -> str:
    lines = [f"### {r['scene']} (tolerance {100 * r['tolerance']:g} %, advice in "
             f"{r['advice_seconds']:.0f} s)", "",
             f"advised: **{r['advised'].label}** (pilot error {100 * r['advice_error']:.2g} %, "
             f"pilot cost {r['advice_cost']:.3g} s/s); within the tolerance in full runs: "
             f"**{'yes' if r['advised_within'] else 'no'}**; the cheapest within it: "
             f"**{'yes' if r['advised_is_cheapest'] else 'no, ' + r['cheapest_within'].label}**", "",
             "| configuration | status | error | cost (s/s) | " +
             " | ".join(next(iter(r["runs"].values()))["outcomes"]) + " |",
             "|---|---|---|---|" + "---|" * len(next(iter(r["runs"].values()))["outcomes"])]
    for c, run in r["runs"].items():
        mark = " (advised)" if c == r["advised"] else " (reference)" if c == REFERENCE else ""
        vals = " | ".join("-" if v is None else f"{v:.4g}" for v in run["outcomes"].values())
        err = "-" if math.isinf(run["error"]) else f"{100 * run['error']:.2g} %"
        lines.append(f"| {c.label}{mark} | {run['status']} | {err} | {run['cost']:.3g} | {vals} |")
    return "\n".join(lines)


def _jsonable(r: dict) -> dict:
    out = {k: (v.label if isinstance(v, Configuration) else v) for k, v in r.items() if k != "runs"}
    out["runs"] = {c.label: {k: (None if isinstance(v, float) and math.isinf(v) else v)
                             for k, v in run.items()} for c, run in r["runs"].items()}
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", default="single,viscous,dilute,paper")
    p.add_argument("--tolerance", type=float, default=0.05)
    args = p.parse_args()
    t0 = time.perf_counter()
    results = []
    for name in args.scenes.split(","):
        r = check_scene(name, args.tolerance)
        results.append(r)
        print(table(r) + "\n", flush=True)
    print(f"total {time.perf_counter() - t0:.0f} s")
    out = ROOT / "results" / "advise-check.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps([_jsonable(r) for r in results], indent=2))
    return 0 if all(r["advised_within"] and r["advised_is_cheapest"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
