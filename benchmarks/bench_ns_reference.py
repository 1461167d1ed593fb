"""The Navier-Stokes reference on the 3D experiment: cost to settling, T1 and the radii.

Runs ``python -m hybrid.cli run cases/experiment3d.toml --fluid reference`` (model 4's
Di Felice drag and added mass, its Stokeslet disturbance replaced by the fluid) in a child
process under /usr/bin/time -v, to settling, and prints wall and CPU seconds, the peak
resident memory, T1 and the top-view radii beside the experiment's (T1 0.47 s; radii 38-42 mm
all grains, 32-36 mm for 90 %), and the fluid's share of the time.  Budget (issue 17): at
most 15 min on 2 cores and 2 GiB.  --cell-size and --tank override the case's [reference]
cell_size and tank_x = tank_z (m), for the grid and sub-domain tables of
docs/navier_stokes_reference.md.

    python benchmarks/bench_ns_reference.py [--cell-size 5e-3] [--tank 0.12] [--out DIR]
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from hybrid.core.layout import RunFolder

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "experiment3d.toml"
BUDGET_SECONDS, BUDGET_BYTES = 15 * 60, 2 * 2**30


def variant(cell_size: float | None, tank: float | None, folder: Path) -> Path:
    """The case file, with [reference] cell_size / tank_x, tank_z replaced, beside the
    original's beds/ (so the cached bed is found): a copy in ``folder`` linking beds/."""
    text = CASE.read_text()
    for key, value in (("cell_size", cell_size), ("tank_x", tank), ("tank_z", tank)):
        if value is not None:
            text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value!r}", text)
            if n != 1:
                raise SystemExit(f"{CASE} has no single '{key} = ' line in [reference]")
    path = folder / CASE.name
    path.write_text(text)
    (folder / "beds").symlink_to(CASE.parent / "beds", target_is_directory=True)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cell-size", type=float, default=None)
    ap.add_argument("--tank", type=float, default=None)
    ap.add_argument("--out", default=None, help="results folder (default: a temporary one)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        case = variant(args.cell_size, args.tank, Path(tmp))
        out = Path(args.out) if args.out else Path(tmp) / "run"
        cmd = ["/usr/bin/time", "-v", sys.executable, "-m", "hybrid.cli", "run", str(case),
               "--fluid", "reference", "--quiet", "--overwrite", "--out", str(out)]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        if proc.returncode != 0:
            print(proc.stderr[-3000:], file=sys.stderr)
            raise SystemExit(f"the run failed with exit {proc.returncode}")
        t = dict(re.findall(r"^\s*(.+?): (.+)$", proc.stderr, re.M))
        cpu = float(t["User time (seconds)"]) + float(t["System time (seconds)"])
        wall_text = t["Elapsed (wall clock) time (h:mm:ss or m:ss)"].split(":")
        wall = sum(float(x) * 60 ** i for i, x in enumerate(reversed(wall_text)))
        peak = int(t["Maximum resident set size (kbytes)"]) * 1024
        s = json.loads(RunFolder(out).summary.read_text())
    d = s["disturbance"]
    print(f"{d['source']}; status {s['status']} at {s['simulated_time']:.3f} s simulated")
    print(f"wall {wall:.0f} s, CPU {cpu:.0f} s (budget {BUDGET_SECONDS} s on 2 cores), "
          f"peak memory {peak / 2**20:.0f} MiB (budget {BUDGET_BYTES / 2**20:.0f} MiB); "
          f"the fluid {d['seconds']:.0f} s of {s['wall_seconds']:.0f} s run wall in "
          f"{d['updates']} steps (median {1e3 * d['interval_median']:.2f} ms)")
    e = s["experiment"]
    print(f"T1 {s['T1']:.3f} s (experiment {e.get('T1')}); radius all {1e3 * s['radius_all']:.1f} mm "
          f"(38-42), 90 % {1e3 * s['radius_90']:.1f} mm (32-36); most grains outside the "
          f"fluid at once {d['outside_max']}")


if __name__ == "__main__":
    main()
