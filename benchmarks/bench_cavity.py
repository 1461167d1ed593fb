"""The lid-driven cavity at Re 100 and 1000 against Ghia, Ghia & Shin 1982 (prints; not a test).

For each Reynolds number and grid: the max error of u on the vertical centreline and of v on
the horizontal one against Ghia's Tables I and II (17 points each), the steps and simulated
time to steady state (max|du/dt| < 1e-4, see tests/cavity_reference.py), and the wall and CPU
seconds.  The suite checks Re 100 on 32 x 32 (tests/test_navier_stokes.py); Re 1000 needs a
longer run (t ~ 50) on a finer grid, hence here.

    python benchmarks/bench_cavity.py [--runs 100:32,100:64,1000:64,1000:128] [--t-end 120]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from cavity_reference import cavity_errors  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="100:32,100:64,1000:64,1000:128",
                        help="comma-separated Re:n pairs (n cells per side)")
    parser.add_argument("--t-end", type=float, default=120.0, help="give up at this time")
    args = parser.parse_args()
    for run in args.runs.split(","):
        reynolds, n = (int(x) for x in run.split(":"))
        wall, cpu = time.perf_counter(), time.process_time()
        u_error, v_error, steps, t = cavity_errors(n, reynolds, args.t_end)
        print(f"Re {reynolds:5d}, {n:4d}^2: max |u - Ghia| {u_error:.4f}, max |v - Ghia| "
              f"{v_error:.4f}; {steps} steps to t = {t:.1f}"
              f"{' (not steady)' if t >= args.t_end else ''}; "
              f"{time.perf_counter() - wall:.1f} s wall, {time.process_time() - cpu:.1f} s CPU",
              flush=True)


if __name__ == "__main__":
    main()
