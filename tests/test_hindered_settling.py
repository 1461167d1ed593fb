"""A hindered-settling lattice against the drag law's prediction (a multi-grain outcome).

64 of the paper's grains on a hex lattice 3 d apart (8 wide, 8 rows), falling with model 1
(Di Felice's hydrodynamic drag, eqs. 6-9, no added mass, no disturbance), never touching.
A grain's only link to the others is its solid fraction: eq. 3 counts the centres in its
10 d x 10 d window, 11 inside the lattice (phi = 11 pi / 400), 4 to 8 at its edges.

Independent numbers, computed here: phi of each grain by counting centres (numpy), and its
hindered terminal speed, the root of (m - m_f) g = 1/2 Cd rho_f (pi d^2 / 4) eps^-beta v^2
with Re = rho_f d v / mu (eqs. 6-9 written out, brentq).  After 0.12 s (six relaxation times
of ~20 ms) every grain whose window kept its count falls at that speed to 3e-4, the lattice's
inside ~10 % slower than its corners; and the solid fraction the run reports for every grain
is eq. 3 of the positions it ends at (it is refreshed as grains drift out of windows).
"""
import math

import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid.core.runner import SceneRun, continue_run
from hybrid.core.scene import make_bed

from scenes import hydrodynamic_terminal_speed

RHO, D, RHO_F, MU, G = 2400.0, 1.0e-3, 1030.0, 1.08e-3, 9.81
SPACING, COLUMNS, COUNT = 3.0, 8, 64


def window_counts(pos):
    """Centres in each grain's 10 d window (strict inequalities, itself included)."""
    dx = np.abs(pos[:, None, 0] - pos[None, :, 0])
    dy = np.abs(pos[:, None, 1] - pos[None, :, 1])
    return ((dx < 5 * D) & (dy < 5 * D)).sum(axis=1)


@pytest.fixture(scope="module")
def lattice():
    case = casefile.validate({
        "grains": {"count": COUNT, "youngs_modulus": 3e5},
        "scene": {"release_height": 0.05, "base_width": 0.1},
        "preparation": {"method": "lattice", "lattice_spacing": SPACING,
                        "container_width": COLUMNS * SPACING * D + 1e-6},
        "run": {"model": 1, "dt": 5e-5, "t_end": 0.12, "output_interval": 5e-3}})
    run = SceneRun(case, make_bed(case))
    start = window_counts(run.sim.grains.pos[:COUNT])
    return start, continue_run(run, None, show_progress=False)


def test_each_grain_falls_at_the_hindered_speed_of_its_window(lattice):
    start, result = lattice
    final = result.final
    assert result.summary["status"] == "t_end" and final["contacts"].max() == 0
    counts = window_counts(final["pos"])
    kept = counts == start
    assert kept.sum() >= 20 and set(counts[kept]) >= {4, 11}
    speed = -final["vel"][:, 1]
    want = np.array([hydrodynamic_terminal_speed(k * math.pi / 400.0) for k in counts])
    assert np.allclose(speed[kept], want[kept], rtol=3e-4, atol=0)
    inside, corner = speed[kept & (counts == 11)], speed[kept & (counts == 4)]
    assert np.all(inside < 0.92 * corner.min())


def test_reported_solid_fraction_is_that_of_the_final_positions(lattice):
    start, result = lattice
    counts = window_counts(result.final["pos"])
    assert np.any(counts != start)                       # windows did change during the fall
    assert np.allclose(result.final["solid_fraction"], counts * math.pi / 400.0, rtol=1e-12)
