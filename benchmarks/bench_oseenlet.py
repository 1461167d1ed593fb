"""Cost and cut-off error of one Oseenlet update on the 10^4-grain wide bed (docs/oseenlet.md).

Loads the prepared bed of cases/wide2d.toml (``hybrid prepare cases/wide2d.toml`` makes it),
gives every grain the slip of a falling grain at the lone grain's terminal speed (0.13 m/s,
grain Re ~ 120) with a 20 % random spread, and measures one lagged sum (CPU and wall seconds,
medians of ``--repeats``, pair terms per second) at each ``--tolerances`` against the uncut
sum: the largest error at a grain relative to the largest slip, and the rms error relative
to the rms u.  With ``--spectrum N`` it also prints the spectral radius of the lagged
update's W (the kernel frozen at the uniform slip) on the N grains nearest the bed's centre
(a principal submatrix: a lower bound of the bed's), at Re 124, 9.5 and 0.1.

    nice -n 10 python benchmarks/bench_oseenlet.py --tolerances 1e-2,3e-3,1e-3 --spectrum 1000
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from hybrid.core import case as casefile
from hybrid.core import scene
from hybrid.forces.oseenlet import oseenlet_sum, oseenlet_tensor

CASE = Path(__file__).resolve().parent.parent / "cases" / "wide2d.toml"
#: the lone grain's terminal speed in the paper's fluid (m/s; hybrid run prints it)
TERMINAL_SPEED = 0.13


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tolerances", default="1e-2,3e-3,1e-3")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--spectrum", type=int, default=0)
    args = ap.parse_args()
    case = casefile.load(CASE)
    bed = np.load(scene.bed_path(case, CASE.parent))["pos"]
    d = case.grains.diameter
    nu = case.fluid.viscosity / case.fluid.density
    floor = case.run.settle_speed
    pos = bed + [0.0, 0.1]                                   # released 0.1 m above the base
    n = len(pos)
    rng = np.random.default_rng(1)
    slip = np.column_stack([0.2 * TERMINAL_SPEED * rng.standard_normal(n),
                            -TERMINAL_SPEED * (1 + 0.2 * rng.standard_normal(n))])
    diameter = np.full(n, d)
    oseenlet_sum(pos[:100], diameter[:100], slip[:100], nu, 0.0, "i", True, 1e-2, floor)  # compile
    t0 = time.perf_counter()
    full, every = oseenlet_sum(pos, diameter, slip, nu, 0.0, "i", True, 0.0, floor)
    print(f"{n} grains, grain Re {TERMINAL_SPEED * d / nu:.0f}; uncut sum: {every:.3g} pairs, "
          f"{time.perf_counter() - t0:.1f} s wall")
    for tol in map(float, args.tolerances.split(",")):
        walls, cpus = [], []
        for _ in range(args.repeats):
            w0, c0 = time.perf_counter(), time.process_time()
            u, pairs = oseenlet_sum(pos, diameter, slip, nu, 0.0, "i", True, tol, floor)
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
        err = np.linalg.norm(u - full, axis=1)
        print(f"tolerance {tol:g}: {np.median(walls):.3f} s wall, {np.median(cpus):.3f} s CPU, "
              f"{pairs / n:.0f} pairs a grain, {pairs / np.median(cpus):.3g} pairs per CPU s; "
              f"error max {err.max() / np.abs(slip).max():.3g} of max |q|, rms "
              f"{np.linalg.norm(err) / np.linalg.norm(full):.3g} of rms u")
    if args.spectrum:
        centre = np.argsort(np.linalg.norm(bed - bed.mean(axis=0), axis=1))[:args.spectrum]
        p = pos[centre]
        m = len(p)
        sep = np.zeros((m, m, 3))
        sep[:, :, :2] = p[:, None, :] - p[None, :, :]
        for speed in (TERMINAL_SPEED, 0.01, 1e-4):
            k = oseenlet_tensor(sep.reshape(-1, 3), np.array([0.0, 1.0, 0.0]), speed / (2 * nu), d, True)
            w = k.reshape(m, m, 3, 3)[:, :, :2, :2].transpose(0, 2, 1, 3).reshape(2 * m, 2 * m)
            print(f"spectrum of W, {m} central grains, slip {speed:g} m/s (Re {speed * d / nu:.3g}): "
                  f"rho(W) {np.abs(np.linalg.eigvals(w)).max():.3g}")


if __name__ == "__main__":
    main()
