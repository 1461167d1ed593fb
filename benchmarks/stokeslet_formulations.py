"""Which Stokeslet formulations are stable on the paper's scene (models 4 and 6)?

Runs each (solve, kernel) pair from the same prepared bed and prints its
outcome: status and reason, T1, T2, radii, disturbance cost, wall time.  The
spectral radius of W and the smallest real eigenvalue of I + W on the
released bed explain the outcomes (dense eigenvalues, 900 x 900: a few s).

    python benchmarks/stokeslet_formulations.py [--models 4,6] [--t-end 3] [--interval 5e-4]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "paper.toml"


def spectrum(pos, d, kernel):
    from hybrid.forces.disturbance import SourceSet
    s = SourceSet(pos, d, 0.0, "i", kernel == "rpy")
    n = len(d)
    w = np.column_stack([s.apply(e.reshape(n, 2)).ravel() for e in np.eye(2 * n)])
    ev = np.linalg.eigvals(np.eye(2 * n) + w)
    return float(np.max(np.abs(ev - 1.0))), float(ev.real.min())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default="4,6")
    ap.add_argument("--t-end", type=float, default=3.0)
    ap.add_argument("--interval", type=float, default=None, help="disturbance interval (s)")
    args = ap.parse_args()
    from hybrid.core import case as casefile
    from hybrid.core.runner import run_scene
    from hybrid.core.scene import load_or_prepare_bed, release

    base = casefile.load(CASE)
    bed = load_or_prepare_bed(base, CASE.parent)
    g = release(base, bed)
    n = base.grains.count
    for kernel in ("oseen", "rpy"):
        rho, lam = spectrum(g.pos[:n], 2 * g.radius[:n], kernel)
        print(f"released bed, kernel {kernel}: spectral radius of W {rho:.1f}, "
              f"smallest real eigenvalue of I + W {lam:.3f}")
    print()
    head = (f"{'model':>5} {'solve':>15} {'kernel':>6} {'status':>8} {'T1 s':>6} {'T2 s':>6} "
            f"{'R_all mm':>8} {'R_90 mm':>7} {'max|v| m/s':>10} {'matvec/upd':>10} {'wall s':>7}  reason")
    print(head)
    for model in (int(m) for m in args.models.split(",")):
        for solve in ("lagged", "self-consistent"):
            for kernel in ("oseen", "rpy"):
                case = base.replace({"disturbance": {"solve": solve, "kernel": kernel}
                                     | ({"interval": args.interval} if args.interval else {})})
                s = run_scene(case, bed, model=model, t_end=args.t_end, show_progress=False).summary
                d = s["disturbance"]
                fmt = lambda v, k=1.0: "-" if v is None else f"{v * k:.3g}"
                vmax = s["validity"]["grain_reynolds_max"] * base.fluid.viscosity / (
                    base.fluid.density * base.grains.diameter)
                reason = "" if s["status"] == "settled" else s["message"][:110]
                print(f"{model:>5} {solve:>15} {kernel:>6} {s['status']:>8} {fmt(s['T1']):>6} "
                      f"{fmt(s['T2']):>6} {fmt(s['radius_all'], 1e3):>8} {fmt(s['radius_90'], 1e3):>7} "
                      f"{vmax:>10.3g} {d['matvecs'] / max(d['updates'], 1):>10.1f} "
                      f"{s['wall_seconds']:>7.1f}  {reason}", flush=True)


if __name__ == "__main__":
    main()
