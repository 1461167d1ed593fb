"""The resolved reference on the paper's scene: speed, and convergence of the comparison.

Prints (1) one fluid step at the default resolution (median ms), (2) the
full two-way coupled paper run (1.5 s simulated, not stopped at settling),
(3) the comparison at three grid resolutions over the falling phase: T1,
mean v_y at the end, and the median relative error of the cheap models'
fluid velocity (core and edge of the cloud), so that one sees whether the
default resolution is converged enough for the comparison.

    python benchmarks/bench_reference.py [--skip-full] [--t-window 0.3] [--cells 5e-3,2.5e-3,1.25e-3]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--skip-full", action="store_true")
    ap.add_argument("--t-window", type=float, default=0.3)
    ap.add_argument("--cells", default="5e-3,2.5e-3,1.25e-3")
    args = ap.parse_args()
    from hybrid.core import case as casefile
    from hybrid.studies.compare import run_compare
    from hybrid.core.runner import run_scene
    from hybrid.core.scene import load_or_prepare_bed, reference_solver

    case = casefile.load(CASE)
    bed = load_or_prepare_bed(case, CASE.parent)
    s = reference_solver(case)
    g = s.grid
    beta = np.where((np.abs(g.u_coordinates()[0]) < 0.005) & (g.u_coordinates()[1] > 0.1), 2e5, 0.0)
    beta_v = np.where((np.abs(g.v_coordinates()[0]) < 0.005) & (g.v_coordinates()[1] > 0.1), 2e5, 0.0)
    target = (np.zeros_like(beta), np.full_like(beta_v, -0.1))
    times = []
    for _ in range(15):
        t = time.perf_counter()
        s.step(resistance=(beta, beta_v), target=target)
        times.append(time.perf_counter() - t)
    print(f"one fluid step, {g.nx} x {g.ny} cells (dx {g.dx * 1e3:.2f} mm): "
          f"{np.median(times[3:]) * 1e3:.1f} ms (median of 12)")

    if not args.skip_full:
        r = run_scene(case, bed, fluid="reference", t_end=1.5, show_progress=False,
                      stop_when_settled=False).summary
        print(f"two-way coupled paper run, 1.5 s simulated: {r['wall_seconds']:.0f} s wall "
              f"({r['seconds_per_simulated_second']:.1f} s per simulated s), T1 = {r['T1']}")

    print(f"\ncomparison over the first {args.t_window} s at three resolutions:")
    print(f"{'cell mm':>8} {'cells':>9} {'T1 s':>6} {'mean vy m/s':>12} {'wall s':>7} "
          f"{'err none':>9} {'err Stokeslet core':>19} {'err Stokeslet edge':>19}")
    for h in (float(c) for c in args.cells.split(",")):
        c = case.replace({"run": {"t_end": args.t_window}})
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            rep = run_compare(c, bed, [], Path(tmp), 0.02, cell_size=h, show_progress=False)
            wall = time.perf_counter() - t0
        key = "Stokeslet, models 4 and 6 (self-consistent RPY, own forces)"
        core = [sn["errors"][key]["core"]["rel_l2"] for sn in rep["snapshots"]]
        edge = [sn["errors"][key]["edge"]["rel_l2"] for sn in rep["snapshots"]]
        none = [sn["errors"]["none (models 1, 2, 3, 5)"]["core"]["rel_l2"] for sn in rep["snapshots"]]
        o = rep["outcomes"]["reference"]
        sol = reference_solver(case, h)
        med = lambda v: np.median([x for x in v if x is not None])
        t1 = "-" if o["T1"] is None else f"{o['T1']:.3f}"
        print(f"{h * 1e3:>8.2f} {sol.grid.nx:>4}x{sol.grid.ny:<4} {t1:>6} "
              f"{rep['mean_vy_end']:>12.4f} {wall:>7.0f} {med(none):>9.2f} {med(core):>19.3f} "
              f"{med(edge):>19.3f}", flush=True)


if __name__ == "__main__":
    main()
