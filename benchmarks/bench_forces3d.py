"""Cost of one Stokeslet disturbance update in 3D beside 2D, at the same numbers of grains.

For each N: a packed bed of touching 1 mm grains 0.1 m above the base (zones i: every grain a
real and a mirrored source) -- in 2D the hex bed of the scene (lattice_bed, 4 times as wide as
high), in 3D an FCC block (cubic cell sqrt 2 d) as wide as deep and about as high -- settling
at 5 cm/s with 1 % noise.  One update of model 4's disturbance (self-consistent RPY solve to
the adaptive clock's tolerance, from u = 0: the cold start of a run's first update, the most
products) and a warm one after it (the next update's guess, velocities moved by 0.1 % and
positions by 0.01 d: a dense W is assembled again, its LU factors kept), by each operator that fits: dense W (its LU included), matrix-free direct sum, FMM.
Prints products and wall and CPU seconds (one run each: the numbers are for sizing, not for
fine comparisons).

    nice -n 10 python benchmarks/bench_forces3d.py --counts 500,2000,5000 [--dense-max 2000]
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from hybrid.forces.disturbance import StokesletDisturbance
from hybrid.core.scene import lattice_bed

D = 1e-3
LIFT = 0.1


def bed(n: int, dim: int) -> np.ndarray:
    """Touching grains of diameter D in a packed block, its lowest centre LIFT above the base."""
    if dim == 2:
        pos = np.asarray(lattice_bed(n, D, max(1, int(round(math.sqrt(4 * n))))), float)
    else:
        cells = int(math.ceil((n / 4) ** (1 / 3))) + 1
        k = np.arange(2 * cells)
        i, j, l = (x.ravel() for x in np.meshgrid(k, k, k, indexing="ij"))
        pos = np.column_stack([i, j, l])[(i + j + l) % 2 == 0] * (math.sqrt(2.0) * D / 2)
        pos = pos[np.argsort(pos[:, 1], kind="stable")][:n]      # the lowest n sites
    pos[:, 1] += LIFT - pos[:, 1].min()
    return np.ascontiguousarray(pos)


def one_update(pos, operator: str, evaluation: str) -> list[tuple[int, float, float]]:
    """(products, wall s, CPU s) of a cold and a warm update."""
    rng = np.random.default_rng(0)
    n, dim = pos.shape
    vel = np.zeros((n, dim))
    vel[:, 1] = -0.05
    vel += 5e-4 * rng.standard_normal(vel.shape)
    d = np.full(n, D)
    dist = StokesletDisturbance(operator=operator, evaluation=evaluation)
    out, u = [], np.zeros_like(vel)
    for _ in range(2):
        before = dist.matvecs
        w0, c0 = time.perf_counter(), time.process_time()
        u = dist.fluid_velocity(pos, vel, d, u)
        out.append((dist.matvecs - before, time.perf_counter() - w0, time.process_time() - c0))
        vel = vel * (1.0 + 1e-3 * rng.standard_normal(vel.shape))
        pos = pos + 0.01 * D * rng.standard_normal(pos.shape)    # a moving bed: W renewed
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="500,2000,5000")
    ap.add_argument("--dense-max", type=int, default=2000, help="largest N solved with dense W")
    args = ap.parse_args()
    warm = bed(200, 3)
    for operator, evaluation in (("dense", "direct"), ("matrix-free", "direct"), ("matrix-free", "fmm")):
        one_update(warm, operator, evaluation)            # numba compilation out of the timings
        one_update(np.ascontiguousarray(warm[:, :2]), operator, evaluation)
    print(f"{'N':>6} {'D':>2} {'operator':>12} {'cold: products':>15} {'wall s':>8} {'CPU s':>8}"
          f" {'warm: products':>15} {'wall s':>8} {'CPU s':>8}")
    for n in (int(x) for x in args.counts.split(",")):
        for dim in (2, 3):
            pos = bed(n, dim)
            for operator, evaluation in (("dense", "direct"), ("matrix-free", "direct"),
                                         ("matrix-free", "fmm")):
                if operator == "dense" and n > args.dense_max:
                    continue
                (p0, w0, c0), (p1, w1, c1) = one_update(pos, operator, evaluation)
                name = "dense" if operator == "dense" else evaluation
                print(f"{n:>6} {dim:>2} {name:>12} {p0:>15} {w0:>8.3f} {c0:>8.3f} {p1:>15} {w1:>8.3f}"
                      f" {c1:>8.3f}", flush=True)


if __name__ == "__main__":
    main()
