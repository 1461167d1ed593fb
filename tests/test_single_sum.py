"""The single-precision evaluation of the Stokeslet/RPY sum (hybrid.forces.single_sum).

Closed-form pair mobilities in 2D and in tilted 3D geometry, the sum against the double sum
on random clouds with overlaps and mirror images (within SINGLE_SUM_ERROR, and not a double
sum in disguise), the solve through it against the dense solve, and what a run reports.
"""
import json

import numpy as np
import pytest

from hybrid.forces.disturbance import SINGLE_SUM_ERROR, SourceSet, StokesletDisturbance, stokeslet_sum
from hybrid.forces.single_sum import SingleSum
from test_stokes_fmm import run

D = 1e-3


def single_set(pos, rpy, zones="i"):
    summed = SingleSum(stokeslet_sum)
    return SourceSet(np.asarray(pos, float), np.full(len(pos), D), 0.0, zones, rpy,
                     approximate=summed), summed


@pytest.mark.parametrize("r", [0.6 * D, 0.95 * D, 1.5 * D, 7.0 * D])
@pytest.mark.parametrize("rpy", [False, True])
def test_pair_mobility_in_closed_form_in_the_plane_and_in_space(r, rpy):
    """Grain 1 at distance r from grain 0, both 7 d above the wall (zones i: real sources, no
    images), in 2D along x and in 3D along a tilted unit vector e: u_0 = K(r) q_1 with
    K = a I + b e e^T, a and a + b the closed forms across and along the line of centres
    (Oseen: 3d/(8r), 3d/(4r); RPY r >= d: + d^3/(16 r^3), - d^3/(8 r^3); RPY r < d:
    1 - 9r/(16d), 1 - 3r/(8d)), to single precision."""
    if not rpy:
        across, along = 3 * D / (8 * r), 3 * D / (4 * r)
    elif r >= D:
        across, along = 3 * D / (8 * r) + D**3 / (16 * r**3), 3 * D / (4 * r) - D**3 / (8 * r**3)
    else:
        across, along = 1 - 9 * r / (16 * D), 1 - 3 * r / (8 * D)
    h = 7 * D
    for e in (np.array([1.0, 0.0]), np.array([2.0, 1.0, -2.0]) / 3.0):
        home = np.zeros(len(e))
        home[1] = h
        s, _ = single_set([home, home + r * e], rpy)
        assert len(s.mirror) == 0 and len(s.real) == 2
        rng = np.random.default_rng(1)
        q = rng.standard_normal(len(e))
        u = s.apply(np.array([np.zeros(len(e)), q]))[0]
        expect = across * q + (along - across) * e * (e @ q)
        assert u == pytest.approx(expect, rel=2e-6, abs=2e-6 * np.abs(expect).max())


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("rpy", [False, True])
def test_single_sum_matches_the_double_sum_with_images(dim, rpy):
    """3000 grains on a jittered lattice (no closer than a DEM lets grains come, some pairs
    overlapping at 0.8 d), zones i (real and mirror sources by height), random strengths:
    the largest error of any component against the double sum, relative to the largest
    component, is below SINGLE_SUM_ERROR; the error is that of single precision (above 1e-9),
    and the sampled check the sum reports agrees."""
    rng = np.random.default_rng(3)
    side = 15 if dim == 3 else 55                # ~3000 grains on a jittered lattice of 1.5 d
    cells = np.stack(np.meshgrid(*[np.arange(side)] * dim, indexing="ij"), -1).reshape(-1, dim)
    pos = (cells[:3000] + rng.uniform(-0.15, 0.15, (3000, dim))) * 1.5 * D
    pos[:, 1] += 0.5 * D
    pos[1::50] = pos[::50][: len(pos[1::50])] + 0.8 * D * np.eye(dim)[0]     # overlapping pairs
    d = np.full(len(pos), D)
    q = rng.standard_normal((2, len(pos), dim))
    direct = SourceSet(pos, d, 0.0, "i", rpy)
    summed = SingleSum(stokeslet_sum)
    fast = SourceSet(pos, d, 0.0, "i", rpy, approximate=summed)
    assert 0 < len(direct.mirror) < len(direct.real) < len(pos)
    exact, got = direct.apply_many(q), fast.apply_many(q)
    error = np.abs(got - exact).max() / np.abs(exact).max()
    assert 1e-9 < error < SINGLE_SUM_ERROR
    rep = summed.report()
    assert rep["evaluation"] == "single" and rep["single_products"] == 2
    assert 1e-9 < rep["single_error_max"] < np.linalg.norm(got - exact) / np.linalg.norm(exact) * 10


@pytest.mark.parametrize("size", [1e-47, 1e30])
def test_strengths_beyond_float32s_range_keep_their_precision(size):
    """A GMRES vector's few source entries can be 1e-47 (seen in a 3D model-4 run: one source
    grain, its entry below float32's smallest number, the product came out 0): strengths of
    1e-47 and of 1e30 m/s give the double sum's product to single precision."""
    rng = np.random.default_rng(5)
    pos = rng.uniform(0.0, 0.01, (200, 3))
    pos[:, 1] += 0.02
    d = np.full(len(pos), D)
    q = rng.standard_normal(pos.shape) * size
    exact = SourceSet(pos, d, 0.0, "v", True).apply(q)
    summed = SingleSum(stokeslet_sum)
    got = SourceSet(pos, d, 0.0, "v", True, approximate=summed).apply(q)
    assert np.abs(exact).max() > 0
    assert np.abs(got - exact).max() / np.abs(exact).max() < SINGLE_SUM_ERROR
    assert max(summed.errors) < SINGLE_SUM_ERROR


def test_solve_through_the_single_sum_matches_the_dense_solve():
    """(I + W) u = W v by GMRES on single-precision products equals the dense double solve:
    the error of u is at most kappa(I + W) (below 100 on a packed column) times the solve's
    relative residual plus the products' error (packed 300-grain lattice, RPY, images)."""
    from hybrid.core.scene import lattice_bed
    pos = lattice_bed(300, D, 30)
    pos[:, 1] += 0.02
    d = np.full(len(pos), D)
    v = np.tile([0.0, -0.1], (len(pos), 1)) + np.random.default_rng(0).normal(0, 0.01, pos.shape)
    dense = StokesletDisturbance(operator="dense", tolerance=1e-10)
    single = StokesletDisturbance(evaluation="single", tolerance=1e-5)
    u_dense = dense.fluid_velocity(pos, v, d, np.zeros_like(v))
    u_single = single.fluid_velocity(pos, v, d, np.zeros_like(v))
    assert np.linalg.norm(u_single - u_dense) / np.linalg.norm(u_dense) < 100 * (1e-5 + SINGLE_SUM_ERROR)
    rep = single.report()
    assert rep["evaluation"] == "single" and rep["single_products"] == rep["matvecs"]
    assert single.factorisations == 0


def oseen_sum(pos, q):
    """u_i = sum over j != i of 3d/(8r) (I + e e^T) q_j, in double precision (eq. 14; the
    closed form of test_pair_mobility_in_closed_form_in_the_plane_and_in_space)."""
    u = np.zeros_like(q)
    for i in range(len(pos)):
        for j in range(len(pos)):
            if i != j:
                r = pos[i] - pos[j]
                dist = np.linalg.norm(r)
                e = r / dist
                u[i] += 3 * D / (8 * dist) * (q[j] + e * (e @ q[j]))
    return u


def test_reported_error_is_the_relative_error_over_the_sample():
    """Twelve grains 7 d above the wall (no images), random strengths, one product: the
    error the sum reports is ||u - u_exact|| / ||u_exact|| over its sampled receivers (all
    twelve), u_exact the double-precision Oseen sum written here, not that over the count."""
    rng = np.random.default_rng(7)
    pos = np.column_stack([np.arange(12) * 1.7 * D, 7 * D + rng.uniform(0, D, 12)])
    s, summed = single_set(pos, rpy=False)
    assert len(s.mirror) == 0
    q = rng.standard_normal((12, 2))
    u = s.apply(q)
    exact = oseen_sum(pos, q)
    expected = np.linalg.norm(u - exact) / np.linalg.norm(exact)
    assert 1e-9 < expected < SINGLE_SUM_ERROR            # single precision's, and small
    rep = summed.report()
    assert rep["single_sample_receivers"] >= 12 and rep["single_products"] == 1
    assert rep["single_error_max"] == pytest.approx(expected, rel=1e-4)
    assert rep["single_error_median"] == pytest.approx(expected, rel=1e-4)


def test_a_run_through_the_single_sum_reports_its_measured_error(tmp_path):
    """A real `hybrid run` of model 4 with evaluation = "single": every product went through
    it, and the error it measured on its sample is below SINGLE_SUM_ERROR."""
    proc, out = run(tmp_path, "single")
    assert proc.returncode == 0, proc.stderr
    dist = json.loads((out / "summary.json").read_text())["disturbance"]
    assert dist["evaluation"] == "single"
    assert dist["single_products"] == dist["matvecs"] > 0
    assert 0 < dist["single_error_max"] < SINGLE_SUM_ERROR


def test_single_with_blakes_wall_is_refused_naming_the_keys(tmp_path):
    proc, out = run(tmp_path, "single", "blake")
    assert proc.returncode == 2
    assert "[disturbance] evaluation" in proc.stderr and "wall" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()
