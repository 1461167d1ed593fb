"""Cost of one fluid_ref.NavierStokes step on the paper's tank (prints figures; not a test).

Grids: 3D 143 x 48 x 65 cells (x 0.43 m, y = vertical 0.145 m, z 0.195 m at 3 mm: the
paper's tank; y is the solver's vertical axis) and 2D 320 x 58 (x 0.8 m at 2.5 mm, the
existing fluid_ref scene).  Water rho = 1030 kg/m^3, mu = 1.08e-3 Pa s, the default walls
(no-slip, free-slip top).  Two cases per grid: eps == 1 with no resistance (the DCT pressure
solve), and a grain-cloud-like fluid-fraction hole (eps down to 0.6) with a resistance
and a force on it (the CG pressure solve), the hole moving down one cell per 5 steps.
Prints the median wall and CPU seconds per step (after two warm-up steps, the numba compile
excluded),
the CG iterations, the size of the solver's state (to_state), the peak of numpy's
temporaries during a step (tracemalloc), and the peak resident memory of the process; then
the CG iterations with a stiff resistance blob (beta dt / rho up to 1000) on 32^3.

    python benchmarks/bench_navier_stokes.py [--steps 20]
"""
from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from fluid_ref import NavierStokes, UniformGrid

GRIDS = {"3D tank 143 x 48 x 65 (3 mm)": ((0.0, 0.0, 0.0), (0.429, 0.144, 0.195), (143, 48, 65)),
         "2D 320 x 58 (2.5 mm)": ((-0.4, 0.0), (0.4, 0.145), (320, 58))}


def cloud(grid, step):
    """eps, resistance, target and force of a cloud 40 mm across falling one cell per 5 steps."""
    x = grid.cell_coordinates()
    centre = [0.5 * (lo + hi) for lo, hi in zip(grid.lower, grid.upper)]
    centre[1] = 0.1 - grid.spacing[1] * (step // 5)
    r2 = sum((x[a] - centre[a]) ** 2 for a in range(grid.dim))
    eps = 0.98 - 0.38 * np.exp(-r2 / 0.02 ** 2)
    blob = [np.exp(-sum((c - centre[a]) ** 2 for a, c in enumerate(grid.face_coordinates(b)))
                   / 0.02 ** 2) for b in range(grid.dim)]
    beta = tuple(2e4 * w for w in blob)
    target = tuple(-0.1 * w * (b == 1) for b, w in enumerate(blob))
    force = tuple(-500.0 * w * (b == 1) for b, w in enumerate(blob))
    return eps, beta, target, force


def bench(name, lower, upper, shape, steps):
    grid = UniformGrid(lower, upper, shape)
    for case in ("eps == 1", "cloud"):
        fluid = NavierStokes(grid, 1030.0, 1.08e-3)
        times, cpu, iterations = [], [], []
        for n in range(steps + 2):
            dt = min(fluid.stable_dt(0.5), 2e-3)
            if case == "cloud":
                eps, beta, target, force = cloud(grid, n)
                eps += fluid.fraction.mean() - eps.mean() if n else 0.0
            start, start_cpu = time.perf_counter(), time.process_time()
            if case == "cloud":
                fluid.step(dt, fraction=eps, force=force, resistance=beta, target=target)
            else:
                fluid.step(dt)
            times.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
            iterations.append(fluid.poisson_iterations)
        tracemalloc.start()              # numpy's allocations during one more step
        if case == "cloud":
            fluid.step(dt, fraction=eps, force=force, resistance=beta, target=target)
        else:
            fluid.step(dt)
        step_peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
        tracemalloc.stop()
        state = sum(v.nbytes for v in fluid.to_state().values() if isinstance(v, np.ndarray))
        t = np.array(times[2:])
        print(f"{name}, {case}: {np.median(t):.4f} s per step (quartiles {np.percentile(t, 25):.4f}"
              f" - {np.percentile(t, 75):.4f}), {np.median(cpu[2:]):.4f} CPU s, CG iterations {np.median(iterations[2:]):.0f}, "
              f"{int(np.prod(shape))} cells; state {state / 2 ** 20:.0f} MiB, temporaries of a step "
              f"{step_peak:.0f} MiB", flush=True)


def stiff_resistance():
    """CG iterations and continuity residual with a resistance blob of beta dt / rho = lam."""
    grid = UniformGrid((0.0, 0.0, 0.0), (0.1, 0.1, 0.1), (32, 32, 32))
    dt = 2e-3
    blob = [np.exp(-sum((c - 0.05) ** 2 for c in grid.face_coordinates(b)) / 0.01 ** 2)
            for b in range(3)]
    for lam in (0.2, 10.0, 1000.0):
        fluid = NavierStokes(grid, 1000.0, 1e-3)
        beta = tuple(lam * 1000.0 / dt * w for w in blob)
        target = tuple(-0.1 * w * (b == 1) for b, w in enumerate(blob))
        for _ in range(3):
            fluid.step(dt, resistance=beta, target=target)
        print(f"32^3, resistance blob beta dt / rho = {lam:g}: {fluid.poisson_iterations} CG "
              f"iterations, max |continuity residual| {np.abs(fluid.divergence()).max():.1e} 1/s",
              flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20)
    args = parser.parse_args()
    for name, (lower, upper, shape) in GRIDS.items():
        bench(name, lower, upper, shape, args.steps)
    stiff_resistance()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory {peak:.0f} MiB (the whole process, both grids)")


if __name__ == "__main__":
    main()
