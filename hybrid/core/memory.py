"""Peak memory of a run, estimated from its validated case before anything is allocated.

``hybrid`` commands call :func:`check_fits` right after the case is validated: a scene that
will not fit the machine's available memory is refused (exit 2) with the numbers, instead of
an allocation error, a "maximum allowed dimension" traceback or the kernel's OOM killer half
an hour in.  The estimate is a sum of parts, each with a coefficient measured as the peak RSS
(``resource.getrusage(...).ru_maxrss``) of ``hybrid run`` on lattice beds (dt = 5e-5 s, 20
steps, frames and figures written; shared 2-core machine, 2026-12-14)::

    model 1,     20 000 grains:  266 MiB measured, 271 MiB estimated
    model 1,    100 000 grains:  396 MiB measured, 393 MiB estimated
    model 1,    300 000 grains:  697 MiB measured, 699 MiB estimated
    model 4,      1 000 grains:  301 MiB measured, 318 MiB estimated (dense W)
    model 4,      1 500 grains:  391 MiB measured, 414 MiB estimated (matrix-free W)
    model 4,      2 000 grains:  552 MiB measured, 548 MiB estimated (matrix-free W)
    model 1, reference fluid,  64 000 cells:  339 MiB measured, 356 MiB estimated
    model 1, reference fluid, 128 000 cells:  456 MiB measured, 473 MiB estimated

GRAIN_BYTES is the slope between 100 000 and 300 000 grains (1574 B), W_COPIES fits the
model-4 run at 2 000 grains (when the pre-run check took the spectrum of all grains; it now
takes that of at most SPECTRUM_MAX_GRAINS, and the matrix-free disturbance above
DENSE_MAX_GRAINS costs MATRIX_FREE_GRAIN_BYTES and, by FMM, FMM_GRAIN_BYTES a grain), CELL_BYTES the slope between the two grids (1909 B); the other
rows are checks of the fit.  The 40-grain scene of the tests peaks at 234 MiB
(BASELINE_BYTES).  For 10**9 grains the estimate is 1.5 TiB (the lattice bed's first array
alone is 7.5 GiB).

The memory available is /proc/meminfo's MemAvailable, lowered to what a cgroup limit leaves
(a container), or the environment variable HYBRID_MEMORY_LIMIT (bytes, or a number with K,
M, G or T, binary units): set it to keep hybrid below a share of a shared machine (the tests
set it to refuse a scene without allocating one).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from hybrid.errors import CaseError, MemoryRefused
from hybrid.core.scene import base_grain_count
from hybrid.core.stability import SPECTRUM_MAX_GRAINS
from hybrid.forces.disturbance import DENSE_MAX_GRAINS, StokesletDisturbance

MIB = 2**20
#: the interpreter with numpy, numba (its compiled kernels), scipy and matplotlib loaded
BASELINE_BYTES = 240 * MIB
#: per grain (mobile or base): the state arrays, pair list with contact history, coupling
#: arrays, the last good state and redo marks, frames and figures while they are written
GRAIN_BYTES = 1600
#: copies of the 2N x 2N float64 disturbance matrix W at the peak: the pre-run stability
#: check's eigenvalues of (W + W^T) / 2 (of at most SPECTRUM_MAX_GRAINS grains: a window of
#: larger beds); the dense operator (float32 W and its LU preconditioner, up to
#: DENSE_MAX_GRAINS grains) comes after them and needs less
W_COPIES = 2.5
#: per grain of the matrix-free disturbance (above DENSE_MAX_GRAINS): GMRES's Krylov basis
#: (GMRES_RESTART + 1 vectors of 2N doubles: 976 B), the source set with its images, the
#: solve's work vectors
MATRIX_FREE_GRAIN_BYTES = 3000
#: per grain, in addition, when the sum is made by FMM: fmm3dpy's Stokes FMM of grains in a
#: plane peaks at +41, +55, +29, +48 kB a grain for 5e3, 2e4, 5e4, 1e5 grains with their
#: images (peak RSS of one product less that before it, at precision 1e-3; its Laplace FMM
#: for the RPY term needs a quarter of that and runs after it).  The same number of points
#: spread through a cube needs 2.7 kB: FMM3D's tree is wasteful for planar data
FMM_GRAIN_BYTES = 55000
#: per cell of the reference fluid's MAC grid: fields, sparse operators, the pressure
#: Poisson matrix's LU factors (SuperLU fill-in) and the solver's work vectors
CELL_BYTES = 1900
#: per row of the time series held in memory (a tuple of 8 floats, and its array copy)
ROW_BYTES = 400
#: environment variable that sets the memory available to hybrid (bytes, or e.g. "2G")
LIMIT_VARIABLE = "HYBRID_MEMORY_LIMIT"
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}

#: what lowers each part, for the message
_FIXES = {
    "the grains' arrays": "lower [grains] count",
    "the disturbance": "lower [grains] count, or use a model without the Stokeslet "
                                "disturbance ([force_model] disturbance = \"none\")",
    "the reference fluid's grid": "raise [reference] cell_size (or lower [reference] height "
                                  "or [scene] base_width)",
    "the time series": "raise [run] output_interval or lower [run] t_end",
    "the interpreter and its libraries": "free memory on this machine",
}


@dataclass(frozen=True)
class Estimate:
    """Peak memory of one command (bytes), and its parts (name -> bytes)."""
    parts: dict
    processes: int = 1

    @property
    def total(self) -> float:
        return self.processes * sum(self.parts.values())

    @property
    def largest(self) -> str:
        return max(self.parts, key=self.parts.get)


def estimate(case, disturbed: bool = False, reference: bool = False,
             processes: int = 1) -> Estimate:
    """The peak memory of running ``case`` (validated): with the Stokeslet disturbance
    (``disturbed``), with the resolved reference fluid (``reference``), in ``processes``
    processes at once.  Python integers and floats throughout, so 10**20 grains give a
    number, not an overflow."""
    n = case.grains.count
    r = case.run
    parts = {"the interpreter and its libraries": BASELINE_BYTES,
             "the grains' arrays": GRAIN_BYTES * (n + base_grain_count(case)),
             "the time series": ROW_BYTES * (r.t_end / max(r.output_interval, r.dt) + 1)}
    if disturbed:
        dense = min(n, max(DENSE_MAX_GRAINS, SPECTRUM_MAX_GRAINS))
        free = n > DENSE_MAX_GRAINS
        fmm = free and StokesletDisturbance.from_case(case).evaluation_for(n) == "fmm"
        dim = case.scene.dimension                    # W is (D n) x (D n)
        parts["the disturbance"] = (W_COPIES * 8.0 * (dim * dense) ** 2
                                    + (MATRIX_FREE_GRAIN_BYTES * n if free else 0)
                                    + (FMM_GRAIN_BYTES * n if fmm else 0))
    if reference:
        h = case.reference.cell_size
        if case.scene.dimension == 3:        # the Navier-Stokes tank
            from hybrid.core.ns_reference import domain  # py-pde: slow to import
            cells = math.prod(domain(case)[2])
        else:
            cells = max(2, round(case.scene.base_width / h)) * max(2, round(case.reference.height / h))
        parts["the reference fluid's grid"] = CELL_BYTES * cells
    return Estimate(parts, processes)


def available() -> tuple[float, str]:
    """(bytes available to hybrid, where that number comes from)."""
    limit = os.environ.get(LIMIT_VARIABLE)
    if limit is not None:
        return parse_size(limit), f"{LIMIT_VARIABLE}={limit}"
    found = _meminfo_available()
    source = "MemAvailable in /proc/meminfo"
    if found is None:
        found = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        source = "free physical pages (sysconf)"
    group = _cgroup_room()
    if group is not None and group < found:
        return group, "the cgroup's memory limit less its usage"
    return found, source


def parse_size(text: str) -> float:
    """Bytes of "1073741824", "2G", "512M", "1.5T" (binary units); CaseError if malformed."""
    t = text.strip().upper().removesuffix("B").removesuffix("I")
    unit = t[-1:] if t[-1:] in _UNITS and t[-1:] else ""
    try:
        value = float(t[:-1] if unit else t) * _UNITS[unit]
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise CaseError(f"{LIMIT_VARIABLE}={text!r} is not a memory size: give bytes or a "
                        f"number with K, M, G or T, e.g. {LIMIT_VARIABLE}=4G, or unset it")
    return value


def _meminfo_available() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_room() -> float | None:
    """What a cgroup (v2, or v1) memory limit leaves, or None without a limit."""
    for limit, usage in (("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
                         ("/sys/fs/cgroup/memory/memory.limit_in_bytes",
                          "/sys/fs/cgroup/memory/memory.usage_in_bytes")):
        try:
            cap = Path(limit).read_text().strip()
            if cap == "max" or int(cap) >= 2**60:
                return None
            return float(int(cap) - int(Path(usage).read_text().strip()))
        except (OSError, ValueError):
            continue
    return None


def size_text(n: float) -> str:
    """'7.5 GiB', '512 MiB', or '8.7e+10 TiB' for absurd sizes."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if n >= scale or unit == "MiB":
            value = n / scale
            return f"{value:.3g} {unit}" if value < 1e5 else f"{value:.2e} {unit}"
    raise AssertionError


def check_fits(case, disturbed: bool = False, reference: bool = False,
               processes: int = 1) -> Estimate:
    """The estimate of ``estimate``; MemoryRefused if it is above the memory available."""
    est = estimate(case, disturbed, reference, processes)
    room, source = available()
    if est.total > room:
        part = est.largest
        each = f" ({processes} processes at once)" if processes > 1 else ""
        raise MemoryRefused(
            f"this run needs ~{size_text(est.total)} of memory{each} and {size_text(room)} "
            f"are available ({source}); most of it is {part} ({size_text(est.parts[part])}): "
            f"{_FIXES[part]}. (The estimate is hybrid.core.memory's, docs/formats.md.)")
    return est
