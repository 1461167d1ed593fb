"""Cost of the Stokeslet disturbance's parts on the paper's released bed, against the CPU's peak.

Prints medians of ``--repeats`` timings of: the matrix-free sum (pair terms per second), the
dense assembly of W (pair terms per second), a dense product (GFlop/s and the memory traffic
it needs), the LU of I + W (GFlop/s), and one whole update (a warm-started, preconditioned
solve as a run makes it).  The peak is the CPU's: cores x clock x 32 double flops per cycle
(AVX-512, two fused multiply-add units) -- read from /proc/cpuinfo, stated, not measured.

    python benchmarks/bench_disturbance.py [--repeats 20]

With ``--scaling N1,N2,...`` it measures instead, for hex-packed beds of N grains (4 times
as wide as high, 0.1 m above the wall, zones i: real and mirror sources), one product W q by
the direct sum, by the direct sum in single precision and by the FMM at each
``--precisions``, interleaved (``--dimension 3``: fcc-layered beds as wide as high), wall and CPU seconds (medians), and the error of the last two
against the direct sum over all grains; ``--chart PNG``
draws time against N.  The crossover it finds is disturbance.FMM_MIN_GRAINS (docs/scale.md):

    nice -n 10 python benchmarks/bench_disturbance.py --scaling 1000,3000,10000,30000,100000 \
        --chart docs/scale/disturbance_scaling.png
"""
from __future__ import annotations

import argparse
import json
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


def _timed(fn) -> tuple[float, float, object]:
    """(wall s, CPU s, result) of one call."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w0, time.process_time() - c0, out


def scaling(counts, precisions, chart: str | None, dimension: int = 2) -> None:
    """The double direct sum against the single-precision sum and the FMM at each precision:
    one product on packed beds of each count (module docstring), in the plane or in space."""
    from hybrid.forces.disturbance import SourceSet, stokeslet_sum
    from hybrid.forces.single_sum import SingleSum
    from hybrid.forces.stokes_fmm import FmmSum
    from hybrid.core.scene import lattice_bed

    rng = np.random.default_rng(0)
    d = 1e-3
    rows = []
    sums = {"single": lambda: SingleSum(stokeslet_sum)}
    sums.update({f"fmm {p:g}": (lambda p=p: FmmSum(p, stokeslet_sum)) for p in precisions})
    print(f"{'N':>7} {'sources':>7} {'direct s':>9} {'CPU s':>6} "
          + " ".join(f"{name + ' s':>12} {'CPU s':>6} {'error':>8}" for name in sums))
    for n in counts:
        # 2D: 4 times as wide as high; 3D: fcc layers as wide as high (columns^3 sqrt 2 = n)
        columns = np.sqrt(4 * n) if dimension == 2 else (n / np.sqrt(2.0)) ** (1.0 / 3.0)
        pos = lattice_bed(n, d, max(1, int(round(columns))), dimension=dimension)
        pos[:, 1] += 0.1
        diam = np.full(n, d)
        q = rng.standard_normal((n, dimension))
        direct = SourceSet(pos, diam, 0.0, "i", True)
        fast = {name: SourceSet(pos, diam, 0.0, "i", True, approximate=make())
                for name, make in sums.items()}
        repeats = max(1, min(5, int(3e4 // n)))
        t_dir, c_dir = [], []
        t_fast, c_fast, err = ({name: [] for name in sums} for _ in range(3))
        for _ in range(repeats):            # interleaved, so that the load hits all alike
            w, c, exact = _timed(lambda: direct.apply(q))
            t_dir.append(w)
            c_dir.append(c)
            for name, source_set in fast.items():
                w, c, got = _timed(lambda: source_set.apply(q))
                t_fast[name].append(w)
                c_fast[name].append(c)
                err[name].append(float(np.linalg.norm(got - exact) / np.linalg.norm(exact)))
        row = {"n": n, "sources": len(direct.src_d), "direct": float(np.median(t_dir)),
               "direct_cpu": float(np.median(c_dir))}
        for name in sums:
            row.update({name: float(np.median(t_fast[name])),
                        f"{name} cpu": float(np.median(c_fast[name])),
                        f"{name} error": max(err[name])})
        rows.append(row)
        print(f"{n:>7} {row['sources']:>7} {row['direct']:>9.4f} {row['direct_cpu']:>6.2f} "
              + " ".join(f"{row[name]:>12.4f} {row[name + ' cpu']:>6.2f} "
                         f"{row[name + ' error']:>8.1e}" for name in sums), flush=True)
    print(f"({dimension}D beds; {time.strftime('%Y-%m-%d %H:%M')}, load average "
          f"{os.getloadavg()[0]:.1f}; "
          f"{os.cpu_count()} cores; medians of up to 5 interleaved products; error: the largest "
          f"||u - u_direct|| / ||u_direct|| over all grains)")
    if chart:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        n = np.array([r["n"] for r in rows])
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        ax.loglog(n, [r["direct_cpu"] for r in rows], "o-", color="C0", label="direct sum (all pairs)")
        ax.loglog(n, [r["direct"] for r in rows], "o:", color="C0", alpha=0.4)
        for k, name in enumerate(sums):
            label = ("direct sum in single precision" if name == "single"
                     else f"FMM, precision {name.split()[1]}")
            ax.loglog(n, [r[f"{name} cpu"] for r in rows], "s-", color=f"C{k + 1}", label=label)
            ax.loglog(n, [r[name] for r in rows], "s:", color=f"C{k + 1}", alpha=0.4)
        ax.set_xlabel("grains N")
        ax.set_ylabel("one product W q: CPU s (solid), wall s (dotted)")
        ax.set_title(f"Stokeslet/RPY sum with mirror images, packed {dimension}D bed")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        Path(chart).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(chart, dpi=120)
        Path(chart).with_suffix(".json").write_text(json.dumps(rows, indent=1))
        print(f"chart: {chart} (numbers: {Path(chart).with_suffix('.json')})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--scaling", help="grain counts, comma-separated: direct against single precision and FMM")
    ap.add_argument("--precisions", default="1e-3,3e-6", help="FMM precisions for --scaling")
    ap.add_argument("--chart", help="PNG of the --scaling times")
    ap.add_argument("--dimension", type=int, choices=(2, 3), default=2,
                    help="--scaling beds in the plane (2, default) or in space (3)")
    args = ap.parse_args()
    if args.scaling:
        scaling([int(float(x)) for x in args.scaling.split(",")],
                [float(x) for x in args.precisions.split(",")], args.chart, args.dimension)
        return

    from hybrid.core import case as casefile
    from hybrid.forces.disturbance import _BLAS, SourceSet, StokesletDisturbance
    from hybrid.core.scene import load_or_prepare_bed, release

    case = casefile.load(ROOT / "cases" / "paper.toml")
    n = case.grains.count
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
