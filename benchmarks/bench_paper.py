"""Speed of the one-way DEM on the paper's scene (450 grains, dt = 5 us).

Runs do not stop when the pile settles, so --full simulates all 1.5 s.

Prints, per force model: particle-steps per second, seconds of wall time per
simulated second, and the projected time of the paper run (1.5 s simulated,
300 000 steps); and the cold numba compile time (fresh cache directory).

    python benchmarks/bench_paper.py                 # models 1 4 5, 20 000 steps, 3 repeats
    python benchmarks/bench_paper.py --full          # the whole 1.5 s paper run, once per model
    python benchmarks/bench_paper.py --models 4,6 --full --repeats 3 --no-compile   # issue 7's target
    python benchmarks/bench_paper.py --models 4 --steps 40000 --repeats 5
    python benchmarks/bench_paper.py --models 1,5 --profile    # where the time goes

Medians of the repeats are printed; the machine is shared, so quote medians.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper.toml"


def cold_compile_seconds() -> float:
    """Wall time of a 10-step model-4 run in a fresh process with an empty numba cache."""
    code = ("import time; t = time.perf_counter();"
            "from hybrid.core import case as c; from hybrid.core.scene import load_or_prepare_bed;"
            "from hybrid.core.runner import run_scene; import pathlib;"
            f"k = c.load({str(CASE)!r}); b = load_or_prepare_bed(k, pathlib.Path({str(CASE.parent)!r}));"
            "run_scene(k, b, model=4, t_end=5e-5, show_progress=False);"
            "print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


class Profile:
    """Wall time and calls of the parts of a run, by wrapping them (this process only)."""

    def __init__(self):
        import dem.engine
        from hybrid.forces.model import FluidForces
        from hybrid.core.metrics import Recorder
        self.seconds = defaultdict(float)
        self.calls = defaultdict(int)
        self._wrap(dem.engine.Simulation, "_advance", "DEM kernel (steps, pair-list rebuilds)")
        self._wrap(FluidForces, "update", "coupling provider (fluid force model)")
        self._wrap(Recorder, "observe", "observer (events, every coupling interval)")
        self._wrap(Recorder, "sample", "series rows")

    def _wrap(self, owner, name, label):
        inner = getattr(owner, name)

        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                self.seconds[label] += time.perf_counter() - t
                self.calls[label] += 1
        setattr(owner, name, timed)

    def report(self, model: int, wall: float, repeats: int) -> None:
        print(f"  model {model}, per run ({repeats} run(s) summed and divided):")
        rest = wall - sum(self.seconds.values())
        for label, sec in [*self.seconds.items(), ("Python loop, health checks, rest", rest)]:
            calls = self.calls.get(label)
            per = f"{sec / calls * 1e6:9.1f} us/call" if calls else " " * 17
            print(f"    {label:44s} {sec / repeats:7.2f} s {sec / wall:5.0%} {per}")
        self.seconds.clear()
        self.calls.clear()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default="1,4,5")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=None,
                    help="runs per model, median printed (default 3; with --full 1)")
    ap.add_argument("--full", action="store_true", help="run the paper's 1.5 s once per model")
    ap.add_argument("--seeds", type=int, default=1,
                    help="runs on the prepared beds of seeds 1..K (each --repeats times); the "
                         "median and the range over all of them are printed")
    ap.add_argument("--no-compile", action="store_true", help="skip the cold-compile measurement")
    ap.add_argument("--profile", action="store_true",
                    help="also print where the wall time of each model goes")
    args = ap.parse_args()

    from hybrid.core import case as casefile
    from hybrid.core.runner import run_scene
    from hybrid.core.scene import load_or_prepare_bed

    case = casefile.load(CASE)
    beds = []
    for seed in range(1, args.seeds + 1):
        beds.append(load_or_prepare_bed(case.replace({"preparation": {"seed": seed}}), CASE.parent))
    bed = beds[0]
    dt = case.run.dt
    steps = int(round(1.5 / dt)) if args.full else args.steps
    repeats = args.repeats or (1 if args.full else 3)
    if not args.no_compile:
        print(f"cold numba compile + 10 steps: {cold_compile_seconds():.1f} s")
    run_scene(case, bed, model=1, t_end=10 * dt, show_progress=False)       # warm the cache
    profile = Profile() if args.profile else None
    print(f"{'model':>5} {'steps':>7} {'particle-steps/s':>17} {'s per sim. s':>13} "
          f"{'paper run (1.5 s), range':>24} {'CPU s':>7} {'disturbance share':>18}")
    for model in (int(m) for m in args.models.split(",")):
        rates, spss, share, walls, cpus = [], [], [], [], []
        for bed in (b for b in beds for _ in range(repeats)):
            t, c = time.perf_counter(), time.process_time()
            s = run_scene(case, bed, model=model, t_end=steps * dt, show_progress=False,
                          stop_when_settled=False).summary
            walls.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c)
            rates.append(s["particle_steps_per_second"])
            spss.append(s["seconds_per_simulated_second"])
            d = s.get("disturbance")
            share.append(d["seconds"] / s["wall_seconds"] if d else 0.0)
        runs = 1.5 * np.array(spss)
        print(f"{model:>5} {s['steps']:>7} {np.median(rates):>17.3g} {np.median(spss):>13.1f} "
              f"{np.median(runs):>9.1f} s ({runs.min():.1f}-{runs.max():.1f}) {np.median(cpus):>7.1f} "
              f"{np.median(share):>17.0%}")
        if profile is not None:
            profile.report(model, sum(walls), len(walls))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory: {rss:.0f} MiB (medians of {repeats} run(s) on each of {len(beds)} bed(s), "
          f"range in brackets; {time.strftime('%Y-%m-%d %H:%M')}, "
          f"load average {os.getloadavg()[0]:.1f}: on a busy machine quote CPU s, which counts "
          f"every thread of the process)")


if __name__ == "__main__":
    main()
