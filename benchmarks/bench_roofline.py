"""The DEM step against this machine's limits: a roofline in numbers (issue 19, item 3).

Prints, on one core unless said:

- the memory bandwidth a compiled loop reaches: a copy and a triad over arrays far larger
  than the caches (GB/s of bytes read + written), on one thread and on all;
- for a resting pile of N grains of the paper (1 mm, Hertz, Tsuji, Mindlin; 2D hex rows or a
  3D cubic stack on a floor, gravity on): the project's stepping loop
  (dem.integrate.advance) in particle-steps/s and pair evaluations/s, the bytes it moves a
  step (pair list, coefficients, history, grain arrays) and the time those bytes take at
  the measured bandwidth (the memory floor), and a hand-written minimal pair loop of the same
  2D law on the same pair list (no walls, counts or composition: the compute floor of scalar
  numba code on this CPU).

    python benchmarks/bench_roofline.py                     # 2D and 3D, 450 / 10^4 / 10^5
    python benchmarks/bench_roofline.py --counts 450 --dimension 2 --repeats 5

Medians of ``--repeats`` timings; the machine is shared, so quote the medians and compare
ratios taken in one run.  docs/performance.md reads these figures.
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from numba import njit, prange

from dem.engine import Simulation
from dem.grains import Grains
from dem.material import Material
from dem.walls import Walls

D_GRAIN = 1.0e-3           # m, the paper's grain
RHO = 2400.0               # kg/m^3
DT = 5.0e-6                # s
BANDWIDTH_ARRAY = 2 ** 24  # doubles per array: 128 MiB, far past the 32 MiB L3


@njit(cache=True)
def _triad(a, b, c, s):
    for i in range(a.shape[0]):
        a[i] = b[i] + s * c[i]


@njit(cache=True, parallel=True)
def _triad_threads(a, b, c, s):
    for i in prange(a.shape[0]):
        a[i] = b[i] + s * c[i]


@njit(cache=True)
def _copy(a, b):
    for i in range(a.shape[0]):
        a[i] = b[i]


def bandwidth(repeats: int) -> dict[str, float]:
    """GB/s of a copy (16 bytes an element) and a triad (24), one thread and all."""
    n = BANDWIDTH_ARRAY
    a, b, c = np.zeros(n), np.ones(n), np.full(n, 2.0)
    out = {}
    for name, fn, args, nbytes in (("copy, 1 thread", _copy, (a, b), 16),
                                   ("triad, 1 thread", _triad, (a, b, c, 3.0), 24),
                                   ("triad, all threads", _triad_threads, (a, b, c, 3.0), 24)):
        fn(*args)
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            fn(*args)
            times.append(time.perf_counter() - t)
        out[name] = nbytes * n / statistics.median(times) / 1e9
    return out


def resting_pile(n: int, dimension: int) -> Simulation:
    """n grains in contact, resting on a floor: 2D hex rows 100 wide (each grain touches up to
    six), 3D a cubic stack 20 x 20 in plan (up to six); centres 0.999 d apart so that every
    neighbour overlaps by 1 um."""
    s = 0.999 * D_GRAIN
    if dimension == 2:
        width = 100
        k = np.arange(n)
        row, col = k // width, k % width
        x = (col + 0.5 * (row % 2)) * s
        y = 0.5 * D_GRAIN + row * s * math.sqrt(3.0) / 2.0
        pos = np.column_stack([x, y])
        gravity = (0.0, -9.81)
        floor = Walls(np.array([[0.0, 0.0]]), np.array([[0.0, 1.0]]))
    else:
        width = 20
        k = np.arange(n)
        layer, rest = k // (width * width), k % (width * width)
        pos = np.column_stack([(rest % width) * s, 0.5 * D_GRAIN + layer * s,
                               (rest // width) * s])
        gravity = (0.0, -9.81, 0.0)
        floor = Walls(np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    grains = Grains.create(pos, 0.5 * D_GRAIN, RHO)
    return Simulation(grains, Material(3.0e7, 0.3, 0.5, 0.5), DT, gravity=gravity, walls=floor,
                      coupling_steps=10 ** 9)


@njit(cache=True)
def minimal_pairs_2d(P, V, W, R, pair_i, pair_j, PC, hist, F, T, dt, mu):
    """The 2D law (Hertz, Tsuji dashpot, Mindlin with a Coulomb cap) on a pair list, nothing
    else: the compute floor of a scalar pair loop (PC: the flat (M, 6) table of
    dem.contacts.pair_coefficients, hist 3 entries a pair)."""
    for k in range(pair_i.shape[0]):
        i = pair_i[k]
        j = pair_j[k]
        dx = P[2 * i] - P[2 * j]
        dy = P[2 * i + 1] - P[2 * j + 1]
        rs = R[i] + R[j]
        r2 = dx * dx + dy * dy
        if r2 >= rs * rs:
            hist[3 * k] = 0.0
            continue
        r = math.sqrt(r2)
        ir = 1.0 / r
        nx = dx * ir
        ny = dy * ir
        rvx = V[2 * i] - V[2 * j]
        rvy = V[2 * i + 1] - V[2 * j + 1]
        vn = rvx * nx + rvy * ny
        delta = rs - r
        sd = math.sqrt(delta)
        qd = math.sqrt(sd)
        fn = PC[6 * k + 2] * delta * sd - PC[6 * k + 4] * qd * vn
        kt = PC[6 * k + 3] * sd
        gt = PC[6 * k + 5] * qd
        vt = -rvx * ny + rvy * nx - (R[i] * W[i] + R[j] * W[j])
        xi = hist[3 * k] + vt * dt
        ft = -kt * xi - gt * vt
        cap = mu * abs(fn)
        if abs(ft) > cap:
            ft = math.copysign(cap, ft)
            xi = -(ft + gt * vt) / kt
        hist[3 * k] = xi
        fx = fn * nx - ft * ny
        fy = fn * ny + ft * nx
        F[2 * i] += fx
        F[2 * i + 1] += fy
        F[2 * j] -= fx
        F[2 * j + 1] -= fy
        T[i] -= R[i] * ft
        T[j] -= R[j] * ft


def step_bytes(sim: Simulation) -> int:
    """Bytes one step reads or writes at least once: per pair its two indices, coefficient
    row and history (read and written); per grain pos, vel, force (read and written), spin,
    torque, the reference position and the coupling's five arrays, the factors of the call."""
    m = sim.pair_i.shape[0]
    n = sim.grains.count
    d = sim.grains.dimension
    r = 3 if d == 3 else 1
    per_pair = 2 * 8 + sim._pair_coef.shape[1] * 8 + 2 * sim.hist.shape[0] // max(m, 1) * 8
    per_grain = 8 * (2 * d * 3 + 2 * r * 2 + d + d * 3 + 6) + 16
    return m * per_pair + n * per_grain


def time_step(sim: Simulation, steps: int, repeats: int) -> float:
    """Median seconds per step of ``steps`` steps in one call, from the same state each time."""
    snap = sim.snapshot()
    sim._advance(2)
    times = []
    for _ in range(repeats):
        sim.restore(snap)
        t = time.perf_counter()
        sim._advance(steps)
        times.append((time.perf_counter() - t) / steps)
    sim.restore(snap)
    return statistics.median(times)


def time_minimal(sim: Simulation, steps: int, repeats: int) -> float:
    g = sim.grains
    args = (g.pos.reshape(-1), g.vel.reshape(-1), g.omega, g.radius, sim.pair_i, sim.pair_j,
            sim._pair_coef.reshape(-1), sim.hist.copy(), np.zeros(g.pos.size),
            np.zeros(g.count), DT, 0.5)
    minimal_pairs_2d(*args)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(steps):
            minimal_pairs_2d(*args)
        times.append((time.perf_counter() - t) / steps)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--counts", default="450,10000,100000")
    ap.add_argument("--dimension", type=int, choices=(2, 3), nargs="*", default=(2, 3))
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    bw = bandwidth(args.repeats)
    for name, value in bw.items():
        print(f"memory bandwidth, {name:20s} {value:6.1f} GB/s")
    one = bw["triad, 1 thread"]
    print(f"\n{'D':>2} {'N':>7} {'pairs':>8} {'touching':>8} {'us/step':>9} {'p-steps/s':>10} "
          f"{'pairs/s':>9} {'MB/step':>8} {'mem floor':>9} {'minimal':>9}")
    for dim in args.dimension:
        for n in (int(c) for c in args.counts.split(",")):
            sim = resting_pile(n, dim)
            steps = max(20, int(2e6 / n))
            per_step = time_step(sim, steps, args.repeats)
            m = sim.pair_i.shape[0]
            touching = int(sim.contacts()[0].shape[0])
            nbytes = step_bytes(sim)
            floor_s = nbytes / (one * 1e9)
            minimal = (f"{time_minimal(sim, steps, args.repeats) * 1e6:8.1f}u" if dim == 2
                       else f"{'-':>9}")
            print(f"{dim:2d} {n:7d} {m:8d} {touching:8d} {per_step * 1e6:9.1f} "
                  f"{n / per_step:10.3g} {m / per_step:9.3g} {nbytes / 1e6:8.2f} "
                  f"{floor_s * 1e6:8.1f}u {minimal}")
    print("\nus/step: the project's stepping loop (one call of many steps: both grain passes, the "
          "pair loop, the floor, rebuilds when due); mem floor: MB/step at the 1-thread triad "
          "bandwidth; minimal: the bare 2D pair loop on the same list (no grain passes).")


if __name__ == "__main__":
    main()
