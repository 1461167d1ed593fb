"""Stokeslet superposition (eqs. 13-14, appendix A, Table 6) against direct sums written here.

Reference numbers: a plain Python double loop of eq. 13 with the 3D Oseen tensor (eq. 14) or the
Rotne-Prager-Yamakawa tensor; the paper's Table 6 zone intervals; the classical point-force
two-sphere settling results; the dense grand mobility matrix M (F = M^-1 v).
"""
import math

import numpy as np
import pytest

from dem import Grains, Material, Simulation
from hybrid.forces import (AddedMass, DisturbanceDiverged, FluidForces, ForceModel, StokesDrag,
                           StokesletDisturbance)
from hybrid.forces.disturbance import SourceSet, stokeslet_sum
from hybrid.core.scene import lattice_bed

MU, D = 1.08e-3, 1.0e-3


def w_oseen(r_vec, mu=MU):
    r = np.linalg.norm(r_vec)
    return (np.eye(2) / r + np.outer(r_vec, r_vec) / r ** 3) / (8 * math.pi * mu)


def w_rpy(r_vec, a, mu=MU):
    r = np.linalg.norm(r_vec)
    rr = np.outer(r_vec, r_vec) / r ** 2
    if r >= 2 * a:
        return ((1 + 2 * a ** 2 / (3 * r ** 2)) * np.eye(2) + (1 - 2 * a ** 2 / r ** 2) * rr) \
            / (8 * math.pi * mu * r)
    return ((1 - 9 * r / (32 * a)) * np.eye(2) + 3 * r / (32 * a) * rr) / (6 * math.pi * mu * a)


def kernel(kind, d):
    return (lambda r: w_oseen(r)) if kind == "oseen" else (lambda r: w_rpy(r, 0.5 * d))


def direct_sum(pos, d, q, kind, wall_y=None, real=None, mirror=None):
    """Eq. 13 term by term: u_i = sum_{j != i, j real} w(x_i - x_j) 3 pi mu d_j q_j
    - sum_{j mirrored} w(x_i - x_j') 3 pi mu d_j q_j with x_j' = (x_j, 2 wall_y - y_j)."""
    n = len(pos)
    real = range(n) if real is None else real
    mirror = [] if mirror is None else mirror
    u = np.zeros((n, 2))
    for i in range(n):
        for j in real:
            if j != i:
                u[i] += kernel(kind, d[j])(pos[i] - pos[j]) @ (3 * math.pi * MU * d[j] * q[j])
        for j in mirror:
            img = np.array([pos[j, 0], 2 * wall_y - pos[j, 1]])
            u[i] -= kernel(kind, d[j])(pos[i] - img) @ (3 * math.pi * MU * d[j] * q[j])
    return u


def random_grains(n, rng, width=8 * D, y0=0.0, height=30 * D, min_sep=0.0):
    pos = []
    while len(pos) < n:
        p = rng.uniform([0, y0], [width, y0 + height])
        if all(np.linalg.norm(p - o) > min_sep for o in pos):
            pos.append(p)
    return np.array(pos)


# -- (a) the sum itself ------------------------------------------------------------------
@pytest.mark.parametrize("dense", [False, True], ids=["matrix-free", "dense"])
@pytest.mark.parametrize("kind", ["oseen", "rpy"])
def test_source_set_matches_direct_sum_with_mirrors(kind, dense):
    """20 random grains 0.5d-30d above the wall, zones 'v' (all real, all mirrored): SourceSet.apply
    equals the direct double loop, including pairs closer than d (RPY's inner branch).  rtol 1e-10:
    the kernel is compiled with fastmath, the loop here is plain float64."""
    rng = np.random.default_rng(7)
    pos = random_grains(20, rng, y0=0.5 * D, min_sep=0.3 * D)
    d = np.full(20, D)
    q = rng.normal(0, 0.05, (20, 2))
    assert np.min([np.linalg.norm(pos[i] - pos[j]) for i in range(20) for j in range(i)]) < D
    got = SourceSet(pos, d, 0.0, "v", kind == "rpy", dense).apply(q)
    ref = direct_sum(pos, d, q, kind, wall_y=0.0, mirror=range(20))
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("zones", ["i", "iii", "iv"])
def test_dense_matrix_equals_matrix_free_sum_with_zones(zones):
    """Grains 0.5 d - 30 d above the wall, so that Table 6's zones leave some grains without
    their real source, their mirror, or both: the assembled W applies as the kernel sum does."""
    rng = np.random.default_rng(11)
    pos = random_grains(40, rng, y0=0.5 * D, min_sep=0.3 * D)
    d = np.full(40, D)
    q = rng.normal(0, 0.05, (40, 2))
    free = SourceSet(pos, d, 0.0, zones, True)
    assert 0 < len(free.mirror) <= len(free.real) < 40
    np.testing.assert_allclose(SourceSet(pos, d, 0.0, zones, True, dense=True).apply(q),
                               free.apply(q), rtol=1e-12, atol=1e-15)


def test_stokeslet_sum_kernel_skips_coincident_source():
    """stokeslet_sum with mixed diameters and one source on a receiver: that source is skipped
    (j != i), the rest equal the Oseen direct sum (strength factor 3 pi mu d_s cancels 8 pi mu)."""
    rng = np.random.default_rng(1)
    recv = rng.uniform(0, 5 * D, (6, 2))
    src = np.vstack([recv[2], rng.uniform(0, 5 * D, (9, 2)) + [6 * D, 0]])
    d = rng.uniform(0.5 * D, 2 * D, 10)
    q = rng.normal(0, 0.1, (10, 2))
    out = np.empty((6, 2))
    stokeslet_sum(recv, np.ascontiguousarray(src), q, d, False, out)
    ref = np.zeros((6, 2))
    for i in range(6):
        for s in range(10):
            if not np.array_equal(recv[i], src[s]):
                ref[i] += w_oseen(recv[i] - src[s]) @ (3 * math.pi * MU * d[s] * q[s])
    np.testing.assert_allclose(out, ref, rtol=1e-10)


def test_rpy_kernel_is_continuous_and_regular_at_contact():
    """The two RPY branches meet at r = d (both give 1/(8 pi mu r)[(1+1/6) I + (1-1/2) rr] times
    3 pi mu d = (3/8)(7/6) and (3/8)(1/2)), so the sum is continuous across contact."""
    d = np.array([D])
    for r in (D * (1 - 1e-9), D * (1 + 1e-9)):
        out = np.empty((1, 2))
        stokeslet_sum(np.array([[r, 0.0]]), np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]]), d,
                      True, out)
        np.testing.assert_allclose(out[0], [0.375 * (7 / 6 + 0.5), 0.375 * 7 / 6], rtol=1e-7)


# -- (b) zones of Table 6 --------------------------------------------------------------------
# Paper Table 6, y in mm with d = 1 mm and the wall at y = -10 mm: (zone I, zone II) predicates.
# Zone I: real + mirror sources; zone II: real only; zone III / none: no source.
TABLE6 = {
    "i": (lambda y: y > 0, lambda y: 0 >= y > -5),
    "ii": (lambda y: y > 0, lambda y: False),
    "iii": (lambda y: y > 10, lambda y: 10 >= y > -5),
    "iv": (lambda y: y > -5, lambda y: False),
    "v": (lambda y: y >= -10, lambda y: False),
}


@pytest.mark.parametrize("setting", list(TABLE6))
@pytest.mark.parametrize("wall_y", [0.0, 0.0237])
def test_zones_follow_table6(setting, wall_y):
    """Grains at 3d, 7d, 12d, 25d above the wall (y = -7, -3, 2, 15 mm): give one grain a strength,
    look at the disturbance it makes at the other grains, and decide from the direct sums whether
    it acted as real + mirror, real only, or not at all; compare with Table 6."""
    heights = np.array([3.0, 7.0, 12.0, 25.0])
    pos = np.column_stack([np.array([0.0, 4.0, -3.0, 2.0]) * D, wall_y + heights * D])
    d = np.full(4, D)
    for k, h in enumerate(heights):
        y_table = h - 10.0
        zone1, zone2 = (f(y_table) for f in TABLE6[setting])
        q = np.zeros((4, 2))
        q[k] = [0.02, -0.05]
        got = SourceSet(pos, d, wall_y, setting, False).apply(q)
        real = direct_sum(pos, d, q, "oseen", wall_y, real=[k])
        both = direct_sum(pos, d, q, "oseen", wall_y, real=[k], mirror=[k])
        expected = both if zone1 else real if zone2 else np.zeros((4, 2))
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-15,
                                   err_msg=f"setting {setting}, grain at {h:g} d")


# -- (c) the self-consistent solve -----------------------------------------------------------
def kernel_blocks(recv, src, d_src, kind):
    """Dense (2R x 2S) matrix of w(x_r - x_s) (vectorised form of w_oseen / w_rpy); r = 0 -> 0."""
    dx = recv[:, None, :] - src[None, :, :]
    r = np.linalg.norm(dx, axis=2)
    live = r > 0
    r = np.where(live, r, 1.0)
    rr = dx[..., :, None] * dx[..., None, :] / (r ** 2)[..., None, None]
    eye = np.eye(2)[None, None]
    if kind == "oseen":
        k = (eye + rr) / (8 * math.pi * MU * r)[..., None, None]
    else:
        a = 0.5 * d_src[None, :]
        far = ((1 + 2 * a ** 2 / (3 * r ** 2))[..., None, None] * eye
               + (1 - 2 * a ** 2 / r ** 2)[..., None, None] * rr) / (8 * math.pi * MU * r)[..., None, None]
        near = ((1 - 9 * r / (32 * a))[..., None, None] * eye
                + (3 * r / (32 * a))[..., None, None] * rr) / (6 * math.pi * MU * a)[..., None, None]
        k = np.where((r >= 2 * a)[..., None, None], far, near)
    k = k * live[..., None, None]
    return k.transpose(0, 2, 1, 3).reshape(2 * len(recv), 2 * len(src))


def mobility_matrix(pos, d, kind, wall_y=None, mirrored=()):
    """Grand mobility M (2N x 2N): v = M F with F_i = 3 pi mu d_i (v_i - u_i), eq. 13 + images."""
    n = len(pos)
    m = np.kron(np.diag(1.0 / (3 * math.pi * MU * d)), np.eye(2)) + kernel_blocks(pos, pos, d, kind)
    mirrored = np.asarray(list(mirrored), dtype=int)
    if len(mirrored):
        img = pos[mirrored].copy()
        img[:, 1] = 2 * wall_y - img[:, 1]
        cols = np.ravel(np.column_stack([2 * mirrored, 2 * mirrored + 1]))
        m[:, cols] -= kernel_blocks(pos, img, d[mirrored], kind)
    return m


def test_dense_mobility_matches_loop():
    """The vectorised matrix used below equals the term-by-term loop (direct_sum) on 12 grains."""
    rng = np.random.default_rng(5)
    pos = random_grains(12, rng, y0=0.5 * D, min_sep=0.3 * D)
    d = np.full(12, D)
    q = rng.normal(0, 0.05, (12, 2))
    for kind in ("oseen", "rpy"):
        m = mobility_matrix(pos, d, kind, 0.0, mirrored=range(12))
        w = (m - np.kron(np.diag(1.0 / (3 * math.pi * MU * d)), np.eye(2))) * (3 * math.pi * MU * D)
        np.testing.assert_allclose(w @ q.ravel(), direct_sum(pos, d, q, kind, 0.0, mirror=range(12)).ravel(),
                                   rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("path", ["refinement", "preconditioned-gmres", "matrix-free"])
@pytest.mark.parametrize("kind,zones", [("rpy", "i"), ("oseen", "i"), ("rpy", "v"), ("oseen", "v")])
def test_self_consistent_forces_are_inverse_mobility(kind, zones, path, monkeypatch):
    """15 random grains.  zones 'i' with all grains 5d-10d above the wall: real sources, no mirrors;
    zones 'v': every grain also mirrored.  The self-consistent u gives F = 3 pi mu d (v - u) = M^-1 v
    (dense M built here).  Separations > 1.5 d keep I + W well conditioned for Oseen too.  Each
    solve path: mixed-precision refinement (dense), GMRES on the same factors (refinement
    refused after its first step), unpreconditioned GMRES (matrix-free)."""
    import hybrid.forces.disturbance as disturbance
    if path == "preconditioned-gmres":
        monkeypatch.setattr(disturbance, "REFINEMENT_CONTRACTION", 0.0)
    rng = np.random.default_rng(11)
    y0, height = (5.2 * D, 4.6 * D) if zones == "i" else (0.8 * D, 12 * D)
    pos = random_grains(15, rng, width=15 * D, y0=y0, height=height, min_sep=1.5 * D)
    d = np.full(15, D)
    v = rng.normal(0, 0.05, (15, 2))
    dist = StokesletDisturbance(kernel=kind, solve="self-consistent", zones=zones, wall_y=0.0,
                                tolerance=1e-12, operator="matrix-free" if path == "matrix-free" else "dense")
    u = dist.fluid_velocity(pos, v, d, np.zeros_like(v))
    assert dist.factorisations == (0 if path == "matrix-free" else 1)
    force = 3 * math.pi * MU * d[:, None] * (v - u)
    m = mobility_matrix(pos, d, kind, 0.0, mirrored=range(15) if zones == "v" else ())
    np.testing.assert_allclose(force.ravel(), np.linalg.solve(m, v.ravel()), rtol=1e-8,
                               atol=1e-9 * np.abs(force).max())


# Pair settling in a very viscous fluid (mu = 1000 x water): tau = m / (3 pi mu d) ~ 0.12 ms and
# v ~ 0.7 mm/s, so the pair relaxes in ~1 ms while moving ~1 um: it stays in zone II of setting i
# (5d < h <= 10d: real sources, no mirrors), i.e. an unbounded fluid.
MU_PAIR = 1.08
RHO, RHO_F, G = 2400.0, 1030.0, 9.81


def settle_pair(offsets, kind):
    """Terminal velocities (N,2) of grains at ``offsets`` (in d) around (0, 7.5 d), Stokes drag,
    no added mass, self-consistent Stokeslets, through a real dem.Simulation."""
    pos = np.array([0.0, 7.5 * D]) + np.asarray(offsets) * D
    g = Grains.create(pos, 0.5 * D, RHO)
    dist = StokesletDisturbance(kernel=kind, solve="self-consistent", zones="i", clock="fixed", interval=0.0,
                                wall_y=0.0, tolerance=1e-12)
    ff = FluidForces(ForceModel(StokesDrag(), AddedMass("none"), dist), RHO_F, MU_PAIR)
    # no contacts here: a soft material allows dt = tau/5 (the resistance is implicit)
    sim = Simulation(g, Material(1e5, 0.3, 0.5, 0.5), 2.5e-5, gravity=(0.0, -G), provider=ff,
                     coupling_steps=5)
    sim.run(300)                                  # 7.5 ms = 60 tau, 60 disturbance updates
    assert dist.updates >= 60
    return g.vel.copy(), g.pos - pos


def v_single():
    m = RHO * math.pi * D ** 3 / 6
    m_f = RHO_F * math.pi * D ** 3 / 6
    return (m - m_f) * G / (3 * math.pi * MU_PAIR * D)


@pytest.mark.parametrize("kind", ["oseen", "rpy"])
@pytest.mark.parametrize("r_over_d", [2.0, 3.0])
def test_vertical_pair_settles_faster(kind, r_over_d):
    """One grain above the other at separation r: v_pair / v_Stokes = 1 + 3a/(2r) (Oseen),
    1 + 3a/(2r) - a^3/r^3 (RPY), a = d/2.  Both grains fall equally; no sideways drift.
    GMRES at 1e-12 and 60 relaxation times leave < 1e-8; 1e-6 allowed."""
    a, r = 0.5 * D, r_over_d * D
    vel, moved = settle_pair([[0.0, -0.5 * r_over_d], [0.0, 0.5 * r_over_d]], kind)
    ratio = 1 + 3 * a / (2 * r) - (a ** 3 / r ** 3 if kind == "rpy" else 0.0)
    np.testing.assert_allclose(-vel[:, 1] / v_single(), [ratio, ratio], rtol=1e-6)
    assert np.all(np.abs(vel[:, 0]) < 1e-9 * v_single())
    assert abs(moved[0, 1] - moved[1, 1]) < 1e-6 * abs(moved[0, 1])


@pytest.mark.parametrize("kind", ["oseen", "rpy"])
@pytest.mark.parametrize("r_over_d", [2.0, 4.0])
def test_side_by_side_pair_settles_faster(kind, r_over_d):
    """Two grains side by side at separation r: v_pair / v_Stokes = 1 + 3a/(4r) (Oseen),
    1 + 3a/(4r) + a^3/(2 r^3) (RPY).  Their separation stays r (no drift apart or together)."""
    a, r = 0.5 * D, r_over_d * D
    vel, moved = settle_pair([[-0.5 * r_over_d, 0.0], [0.5 * r_over_d, 0.0]], kind)
    ratio = 1 + 3 * a / (4 * r) + (a ** 3 / (2 * r ** 3) if kind == "rpy" else 0.0)
    np.testing.assert_allclose(-vel[:, 1] / v_single(), [ratio, ratio], rtol=1e-6)
    assert np.all(np.abs(vel[:, 0]) < 1e-9 * v_single())
    assert abs(moved[0, 0] - moved[1, 0]) < 1e-9 * D


# -- (d) the lagged update on a packed column --------------------------------------------------
def column():
    pos = lattice_bed(450, D, 10) + [0.0, 0.1]    # 10 x 45 hex column, 0.1 m above the wall
    return np.ascontiguousarray(pos), np.full(450, D)


def test_lagged_update_diverges_on_packed_column():
    """The paper's literal u <- W (v - u) on a hex-packed 10 x 45 column of 1 mm grains settling at
    5 cm/s is stopped with DisturbanceDiverged within a few updates; the message points to
    the self-consistent solve."""
    pos, d = column()
    v = np.tile([0.0, -0.05], (450, 1))
    dist = StokesletDisturbance(kernel="oseen", solve="lagged", zones="i", wall_y=0.0)
    u = np.zeros_like(v)
    with pytest.raises(DisturbanceDiverged, match="self-consistent") as info:
        for _ in range(5):
            u = dist.fluid_velocity(pos, v, d, u)
    assert dist.updates <= 3
    assert "lagged" in str(info.value)


def test_column_spectral_radius_and_indefinite_oseen():
    """Dense W of the column built here (wall 100 m below, so images are negligible and W is
    symmetric): spectral radius ~36 and, with Oseen, I + W has a negative eigenvalue (SPEC's
    measured -0.23); SourceSet.spectral_radius (30 power steps) agrees to 5 %."""
    pos, d = column()
    w = mobility_matrix(pos, d, "oseen") * (3 * math.pi * MU * D) - np.eye(900)
    eig = np.linalg.eigvalsh(0.5 * (w + w.T))
    rho = np.abs(eig).max()
    assert 30 < rho < 42
    assert eig.min() + 1 < -0.1
    est = SourceSet(pos, d, -100.0, "i", False).spectral_radius()
    assert est == pytest.approx(rho, rel=0.05)


def test_self_consistent_rpy_solves_packed_column():
    """Same column, self-consistent RPY solve: finite u with (I + W) u = W v to the tolerance,
    W built densely here."""
    pos, d = column()
    v = np.tile([0.0, -0.05], (450, 1))
    dist = StokesletDisturbance(kernel="rpy", solve="self-consistent", zones="i", wall_y=0.0,
                                tolerance=1e-8)
    u = dist.fluid_velocity(pos, v, d, np.zeros_like(v))
    w = mobility_matrix(pos, d, "rpy", 0.0, mirrored=range(450)) * (3 * math.pi * MU * D)
    w -= np.eye(900)
    res = (u.ravel() + w @ u.ravel()) - w @ v.ravel()
    assert np.linalg.norm(res) <= 1e-7 * np.linalg.norm(w @ v.ravel())
    assert np.all(u[:, 1] < 0)                    # the fluid is dragged down with the cloud


def test_lagged_update_is_eq13_with_previous_u():
    """Where it is stable (three grains 6-10 d apart, wall far below), one lagged update is eq. 13
    literally: u = W (v - u_prev) with the u_prev handed in, by the direct sum."""
    pos = np.array([[0.0, 0.0], [6 * D, 1 * D], [2 * D, 9 * D]]) + [0.0, 0.05]
    d = np.full(3, D)
    v = np.array([[0.0, -0.1], [0.01, -0.08], [0.0, -0.12]])
    u_prev = np.array([[0.001, -0.02], [0.0, -0.01], [0.002, 0.0]])
    dist = StokesletDisturbance(kernel="oseen", solve="lagged", zones="v", wall_y=-100.0)
    u = dist.fluid_velocity(pos, v, d, u_prev)
    ref = direct_sum(pos, d, v - u_prev, "oseen", wall_y=-100.0, mirror=range(3))
    np.testing.assert_allclose(u, ref, rtol=1e-10)


def test_disturbance_object_reused_for_another_scene():
    """fluid_velocity(pos, vel, d, u_prev) on a 2-grain scene after the same object served a
    5-grain scene: same u as a fresh object (M^-1 check of the pair, to the solve tolerance).
    The warm start must not carry the previous scene's arrays over."""
    rng = np.random.default_rng(0)
    pos = rng.uniform(0, 0.01, (5, 2)) + [0.0, 0.05]
    v = rng.normal(0, 0.1, (5, 2))
    d = np.full(5, D)
    dist = StokesletDisturbance(zones="v", wall_y=0.0, tolerance=1e-12)
    u = dist.fluid_velocity(pos, v, d, np.zeros((5, 2)))
    dist.fluid_velocity(pos, v, d, u)
    u2 = dist.fluid_velocity(pos[:2].copy(), v[:2].copy(), d[:2].copy(), np.zeros((2, 2)))
    fresh = StokesletDisturbance(zones="v", wall_y=0.0, tolerance=1e-12).fluid_velocity(
        pos[:2].copy(), v[:2].copy(), d[:2].copy(), np.zeros((2, 2)))
    np.testing.assert_allclose(u2, fresh, rtol=1e-9, atol=1e-15)


def test_single_precision_w_moves_u_by_what_its_rounding_predicts():
    """The packed column, RPY: u solved exactly (numpy, double) with W stored in single
    precision differs from u with the double W by at most kappa(I + W) x 6e-8 (relative;
    kappa ~260, measured 1.4e-8), below what the default solve tolerance 3e-5 allows.  And the solver at
    the default budget keeps W single, at 1e-8 double."""
    pos, d = column()
    v = np.tile([0.0, -0.05], (450, 1))
    exact = {}
    for single in (False, True):
        w = SourceSet(pos, d, 0.0, "i", True, dense=True, single=single).matrix.astype(np.float64)
        a = np.eye(900) + w
        exact[single] = np.linalg.solve(a, w @ v.ravel())
    kappa = np.linalg.cond(a)
    assert 10 < kappa < 1000
    moved = np.linalg.norm(exact[True] - exact[False]) / np.linalg.norm(exact[False])
    assert 0 < moved < kappa * 6e-8
    for tolerance, dtype in ((0.0, np.float32), (1e-8, np.float64)):
        dist = StokesletDisturbance(tolerance=tolerance)
        dist.fluid_velocity(pos, v, d, np.zeros_like(v))
        assert dist._sources.matrix.dtype == dtype
