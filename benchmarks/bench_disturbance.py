"""Cost of the Stokeslet disturbance's parts on the paper's released bed, against the CPU's peak.

Prints medians of ``--repeats`` timings of: the matrix-free sum (pair terms per second), the
dense assembly of W (pair terms per second), a dense product (GFlop/s and the memory traffic
it needs), the LU of I + W (GFlop/s), and one whole update (a warm-started, preconditioned
solve as a run makes it).  The peak is the CPU's: cores x clock x 32 double flops per cycle
(AVX-512, two fused multiply-add units) -- read from /proc/cpuinfo, stated, not measured.

    python benchmarks/bench_disturbance.py [--repeats 20]
"""
from __future__ import annotations

import argparse
import os
import re
import time
from pathlib import Path

import numpy as np
from scipy.linalg import lu_factor

ROOT = Path(__file__).resolve().parents[1]
#: double-precision flops per cycle and core with AVX-512 and two FMA units
FLOPS_PER_CYCLE = 32
#: flops of one pair term of the kernel (RPY branch, selects, sqrt and division counted as 1)
FLOPS_PER_PAIR = 30


def _clock_hz() -> float:
    text = Path("/proc/cpuinfo").read_text()
    return float(re.search(r"cpu MHz\s*:\s*([\d.]+)", text).group(1)) * 1e6


def _median_seconds(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()

    from hybrid import case as casefile
    from hybrid.forces.disturbance import _BLAS, SourceSet, StokesletDisturbance
    from hybrid.scene import load_or_prepare_bed, release

    case = casefile.load(ROOT / "cases" / "paper.toml")
    n = case["grains"]["count"]
    grains = release(case, load_or_prepare_bed(case, ROOT / "cases"))
    pos, d = grains.pos[:n].copy(), 2.0 * grains.radius[:n]
    v = np.tile([0.0, -0.1], (n, 1)) + np.random.default_rng(0).normal(0.0, 0.01, (n, 2))
    cores = os.cpu_count()
    peak = cores * _clock_hz() * FLOPS_PER_CYCLE
    free = SourceSet(pos, d, 0.0, "i", True)
    pairs = n * len(free.src_d)
    n2 = 2 * n
    with _BLAS.limit(limits=1, user_api="blas"):
        t_free = _median_seconds(lambda: free.apply(v), args.repeats)
        t_build = _median_seconds(lambda: SourceSet(pos, d, 0.0, "i", True, dense=True), args.repeats)
        dense = SourceSet(pos, d, 0.0, "i", True, dense=True)
        t_prod = _median_seconds(lambda: dense.apply(v), args.repeats)
        a = dense.matrix + np.eye(n2)
        t_lu = _median_seconds(lambda: lu_factor(a, check_finite=False), max(3, args.repeats // 5))
    dist = StokesletDisturbance()
    u = dist.fluid_velocity(pos, v, d, np.zeros_like(v))
    t_update = _median_seconds(lambda: dist.fluid_velocity(pos, 1.001 * v, d, u), args.repeats)

    print(f"paper bed: {n} grains, {len(free.src_d)} sources (real + mirror), {pairs:.3g} pair terms; "
          f"CPU peak {peak / 1e9:.0f} GFlop/s ({cores} cores x {_clock_hz() / 1e9:.2f} GHz x "
          f"{FLOPS_PER_CYCLE} flops/cycle)")
    rate = pairs / t_free
    print(f"matrix-free sum:   {t_free * 1e3:7.3f} ms  {rate:.3g} pair terms/s  "
          f"(~{rate * FLOPS_PER_PAIR / peak:.0%} of peak at {FLOPS_PER_PAIR} flops a term)")
    print(f"dense assembly:    {t_build * 1e3:7.3f} ms  {pairs / t_build:.3g} pair terms/s")
    flops = 2.0 * n2 * n2
    print(f"dense product:     {t_prod * 1e3:7.3f} ms  {flops / t_prod / 1e9:.2f} GFlop/s "
          f"({flops / t_prod / peak:.1%} of peak; reads {8 * n2 * n2 / t_prod / 1e9:.1f} GB/s: "
          f"bound by memory, one thread)")
    lu_flops = 2.0 / 3.0 * n2 ** 3
    print(f"LU of I + W:       {t_lu * 1e3:7.1f} ms  {lu_flops / t_lu / 1e9:.2f} GFlop/s "
          f"({lu_flops / t_lu / peak:.1%} of peak, one BLAS thread)")
    print(f"one update (warm): {t_update * 1e3:7.2f} ms  ({dist.matvecs / dist.updates:.1f} products "
          f"an update, {dist.factorisations} factorisation(s))")
    print(f"({time.strftime('%Y-%m-%d %H:%M')}, load average {os.getloadavg()[0]:.1f}; medians of "
          f"{args.repeats})")


if __name__ == "__main__":
    main()
