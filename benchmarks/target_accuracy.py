"""Issue 7's accuracy condition on the speed target: models 4 and 6 at their defaults against
a tightly converged run (fixed clock, 0.05 ms, solve residual 1e-8), on seeds 1..K.

The condition: T1, T2 and both radii within 2 % of the tight run, or within the seed-to-seed
spread (the relative standard deviation of the tight runs over the seeds), whichever is larger.
The verdict compares the means over the seeds (the pile is chaotic: T2 moves by 5-17 % when
a run is perturbed at round-off level, so one seed's default and tight runs part ways
whatever the numerics); the per-seed differences are printed beside it.  The radii are
measured on settled grains resting in the gaps of the base's 2 mm grains, so they come in
steps of ~1 mm (2.6 % of R_all): a per-seed difference is 0 or a step.
Every run goes to settling (T2) on its seed's prepared bed, in worker processes through
hybrid.studies.ensemble (cached in --out: a rerun with more seeds only runs the new ones).  The time
of the full 1.5 s runs is benchmarks/bench_paper.py's (--models 4,6 --full).

    python benchmarks/target_accuracy.py [--seeds 5] [--models 4,6] [--workers 2] [--out DIR]
    python benchmarks/target_accuracy.py --models 6 --set disturbance.hold_tolerance=0.003

Prints, per model and quantity: the tight runs' mean and spread, the defaults' mean relative
difference from the tight run of the same seed (and its largest), the allowance and the verdict.
"""
from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper.toml"
#: the issue's tight run: the fixed clock at 0.05 ms, the solve to a relative residual of 1e-8
TIGHT = {"disturbance": {"clock": "fixed", "interval": 5e-5, "tolerance": 1e-8}}
#: the issue's allowance, before the seed spread
ALLOWANCE = 0.02


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--models", default="4,6")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "target_accuracy")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="a case value for the runs against the tight one, instead of the "
                         "default (repeatable; the value is read as TOML)")
    args = ap.parse_args()
    import tomllib
    overrides: dict = {}
    for item in args.set:
        key, _, value = item.partition("=")
        section, _, name = key.partition(".")
        overrides.setdefault(section, {})[name] = tomllib.loads(f"v = {value}")["v"]
    label = "".join(f", {k}" for k in args.set)

    from hybrid.core import case as casefile
    from hybrid.studies.ensemble import Task, run_tasks
    from hybrid.studies.pareto import OUTCOMES, Configuration, configuration_case, prepare_beds, simulate

    case = casefile.load(CASE)
    models = [int(m) for m in args.models.split(",")]
    configs = {(m, tight): Configuration(f"model {m}" + (", tight" if tight else label), m,
                                         TIGHT if tight else overrides, tight=tight)
               for m in models for tight in (False, True)}
    beds = prepare_beds(case, CASE.parent, range(1, args.seeds + 1), print)["beds"]
    tasks = [Task(f"runs/{cfg.slug}/seed{seed}", cfg.name, simulate,
                  {"case": configuration_case(case, cfg, seed).to_dict(), "bed": str(bed),
                   "model": cfg.model,
                   "fluid": "model", "case_name": "paper"})
             for seed, bed in beds.items() for cfg in sorted(configs.values(), key=lambda c: not c.tight)]
    t0 = time.perf_counter()
    outcomes = {o.task.key: o for o in run_tasks(tasks, args.out, workers=args.workers, progress=print,
                                                  label="accuracy runs")}
    print(f"\n{len(tasks)} runs in {time.perf_counter() - t0:.0f} s (cached ones reused) into {args.out}")
    print(f"{'model':>5} {'quantity':>10} {'tight mean':>11} {'seed spread':>11} {'default mean':>12} "
          f"{'means differ':>12} {'allowed':>7}  verdict   {'z':>5}  per seed: mean, max diff")
    for m in models:
        results = {tight: [outcomes[f"runs/{configs[(m, tight)].slug}/seed{s}"].result for s in beds]
                   for tight in (False, True)}
        for q in OUTCOMES:
            tight = np.array([r[q] if r[q] is not None else np.nan for r in results[True]], float)
            dflt = np.array([r[q] if r[q] is not None else np.nan for r in results[False]], float)
            spread = float(np.std(tight, ddof=1) / np.mean(tight)) if len(tight) > 1 else 0.0
            diff = np.abs(dflt - tight) / tight
            means = abs(np.mean(dflt) - np.mean(tight)) / np.mean(tight)
            allowed = max(ALLOWANCE, spread)
            verdict = "within" if means <= allowed else "OUTSIDE"
            # the difference of the means in standard errors (Welch): |z| < 2 is what two
            # samples of one distribution give 95 % of the time
            se = math.sqrt((np.var(dflt, ddof=1) + np.var(tight, ddof=1)) / len(tight)) if len(tight) > 1 else 0.0
            z = (np.mean(dflt) - np.mean(tight)) / se if se > 0 else 0.0
            print(f"{m:>5} {q:>10} {np.mean(tight):>11.4g} {spread:>10.1%} {np.mean(dflt):>12.4g} "
                  f"{means:>11.1%} {allowed:>7.1%}  {verdict:8s}  {z:>5.1f}  "
                  f"{np.nanmean(diff):.1%}, {np.nanmax(diff):.1%}")
    print(f"({time.strftime('%Y-%m-%d %H:%M')}, load average {os.getloadavg()[0]:.1f}; seed spread: "
          f"sd / mean of the tight runs; per seed diff: |default - tight| / tight on the same seed, "
          f"mean and largest over {len(beds)} seeds; z: (default mean - tight mean) / its standard error)")


if __name__ == "__main__":
    main()
