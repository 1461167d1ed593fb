"""Cost per particle-step and peak memory against the number of grains (issue 10, items 3-4).

For each N and model, one ``hybrid run`` in its own process on a hex-packed bed of N of the
paper's grains, four times as wide as high (the wide release's shape, [preparation] method
= "lattice": the pour's own cost is measured apart, ``--pour``), or with ``--dimension 3`` an
fcc-layered bed as wide as high in a square container (`[scene] dimension = 3`), released
0.1 m above a base wide enough for it, for max(``--steps``, ``--particle-steps`` / N) steps of dt = 5 us, at most MAX_STEPS
(0.1 s: the packed bed's free fall before it lands at T1 ~ 0.2 s:
contacts, pair list, drag, solid fraction and, for models 4 and 6, the disturbance at its
first updates, the densest the bed gets).  Prints, per run: wall and CPU seconds of the run
loop (summary.json's wall_seconds; CPU of the process), particle-steps per second, seconds
per simulated second, the disturbance's updates, products and evaluation, and the process's
peak resident memory (ru_maxrss); with ``--chart PNG`` the cost per particle-step and the
peak memory against N.

    nice -n 10 python benchmarks/bench_scale.py --counts 450,2000,10000,100000 --models 1,5 \\
        --chart docs/scale/scaling.png
    nice -n 10 python benchmarks/bench_scale.py --counts 450,2000,10000 --models 4 --steps 200 --particle-steps 0
    nice -n 10 python benchmarks/bench_scale.py --pour 450,2000,10000    # the bed preparation
    nice -n 10 python benchmarks/bench_scale.py --dimension 3 --counts 450,2000,10000 --models 1,5 \
        --chart docs/scale/scaling3d.png --merge docs/scale/scaling.json

The cost of a full run is the per-simulated-second figure times 1.5 s; what a short run
does not hold (T1, the pile's spreading, the adaptive clock's later intervals) is said
beside the numbers in docs/scale.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DT = 5e-6
#: a short run's fixed costs (first pair list, frames, outputs) are ~0.3 s: a run needs
#: ~1e7 particle-steps before its rate means anything; at most 0.1 s simulated
MAX_STEPS = 20000
#: base grains are 2 mm; the base spans the bed and a margin each side (m), by dimension (a
#: 3D base is a square patch: 0.2 m a side would be 40 000 grains more)
BASE_MARGIN = {2: 0.2, 3: 0.03}

CASE = """
[grains]
count = {n}
[scene]
dimension = {dimension}
base_width = {base_width}
[preparation]
method = "{method}"
container_width = {width}
container_height = {height}
wall_grain_count = {wall_grains}
compression_force = {force}
[run]
model = {model}
dt = {dt}
t_end = {t_end}
output_interval = {output}
frame_interval = {frame}
"""


def bed_width(n: int, d: float = 1e-3, dimension: int = 2) -> float:
    """Width (m) of a hex-packed bed of n grains four times as wide as high (2D), or of a
    cube of n grains at the fcc layers' fraction ~0.6 (3D)."""
    if dimension == 3:
        return (n * math.pi / 6.0 * d ** 3 / 0.6) ** (1.0 / 3.0)
    return math.sqrt(4.0 * n * d * d * math.sqrt(3.0) / 2.0)


def write_case(folder: Path, n: int, model: int, steps: int, method: str = "lattice",
               dimension: int = 2) -> Path:
    width = round(bed_width(n, dimension=dimension), 4)
    t_end = steps * DT
    height = 3 * width / 4 + 0.02 if dimension == 2 else 2 * width + 0.02
    text = CASE.format(n=n, dimension=dimension,
                       base_width=round(width + 2 * BASE_MARGIN[dimension], 3), method=method,
                       width=width, height=round(height, 4),
                       wall_grains=max(2, int(width / 2e-3)),
                       force=round(0.05 * n / 450, 4), model=model, dt=DT, t_end=t_end,
                       output=t_end / 4, frame=t_end)
    path = folder / f"n{n}-m{model}-{method}-{dimension}d.toml"
    path.write_text(text)
    return path


#: the child process of one run: the run (with its outputs: series, frames, figures), or the
#: bed's preparation, timed by wall and CPU clocks; prints JSON with its peak memory
CHILD = """
import json, pathlib, resource, sys, time
from hybrid.core import case as c
from hybrid.core.scene import load_or_prepare_bed, make_bed
from hybrid.core.layout import RunFolder
from hybrid.core.runner import run_scene
path, out = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
k = c.load(path)
res = {}
w, p = time.perf_counter(), time.process_time()
if sys.argv[3] == "prepare":
    pos = make_bed(k)
    res["fill_height"] = float(pos[:, 1].max() - pos[:, 1].min()) + k.grains.diameter
else:
    bed = load_or_prepare_bed(k, path.parent)
    w, p = time.perf_counter(), time.process_time()
    run_scene(k, bed, out_dir=out, show_progress=False, stop_when_settled=False)
    res["summary"] = json.loads(RunFolder(out).summary.read_text())
res.update(wall=time.perf_counter() - w, cpu=time.process_time() - p,
           peak_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
print(json.dumps(res))
"""


def run_one(path: Path, out: Path, command: str = "run") -> dict:
    """One run (or bed preparation, command "prepare") in its own process: wall and CPU
    seconds of the run with its outputs, and the process's peak resident memory (MiB)."""
    proc = subprocess.run([sys.executable, "-c", CHILD, str(path), str(out), command],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{command} {path} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def releases(counts, models, steps, particle_steps, chart, merge=(), dimension: int = 2) -> None:
    rows = []
    print(f"{'N':>7} {'model':>5} {'steps':>6} {'run s':>8} {'CPU s':>8} {'p-steps/s':>9} {'/CPU s':>8} "
          f"{'s/sim s':>9} {'updates':>7} {'products':>8} {'evaluation':>10} {'peak MiB':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n in counts:
            for model in models:
                path = write_case(tmp, n, model, min(MAX_STEPS, max(steps, math.ceil(particle_steps / n))),
                                  dimension=dimension)
                res = run_one(path, tmp / f"out-{n}-{model}")
                s = res["summary"]
                dist = s.get("disturbance") or {}
                row = {"n": n, "model": model, "dimension": dimension, "steps": s["steps"], "wall": res["wall"],
                       "cpu": res["cpu"], "rate": n * s["steps"] / res["wall"],
                       "cpu_rate": n * s["steps"] / res["cpu"],
                       "per_sim_s": res["wall"] / s["simulated_time"],
                       "updates": dist.get("updates"), "products": dist.get("matvecs"),
                       "evaluation": dist.get("evaluation", "-"), "peak_mib": res["peak_mib"],
                       "fmm_error_max": dist.get("fmm_error_max")}
                rows.append(row)
                print(f"{n:>7} {model:>5} {row['steps']:>6} {row['wall']:>8.2f} {row['cpu']:>8.2f} "
                      f"{row['rate']:>9.3g} {row['cpu_rate']:>8.3g} {row['per_sim_s']:>9.4g} {row['updates'] or '-':>7} "
                      f"{row['products'] or '-':>8} {row['evaluation']:>10} {row['peak_mib']:>8.0f}",
                      flush=True)
    print(f"({time.strftime('%Y-%m-%d %H:%M')}, load average {os.getloadavg()[0]:.1f}, "
          f"{os.cpu_count()} cores; run and CPU s: the run with its preflight and outputs, "
          f"not the process's start; p-steps/s per wall s and per CPU s)")
    if chart:
        Path(chart).parent.mkdir(parents=True, exist_ok=True)
        Path(chart).with_suffix(".json").write_text(json.dumps(rows, indent=1))
        for extra in merge:
            rows += json.loads(Path(extra).read_text())
        _chart(rows, chart)


def pours(counts) -> None:
    """Wall, CPU and peak memory of ``hybrid prepare`` (the pour-and-compress of Fig. 4) in
    containers scaled with N (the wide release's shape), and its particle-steps per CPU s."""
    print(f"{'N':>7} {'wall s':>8} {'CPU s':>8} {'peak MiB':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for n in counts:
            path = write_case(tmp, n, 1, 1, method="pour")
            res = run_one(path, tmp, command="prepare")
            print(f"{n:>7} {res['wall']:>8.1f} {res['cpu']:>8.1f} {res['peak_mib']:>8.0f}  "
                  f"fill height {res['fill_height'] * 1e3:.1f} mm", flush=True)
    print(f"({time.strftime('%Y-%m-%d %H:%M')}, load average {os.getloadavg()[0]:.1f})")


def _chart(rows, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for model, dim in sorted({(r["model"], r.get("dimension", 2)) for r in rows}):
        mine = [r for r in rows if r["model"] == model and r.get("dimension", 2) == dim]
        mine = sorted(mine, key=lambda r: r["n"])
        n = [r["n"] for r in mine]
        c, mark = f"C{model - 1}", "o" if dim == 2 else "s"
        label = f"model {model}, {dim}D"
        ax1.loglog(n, [1e6 / r["cpu_rate"] for r in mine], f"{mark}-", color=c, label=label)
        ax1.loglog(n, [1e6 / r["rate"] for r in mine], f"{mark}:", color=c, alpha=0.4)
        ax2.loglog(n, [r["peak_mib"] for r in mine], f"{mark}-", color=c, label=label)
    ax1.set_xlabel("grains N")
    ax1.set_ylabel("us per particle-step (CPU solid, wall dotted)")
    ax1.set_title("cost per particle-step (packed bed; 2D circles, 3D squares)")
    ax2.axhline(4096, color="k", ls=":", label="4 GiB")
    ax2.set_xlabel("grains N")
    ax2.set_ylabel("peak resident memory (MiB)")
    ax2.set_title("peak memory of the run")
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    print(f"chart: {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--counts", default="450,2000,10000")
    ap.add_argument("--models", default="1,4,5")
    ap.add_argument("--steps", type=int, default=1000, help="fewest steps of a run")
    ap.add_argument("--particle-steps", type=float, default=2e7,
                    help="particle-steps a run should reach (steps = this / N, capped)")
    ap.add_argument("--chart", help="PNG of the cost and memory against N (its rows: .json beside)")
    ap.add_argument("--merge", nargs="*", default=(), help="rows (.json) of earlier runs to chart too")
    ap.add_argument("--pour", help="grain counts: time the bed preparation instead")
    ap.add_argument("--dimension", type=int, choices=(2, 3), default=2,
                    help="2: the plane (default); 3: grains in space ([scene] dimension = 3)")
    args = ap.parse_args()
    if args.pour:
        pours([int(float(x)) for x in args.pour.split(",")])
        return
    releases([int(float(x)) for x in args.counts.split(",")],
             [int(x) for x in args.models.split(",")], args.steps, args.particle_steps, args.chart,
             args.merge, args.dimension)


if __name__ == "__main__":
    main()
