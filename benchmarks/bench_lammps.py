"""Model 5 against LAMMPS on the same job (issue 10 item 5): the paper bed's release, 1.0 s.

Runs the peer's side-by-side script (shared/peers/lammps/side_by_side.sh: LAMMPS serial,
LAMMPS on 2 MPI ranks and this project's model 5, from the same prepared bed, the same
physics, 200 000 steps of 5 us, interleaved REPEAT times) from where it lies, and prints the
median loop time of each code with its range, the ratios, and both outcomes (T1, T2, radii,
measured on both dumps by the peer's analyse.py).  The target (issue 19; issue 10's was 0.5)
is a project time at most TARGET x LAMMPS's best (the faster of serial and 2 ranks) in the
same run.

    python benchmarks/bench_lammps.py                  # 3 interleaved repeats
    python benchmarks/bench_lammps.py --repeat 5 --peer /path/to/peers/lammps

Needs LAMMPS and Open MPI (Debian: apt-get update && apt-get install -y lammps openmpi-bin).
The machine is shared: the 2-rank runs suffer most from other load, so quote medians and
the load average printed with them.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INSTALL = "apt-get update && apt-get install -y lammps openmpi-bin"
#: where the peer's scripts are looked for, in order (the issue's ../shared/peers/lammps first)
PEER_PLACES = (ROOT.parent / "shared" / "peers" / "lammps", Path("/work/shared/peers/lammps"))
#: the project's time against LAMMPS's best that issue 19 asks for (docs/performance.md)
TARGET = 0.33
CODES = {"lammps_serial": "LAMMPS serial", "lammps_np2": "LAMMPS 2 ranks", "project": "project"}


def fail(message: str) -> None:
    print(f"bench_lammps: {message}", file=sys.stderr)
    raise SystemExit(2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repeats (default 3)")
    ap.add_argument("--peer", type=Path, default=None,
                    help="the folder of side_by_side.sh (default: ../shared/peers/lammps)")
    args = ap.parse_args()
    if args.repeat < 1:
        fail(f"--repeat {args.repeat}: give at least 1")
    missing = [tool for tool in ("lmp", "mpirun") if shutil.which(tool) is None]
    if missing:
        fail(f"{' and '.join(missing)} not found: LAMMPS is not installed. Install it with: "
             f"{INSTALL}")
    peer = args.peer or next((p for p in PEER_PLACES if (p / "side_by_side.sh").exists()), None)
    if peer is None or not (peer / "side_by_side.sh").exists():
        fail(f"side_by_side.sh not found in {args.peer or ' or '.join(map(str, PEER_PLACES))}: "
             f"point --peer at the folder of the LAMMPS peer")
    # the peer asks the project for the bed its paper case releases (project_bed.py, through
    # hybrid.scene.load_or_prepare_bed: prepared there if not cached), however many beds of
    # other seeds and cases cases/beds/ holds
    # the peer runs python3: this interpreter, with the project importable
    env = dict(os.environ, PROJECT=str(ROOT), REPEAT=str(args.repeat),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    proc = subprocess.run(["bash", str(peer / "side_by_side.sh")], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        print(proc.stdout, proc.stderr, sep="\n", file=sys.stderr)
        fail(f"the side-by-side script failed (exit {proc.returncode}); its output is above")
    report(proc.stdout)


def report(out: str) -> None:
    """Medians, ranges, ratios and outcomes from the side-by-side script's output."""
    times: dict[str, list[float]] = {k: [] for k in CODES}
    for code, _run, seconds in re.findall(r"^(lammps_serial|lammps_np2|project) (\d+) (\S+)$",
                                          out, re.M):
        times[code].append(float(seconds))
    header = next((line for line in out.splitlines() if line.startswith("==")), "")
    print(header.lstrip("= "))
    med = {k: statistics.median(v) for k, v in times.items() if v}
    for code, name in CODES.items():
        v = times[code]
        print(f"{name:>15}: median {med[code]:6.2f} s (range {min(v):.2f}-{max(v):.2f}, "
              f"{len(v)} runs)")
    best = min(med["lammps_serial"], med["lammps_np2"])
    print(f"ratio project / LAMMPS serial {med['project'] / med['lammps_serial']:.2f}, "
          f"/ LAMMPS 2 ranks {med['project'] / med['lammps_np2']:.2f}, "
          f"/ LAMMPS best {med['project'] / best:.2f} (target <= {TARGET})")
    print("outcomes (first repeat; T in s, radii in m):")
    for line in out.splitlines():
        if re.match(r"\s*(LAMMPS serial|LAMMPS 2 ranks|project):", line):
            print("  " + line.strip())
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
