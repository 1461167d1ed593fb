"""The FMM evaluation of the Stokeslet/RPY sum (hybrid.forces.stokes_fmm, issue 10 item 4).

Closed-form pair mobilities (Oseen, RPY far and overlapping, a grain's own mirror image),
the FMM against the direct sum on random clouds with images to the requested precision, the
solve through it, the automatic choice, and what a run reports.
"""
import json
import subprocess
import sys

import numpy as np
import pytest

from hybrid.forces.disturbance import (FMM_MIN_GRAINS, FMM_MIN_GRAINS_SINGLE, SourceSet,
                                      StokesletDisturbance, stokeslet_sum)
from hybrid.forces.stokes_fmm import FmmSum
from scenes import LATTICE_40

D = 1e-3


def fmm_set(pos, rpy, precision=1e-10, zones="v"):
    return SourceSet(np.asarray(pos, float), np.full(len(pos), D), 0.0, zones, rpy,
                     approximate=FmmSum(precision, stokeslet_sum))


@pytest.mark.parametrize("r", [0.6 * D, 0.95 * D, 1.5 * D, 7.0 * D])
def test_pair_mobility_is_oseen_and_rpy_in_closed_form(r):
    """Grain 1 at distance r along x from grain 0, both 7 d above the wall (zones i: real
    sources, no images): u_0 = K(r) q_1 with K's closed forms, along and across the line of
    centres (RPY overlapping for r < d: the FMM's near-field correction)."""
    h = 7 * D
    for rpy in (False, True):
        for q, along in (([1.0, 0.0], True), ([0.0, 1.0], False)):
            s = fmm_set([[0.0, h], [r, h]], rpy, zones="i")
            assert len(s.mirror) == 0 and len(s.real) == 2
            u = s.apply(np.array([[0.0, 0.0], q]))[0]
            if not rpy:
                expect = 3 * D / (4 * r) if along else 3 * D / (8 * r)
            elif r >= D:
                expect = (3 * D / (4 * r) - D**3 / (8 * r**3) if along
                          else 3 * D / (8 * r) + D**3 / (16 * r**3))
            else:
                expect = 1 - 3 * r / (8 * D) if along else 1 - 9 * r / (16 * D)
            assert (u[0] if along else u[1]) == pytest.approx(expect, rel=1e-8)
            assert abs(u[1] if along else u[0]) < 1e-10


def test_own_mirror_image_slows_a_grain_by_the_rpy_pair_term():
    """A grain at height h sees its image 2h below with strength -q: parallel to the wall
    u_x = -(3d/(16h) + d^3/(128 h^3)) q_x (RPY at separation 2h >= d, perpendicular to it)."""
    h = 0.03
    s = fmm_set([[0.0, h]], True, zones="v")
    u = s.apply(np.array([[1.0, 0.0]]))[0]
    assert u[0] == pytest.approx(-(3 * D / (16 * h) + D**3 / (128 * h**3)), rel=1e-8)
    assert abs(u[1]) < 1e-12


@pytest.mark.parametrize("rpy", [False, True])
@pytest.mark.parametrize("precision", [1e-3, 1e-6])
def test_fmm_matches_the_direct_sum_with_images(rpy, precision):
    """3000 grains over 5 x 5 cm, some overlapping, zones i (real and mirror sources by
    height): the FMM's relative error against the direct sum is within its precision, and
    the sampled check it reports agrees."""
    rng = np.random.default_rng(3)
    pos = rng.random((3000, 2)) * 0.05 + [0.0, 0.0005]
    pos[1::50] = pos[::50][: len(pos[1::50])] + [0.8 * D, 0.1 * D]     # overlapping pairs
    d = np.full(len(pos), D)
    q = rng.standard_normal((2, len(pos), 2))
    direct = SourceSet(pos, d, 0.0, "i", rpy)
    fmm = FmmSum(precision, stokeslet_sum)
    fast = SourceSet(pos, d, 0.0, "i", rpy, approximate=fmm)
    assert 0 < len(direct.mirror) < len(direct.real) < len(pos)
    exact, got = direct.apply_many(q), fast.apply_many(q)
    error = np.linalg.norm(got - exact) / np.linalg.norm(exact)
    assert error <= precision
    assert error > 1e-3 * precision            # an FMM, not a disguised direct sum
    rep = fmm.report()
    assert rep["fmm_products"] == 2 and rep["fmm_precision"] == precision
    assert 1e-3 * precision < rep["fmm_error_max"] <= precision


def test_solve_through_the_fmm_matches_the_dense_solve():
    """(I + W) u = W v solved matrix-free by FMM products equals the dense solve: the error
    of u is at most kappa(I + W) (below 100 on a packed column) times the relative residual
    (packed 300-grain lattice, RPY, mirror images)."""
    from hybrid.core.scene import lattice_bed
    pos = lattice_bed(300, D, 30)
    pos[:, 1] += 0.02
    d = np.full(len(pos), D)
    v = np.tile([0.0, -0.1], (len(pos), 1)) + np.random.default_rng(0).normal(0, 0.01, pos.shape)
    dense = StokesletDisturbance(operator="dense", tolerance=1e-10)
    fmm = StokesletDisturbance(evaluation="fmm", tolerance=1e-8)
    u_dense = dense.fluid_velocity(pos, v, d, np.zeros_like(v))
    u_fmm = fmm.fluid_velocity(pos, v, d, np.zeros_like(v))
    assert np.linalg.norm(u_fmm - u_dense) / np.linalg.norm(u_dense) < 100 * 1e-8
    assert fmm.report()["evaluation"] == "fmm" and dense.report()["evaluation"] == "direct"
    assert fmm.report()["fmm_precision"] == pytest.approx(1e-9)     # FMM_SHARE x tolerance
    assert fmm.factorisations == 0 and dense.factorisations == 1   # fmm: matrix-free, no W


def test_auto_chooses_the_fmm_above_the_crossover_with_the_mirror_wall():
    """At the default (adaptive) tolerance 9e-5 the single-precision sum up to its crossover
    FMM_MIN_GRAINS_SINGLE, the FMM above; at the fixed clock's 1e-5, whose tenth is below the
    single sum's error, the double sum up to FMM_MIN_GRAINS; Blake's wall always the double
    sum."""
    auto = StokesletDisturbance()
    assert auto.evaluation == "auto"
    assert auto.evaluation_for(FMM_MIN_GRAINS_SINGLE) == "fmm"
    assert auto.evaluation_for(FMM_MIN_GRAINS_SINGLE - 1) == "single"
    fixed = StokesletDisturbance(clock="fixed")
    assert fixed.evaluation_for(FMM_MIN_GRAINS - 1) == "direct"
    assert fixed.evaluation_for(FMM_MIN_GRAINS) == "fmm"
    assert StokesletDisturbance(wall="blake").evaluation_for(10 * FMM_MIN_GRAINS) == "direct"
    assert StokesletDisturbance(evaluation="direct").evaluation_for(10 * FMM_MIN_GRAINS) == "direct"
    assert StokesletDisturbance(evaluation="fmm").evaluation_for(2) == "fmm"
    with pytest.raises(ValueError, match="evaluation"):
        StokesletDisturbance(evaluation="multipole")
    for evaluation in ("fmm", "single"):
        with pytest.raises(ValueError, match="blake"):
            StokesletDisturbance(evaluation=evaluation, wall="blake")


CASE = LATTICE_40.format(base_width=0.04) + """
[run]
model = 4
dt = 5.0e-5
t_end = 0.02
output_interval = 5.0e-3
[disturbance]
evaluation = "{evaluation}"
wall = "{wall}"
"""


def run(tmp_path, evaluation, wall="mirror"):
    case = tmp_path / f"{evaluation}-{wall}.toml"
    case.write_text(CASE.format(evaluation=evaluation, wall=wall))
    out = tmp_path / f"out-{evaluation}-{wall}"
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "run", str(case), "--out", str(out),
                           "--quiet"], capture_output=True, text=True, timeout=300)
    return proc, out


def test_a_run_through_the_fmm_reports_its_precision_and_measured_error(tmp_path):
    proc, out = run(tmp_path, "fmm")
    assert proc.returncode == 0, proc.stderr
    dist = json.loads((out / "summary.json").read_text())["disturbance"]
    assert dist["evaluation"] == "fmm"
    assert dist["fmm_products"] == dist["matvecs"] > 0
    assert 0 < dist["fmm_error_max"] <= dist["fmm_precision"] == pytest.approx(0.1 * dist["solve_tolerance"])
    proc, out = run(tmp_path, "auto")          # 40 grains: the dense W
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "summary.json").read_text())["disturbance"]["evaluation"] == "direct"


def test_fmm_with_blakes_wall_is_refused_naming_the_keys(tmp_path):
    proc, out = run(tmp_path, "fmm", "blake")
    assert proc.returncode == 2
    assert "[disturbance] evaluation" in proc.stderr and "wall" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()
