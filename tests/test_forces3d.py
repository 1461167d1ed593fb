"""The six force models' parts in 3D (issue 10 item 1): arrays (N, 3), gravity along -y, the
base the plane y = 0.

Reference numbers: volume fractions of known packings (simple cubic pi/6, FCC pi/(3 sqrt 2))
and centre counts by hand in the 10 d cube of eq. 3; the Stokes speed of a lone sphere; the
Rotne-Prager (1969) two-sphere mobilities along and across the line of centres; the
Rotne-Prager-Blake (Swan & Brady 2007) wall self-mobilities; Blake's (1971) formula written
out in numpy (tests/test_blake.py) and its Faxen terms by central differences; the direct
sum against the FMM.
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import dblquad

from dem.coupling import Coupling
from dem.grains import Grains
from hybrid.forces import AddedMass, FluidForces, ForceModel, HydrodynamicDrag, StokesDrag
from hybrid.forces.disturbance import SourceSet, StokesletDisturbance, stokeslet_sum
from hybrid.forces.solid_fraction import (SLICE_NODES, SLICE_WEIGHTS, SolidFraction,
                                          local_solid_fraction, sphere_fraction_in_window)
from hybrid.forces.stokes_fmm import FmmSum
from test_blake import blake_3d

D = 2.0 ** -10                    # ~0.98 mm: lattice coordinates are exact binary numbers
A = 0.5 * D
ONE = math.pi / 6.0 / 1000.0      # one grain of diameter d in a (10 d)^3 cube
FCC = math.pi / (3.0 * math.sqrt(2.0))
#: water as in the paper's runs, grains of quartz
RHO, RHO_F, MU, G = 2650.0, 1000.0, 1.0e-3, 9.81


def phi_with(pos, diameter=D, self_term="include", window="box"):
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    d = np.broadcast_to(np.asarray(diameter, dtype=np.float64), (len(pos),)).copy()
    return SolidFraction(self_term, window).of(pos, d, np.ones(len(pos), np.uint8))


def cubic(n, spacing):
    k = np.arange(-n, n + 1) * spacing
    return np.stack(np.meshgrid(k, k, k, indexing="ij"), -1).reshape(-1, 3)


def fcc(n, cell):
    """FCC sites (i, j, k) cell/2 with i + j + k even, |i|, |j|, |k| <= n."""
    k = np.arange(-n, n + 1)
    i, j, l = (x.ravel() for x in np.meshgrid(k, k, k, indexing="ij"))
    even = (i + j + l) % 2 == 0
    return np.column_stack([i[even], j[even], l[even]]) * (0.5 * cell)


def centre_index(pos):
    return int(np.flatnonzero(np.all(pos == 0.0, axis=1))[0])


# -- eq. 3 in 3D: a volume fraction in a 10 d cube ---------------------------------------------
def test_lone_grain_include_and_exclude():
    """A lone grain: (pi/6 d^3)/(10 d)^3 when it counts itself (box or smooth), 0 without."""
    for window in ("box", "smooth"):
        assert phi_with([[0.3, -0.2, 0.1]], window=window)[0] == pytest.approx(ONE, rel=1e-12)
        assert phi_with([[0.3, -0.2, 0.1]], self_term="exclude", window=window)[0] == 0.0


def test_simple_cubic_lattice():
    """Spacing d: the smooth window holds exactly 10 periods a side, phi = pi/6; the box counts
    the centres with |k| < 5 (those on the faces are out: strict), 9^3 = 729 grains, 728
    without itself; a corner grain of the lattice's edge sees 5^3 = 125 by its centres."""
    pos = cubic(7, D)
    c = centre_index(pos)
    assert phi_with(pos, window="smooth")[c] == pytest.approx(math.pi / 6.0, rel=1e-12)
    assert phi_with(pos)[c] == pytest.approx(729 * ONE, rel=1e-12)
    assert phi_with(pos, self_term="exclude")[c] == pytest.approx(728 * ONE, rel=1e-12)
    corner = int(np.flatnonzero(np.all(pos == 7 * D, axis=1))[0])
    assert phi_with(pos)[corner] == pytest.approx(125 * ONE, rel=1e-12)


def test_fcc_lattice_smooth_and_box():
    """Touching spheres on an FCC lattice (cubic cell a = sqrt 2 d), a cube about a site.
    Smooth: the cube holds 7 whole cells a side (7 a = 9.90 d), where the fraction is exactly
    pi/(3 sqrt 2) = 0.7405, and a shell of 1 - (7 a/10 d)^3 = 2.99 % of its volume of any
    density in [0, 1]: phi in [0.97 x 0.7405, 0.97 x 0.7405 + 0.0299].  Box: sites
    (i, j, k) a/2 with i + j + k even and |i| a/2 < 5 d, |i| <= 7: (15^3 - 1)/2 = 1687 centres,
    phi = 0.883 (19 % over: the edge effect of counting whole spheres by their centres).  On a
    lattice of 7 cells per 10 d (a = 10 d/7, spheres apart) the smooth window is exact,
    4 (pi/6) d^3/a^3 = 0.7184, and the box counts |i| <= 6: (13^3 + 1)/2 = 1099."""
    pos = fcc(8, math.sqrt(2.0) * D)
    c = centre_index(pos)
    shell = 1.0 - (7.0 * math.sqrt(2.0) / 10.0) ** 3
    smooth = phi_with(pos, window="smooth")[c]
    assert (1.0 - shell) * FCC <= smooth <= (1.0 - shell) * FCC + shell
    assert smooth == pytest.approx(FCC, abs=0.005)
    assert phi_with(pos)[c] == pytest.approx(1687 * ONE, rel=1e-12)
    cell = 10.0 * D / 7.0
    pos = fcc(8, cell)
    c = centre_index(pos)
    assert phi_with(pos, window="smooth")[c] == pytest.approx(4.0 * math.pi / 6.0 * D ** 3 / cell ** 3,
                                                              rel=1e-12)
    assert phi_with(pos)[c] == pytest.approx(1099 * ONE, rel=1e-12)


def brute_force_phi(pos, diameter, counted):
    """Eq. 3 in 3D by brute force over all pairs, in index order."""
    phi = np.empty(len(pos))
    for i, (p, di) in enumerate(zip(pos, diameter)):
        inside = np.all(np.abs(pos - p) < 5.0 * di, axis=1) & (counted != 0)
        phi[i] = math.fsum(np.pi / 6.0 * diameter[inside] ** 3) / (10.0 * di) ** 3
    return phi


def test_box_window_equals_brute_force_on_a_random_cloud():
    """400 grains of diameters d .. 2 d, 20 % uncounted, in a 25 d cube, and one far away:
    the cell search finds every centre a brute-force count finds (sums to rounding)."""
    rng = np.random.default_rng(3)
    pos = np.vstack([rng.uniform(0.0, 25 * D, (400, 3)), [[1.0, -1.0, 0.5]]])
    d = np.concatenate([rng.uniform(D, 2 * D, 400), [D]])
    counted = (rng.random(len(pos)) < 0.8).astype(np.uint8)
    counted[-1] = 1
    got = local_solid_fraction(pos, d, counted)
    np.testing.assert_allclose(got, brute_force_phi(pos, d, counted), rtol=1e-13)
    assert got[-1] == pytest.approx(ONE, rel=1e-12) and got.max() > 30 * ONE


def fraction_by_quadrature(dx, dy, dz, h, r):
    """Volume of the sphere (centre (dx, dy, dz)) inside [-h, h]^3 over its volume: the double
    integral over x, y of its z chord clipped to the cube, by scipy's dblquad."""
    def chord(y, x):
        s2 = r * r - (x - dx) ** 2 - (y - dy) ** 2
        if s2 <= 0.0:
            return 0.0
        s = math.sqrt(s2)
        return max(0.0, min(h, dz + s) - max(-h, dz - s))
    volume = dblquad(chord, max(-h, dx - r), min(h, dx + r), lambda x: max(-h, dy - r),
                     lambda x: min(h, dy + r), epsabs=1e-12, epsrel=1e-10)[0]
    return volume / (4.0 / 3.0 * math.pi * r ** 3)


@pytest.mark.parametrize("point", [(4.6, 0.1, -2.0), (4.8, 4.7, 0.0), (4.8, -4.7, 4.9),
                                   (5.0, 5.0, 5.0), (5.3, 4.9, -4.6), (-4.75, 4.9, 1.0),
                                   (5.45, 5.45, 5.45), (0.0, 0.0, 0.0)])
def test_sphere_fraction_against_quadrature(point):
    """The smooth window's sphere fraction (a cap across one face; slices across an edge or a
    corner) against scipy's double integral of clipped chords; 1/8 exactly at a corner."""
    dx, dy, dz = point
    got = sphere_fraction_in_window(dx * D, dy * D, dz * D, 5 * D, 0.5 * D, SLICE_NODES,
                                    SLICE_WEIGHTS)
    assert got == pytest.approx(fraction_by_quadrature(dx * D, dy * D, dz * D, 5 * D, 0.5 * D),
                                abs=1e-5)
    if point == (5.0, 5.0, 5.0):
        assert got == pytest.approx(0.125, rel=1e-12)


def test_smooth_phi_is_continuous_as_a_grain_crosses_a_corner():
    """A neighbour moves along the cube's diagonal from 4.2 d to 5.8 d (each coordinate) in
    steps of d/100: the box jumps by one grain at 5 d; the smooth phi falls monotonically
    from one grain to none by steps below 5 % of a grain."""
    steps = np.linspace(4.2, 5.8, 161) * D
    phi = np.array([phi_with([[0.0, 0.0, 0.0], [s, s, s]], window="smooth")[0] for s in steps]) - ONE
    box = np.array([phi_with([[0.0, 0.0, 0.0], [s, s, s]])[0] for s in steps]) - ONE
    assert phi[0] == pytest.approx(ONE, rel=1e-12) and phi[-1] == pytest.approx(0.0, abs=1e-18)
    assert np.all(np.diff(phi) <= 1e-18) and np.abs(np.diff(phi)).max() < 0.05 * ONE
    assert set(np.round(box / ONE, 9)) == {0.0, 1.0}


# -- drag, buoyancy: a lone sphere falls at its Stokes speed ------------------------------------
def grains3d(pos, density=RHO):
    """Grains of diameter D at pos (N, 3), built field by field (3D arrays throughout)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    n = len(pos)
    radius = np.full(n, A)
    mass = density * 4.0 / 3.0 * math.pi * radius ** 3
    return Grains(pos.copy(), np.zeros((n, 3)), np.zeros((n, 3)), radius, mass,
                  0.4 * mass * radius ** 2, np.zeros(n, np.uint8))


def fall(ff, grains, dt, steps, coupling_steps):
    """Integrate the grains under gravity (0, -g, 0) and the provider's coupling only, by
    implicit Euler in the resistance: (m + m_a) (v' - v)/dt = m g + F - c (v' - u)."""
    n = grains.count
    sim = SimpleNamespace(grains=grains, time=0.0, dt=dt, gravity=np.array([0.0, -G, 0.0]),
                          coupling_steps=coupling_steps, resistance_impulse=np.zeros((n, 3)))
    coupling = Coupling(np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.zeros(n))
    for step in range(steps):
        if step % coupling_steps == 0:
            ff.update(sim, coupling)
        m = (grains.mass + coupling.added_mass)[:, None]
        c = coupling.resistance[:, None]
        push = grains.mass[:, None] * sim.gravity + coupling.force + c * coupling.ref_velocity
        grains.vel[:] = (m * grains.vel + dt * push) / (m + dt * c)
        grains.pos += dt * grains.vel
        sim.time += dt
    return coupling


def test_lone_sphere_reaches_the_stokes_speed():
    """Model 5 in 3D (Stokes drag, buoyancy -m_f g with g = (0, -g, 0)): the velocity tends to
    (0, -(rho_s - rho_f) g d^2/(18 mu), 0); tau = m/(3 pi mu d) = 0.14 s, 40 tau simulated."""
    g = grains3d([[1e-3, 0.05, -2e-3]])
    ff = FluidForces(ForceModel(StokesDrag(), AddedMass("none")), RHO_F, MU)
    coupling = fall(ff, g, 2e-2, 300, 1)
    v_stokes = (RHO - RHO_F) * G * D ** 2 / (18.0 * MU)
    np.testing.assert_allclose(g.vel[0], [0.0, -v_stokes, 0.0], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(coupling.force[0], [0.0, RHO_F * math.pi / 6 * D ** 3 * G, 0.0],
                               rtol=1e-14)


def test_hydrodynamic_drag_depends_on_the_speed_not_the_direction():
    """Eq. 8 in 3D: a grain moving at (3, -4, 12)/13 w has the resistance of one moving at
    (0, -w) in the plane, at every phi; its force is along -(v - u) in three components."""
    law = HydrodynamicDrag()
    w = np.array([1e-3, 0.02, 0.3])
    phi = np.array([0.0, 0.3, 0.6])
    d = np.full(3, D)
    c3, c2 = np.empty(3), np.empty(3)
    v3 = w[:, None] * np.array([3.0, -4.0, 12.0]) / 13.0
    law.resistance(v3, np.zeros((3, 3)), phi, d, RHO_F, MU, c3)
    law.resistance(np.column_stack([np.zeros(3), -w]), np.zeros((3, 2)), phi, d, RHO_F, MU, c2)
    np.testing.assert_allclose(c3, c2, rtol=1e-14)
    np.testing.assert_allclose(law.force(v3, np.zeros((3, 3)), phi, d, RHO_F, MU), -c3[:, None] * v3)


# -- the Stokeslet disturbance in 3D --------------------------------------------------------
def pair_velocity(direction, force_dir, r, kind):
    """The velocities (2, 3) / U0 of two spheres at separation r along ``direction`` pushed
    equally along ``force_dir`` (unbounded fluid): U0 ((1 + along) e e^T + (1 + across)
    (I - e e^T)) f, Rotne-Prager (1969) / Batchelor (1976) far field, a = d/2."""
    e = np.asarray(direction, float) / np.linalg.norm(direction)
    f = np.asarray(force_dir, float) / np.linalg.norm(force_dir)
    if kind == "rpy":
        along, across = 1.5 * A / r - A ** 3 / r ** 3, 0.75 * A / r + 0.5 * A ** 3 / r ** 3
    else:
        along, across = 1.5 * A / r, 0.75 * A / r
    v = (1.0 + along) * e * (e @ f) + (1.0 + across) * (f - e * (e @ f))
    return np.tile(v, (2, 1))


@pytest.mark.parametrize("kind", ["rpy", "oseen"])
@pytest.mark.parametrize("operator", ["dense", "matrix-free"])
@pytest.mark.parametrize("direction, force_dir", [((0, 1, 0), (0, -1, 0)), ((1, 0, 0), (0, -1, 0)),
                                                  ((0, 0, 1), (1, 0, 0)), ((1, 2, -2), (0, -1, 0)),
                                                  ((2, -1, 3), (1, 1, -1))])
def test_two_spheres_move_with_the_rotne_prager_mobility(kind, operator, direction, force_dir):
    """Two equal spheres at r = 2.5 d, 7.5 d above the base (zone II of Table 6 setting i: real
    sources, no images: an unbounded fluid).  With Stokes drag the force on grain i is
    3 pi mu d (v_i - u_i): given the velocities of the closed form for a common force along
    force_dir, the self-consistent solve returns u with v - u = U0 f on both grains; along and
    across the line of centres, and with the pair tilted out of every coordinate plane."""
    r = 2.5 * D
    e = np.asarray(direction, float) / np.linalg.norm(direction)
    pos = np.array([0.002, 7.5 * D, -0.001]) + np.outer([-0.5, 0.5], e * r)
    f = np.asarray(force_dir, float) / np.linalg.norm(force_dir)
    u0 = 0.01
    vel = u0 * pair_velocity(direction, force_dir, r, kind)
    dist = StokesletDisturbance(kernel=kind, zones="i", operator=operator, tolerance=1e-13)
    u = dist.fluid_velocity(pos, vel, np.full(2, D), np.zeros((2, 3)))
    np.testing.assert_allclose(vel - u, u0 * np.tile(f, (2, 1)), rtol=0, atol=1e-12 * u0)


def test_a_settling_pair_through_the_force_model():
    """Model 6's parts in 3D (Stokes drag, constant added mass, self-consistent RPY Stokeslets
    every coupling interval), a viscous fluid (mu = 1.08 Pa s: tau ~ 0.2 ms), the pair tilted
    at r = 3 d: the terminal velocities are the Rotne-Prager ones for the buoyant weight."""
    mu = 1.08
    e = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    r = 3.0 * D
    g = grains3d(np.array([0.0, 7.5 * D, 0.0]) + np.outer([-0.5, 0.5], e * r))
    dist = StokesletDisturbance(kernel="rpy", zones="i", clock="fixed", interval=0.0, tolerance=1e-12)
    ff = FluidForces(ForceModel(StokesDrag(), AddedMass("constant"), dist), RHO_F, mu)
    fall(ff, g, 2.5e-5, 400, 5)
    u0 = (RHO - RHO_F) * G * D ** 2 / (18.0 * mu)
    np.testing.assert_allclose(g.vel, u0 * pair_velocity(e, (0, -1, 0), r, "rpy"), rtol=1e-6)
    assert dist.updates >= 80


# -- the base's images in 3D --------------------------------------------------------------------
HEIGHTS = [1.0, 1.25, 2.0, 3.5, 10.0]


def self_mobility3d(h, kernel, wall, dense=True):
    """1 + W (3 x 3) of one grain at h radii above the base."""
    src = SourceSet(np.array([[0.3, h * A, -0.2]]), np.array([D]), 0.0, "v", kernel == "rpy",
                    dense=dense, wall=wall)
    w = src.matrix if dense else np.stack([src.apply(e.reshape(1, 3)).ravel() for e in np.eye(3)], 1)
    return np.eye(3) + w


@pytest.mark.parametrize("dense", [True, False], ids=["dense", "matrix-free"])
@pytest.mark.parametrize("h", HEIGHTS)
def test_wall_self_mobility_in_3d(h, dense):
    """RPY + Blake: 1 - 9/(8h) + 1/(2h^3) - 1/(8h^5) normal (y), 1 - 9/(16h) + 1/(8h^3) -
    1/(16h^5) parallel in x and in z, no coupling; Oseen + the paper's mirror: 1 - 3/(4h)
    normal, 1 - 3/(8h) parallel (the mirror's 3a/(4h))."""
    m = self_mobility3d(h, "rpy", "blake", dense)
    parallel = 1 - 9 / (16 * h) + 1 / (8 * h ** 3) - 1 / (16 * h ** 5)
    np.testing.assert_allclose(np.diag(m), [parallel, 1 - 9 / (8 * h) + 1 / (2 * h ** 3)
                                            - 1 / (8 * h ** 5), parallel], rtol=1e-12)
    assert np.all(m[~np.eye(3, dtype=bool)] == 0.0)
    mirror = self_mobility3d(h, "oseen", "mirror", dense)
    np.testing.assert_allclose(np.diag(mirror), [1 - 3 / (8 * h), 1 - 3 / (4 * h), 1 - 3 / (8 * h)],
                               rtol=1e-12)


SWAP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])     # y <-> z


def blake(x, y):
    """Blake's tensor (test_blake.blake_3d, wall normal its z) with the wall normal y."""
    return SWAP @ blake_3d(SWAP @ x, SWAP @ y) @ SWAP


def test_point_blake_pair_field_in_3d():
    """The code's point-Blake sum (kernel oseen, a source and its image) at random receivers
    off the source's vertical planes equals 3d/8 x Blake's formula, all nine components."""
    rng = np.random.default_rng(3)
    for _ in range(6):
        s = rng.uniform([-0.01, 1.5 * A, -0.01], [0.01, 30 * A, 0.01])
        recv = rng.uniform([-0.02, 1.5 * A, -0.02], [0.02, 40 * A, 0.02], (12, 3))
        q = rng.normal(0.0, 0.05, 3)
        out = np.empty((12, 3))
        stokeslet_sum(recv, np.array([s, s * [1, -1, 1]]), np.array([q, -q]), np.full(2, D),
                      False, out, 1, 0.0)
        ref = np.array([0.375 * D * blake(x, s) @ q for x in recv])
        np.testing.assert_allclose(out, ref, rtol=1e-11, atol=1e-13 * np.abs(ref).max())


def faxen_blake_image(x, y, step):
    """(1 + a^2/6 lap_x)(1 + a^2/6 lap_y) of Blake's image part (3 x 3), central differences."""
    img = lambda xx, yy: blake(xx, yy) - blake_free(xx - yy)
    e = np.eye(3) * step

    def faxen_y(xx):
        lap = sum(img(xx, y + ek) + img(xx, y - ek) - 2 * img(xx, y) for ek in e) / step ** 2
        return img(xx, y) + A * A / 6 * lap

    lap_x = sum(faxen_y(x + ek) + faxen_y(x - ek) - 2 * faxen_y(x) for ek in e) / step ** 2
    return faxen_y(x) + A * A / 6 * lap_x


def blake_free(v):
    n = np.linalg.norm(v)
    return np.eye(3) / n + np.outer(v, v) / n ** 3


def test_rotne_prager_blake_pair_block_in_3d():
    """RPY + Blake, two grains in general position: W's off-diagonal 3 x 3 block equals the
    free RPY tensor (r > d) plus the Faxen-corrected Blake image (central differences), so the
    transverse horizontal part is the 3D one, not a copy of the plane's."""
    rng = np.random.default_rng(4)
    for _ in range(3):
        pos = np.array([rng.uniform([0, 1.2 * A, 0], [0.1 * D, 6 * A, 0.1 * D]),
                        rng.uniform([2.5 * D, 1.2 * A, 1.5 * D], [6 * D, 12 * A, 4 * D])])
        w = SourceSet(pos, np.full(2, D), 0.0, "v", True, dense=True, wall="blake").matrix
        r = pos[0] - pos[1]
        n = np.linalg.norm(r)
        free = (1 / n + 2 * A ** 2 / (3 * n ** 3)) * np.eye(3) + (1 / n ** 3 - 2 * A ** 2 / n ** 5) * np.outer(r, r)
        ref = 0.375 * D * (free + faxen_blake_image(pos[0], pos[1], 1e-2 * A))
        np.testing.assert_allclose(w[0:3, 3:6], ref, rtol=2e-5, atol=1e-7 * np.abs(ref).max())


def test_grand_mobility_in_3d_is_symmetric_positive_definite_and_operators_agree():
    """80 grains, random in a 8 d box on the base (RPY + Blake, overlaps allowed): I + W is
    symmetric and positive definite; the matrix-free sum equals the dense W (mirror too)."""
    rng = np.random.default_rng(5)
    pos = rng.uniform([0.0, A, 0.0], [8 * D, 8 * D, 8 * D], (80, 3))
    d = np.full(80, D)
    for wall in ("blake", "mirror"):
        dense = SourceSet(pos, d, 0.0, "v", True, dense=True, wall=wall).matrix
        q = rng.normal(0.0, 0.01, (80, 3))
        free = SourceSet(pos, d, 0.0, "v", True, wall=wall).apply(q)
        np.testing.assert_allclose(free.ravel(), dense @ q.ravel(), rtol=1e-12,
                                   atol=1e-13 * np.abs(free).max())
    a = np.eye(len(dense)) + SourceSet(pos, d, 0.0, "v", True, dense=True, wall="blake").matrix
    np.testing.assert_allclose(a, a.T, rtol=0, atol=1e-12)
    assert np.linalg.eigvalsh(a).min() > 0.01


def test_zones_classify_sources_by_height_in_3d():
    """Table 6 setting i in 3D: a grain 7 d up is a real source and not mirrored, one 12 d up
    both, one 3 d up neither (its neighbour then feels nothing from it)."""
    pos = np.array([[0.0, 7 * D, 0.0], [0.0, 12 * D, 2 * D], [3 * D, 3 * D, -D]])
    src = SourceSet(pos, np.full(3, D), 0.0, "i", True)
    assert list(src.real) == [0, 1] and list(src.mirror) == [1]


# -- the FMM in 3D --------------------------------------------------------------------------------
@pytest.mark.parametrize("precision", [1e-3, 1e-6])
def test_fmm_against_the_direct_sum_in_3d(precision):
    """2000 random spheres (packed to phi ~ 0.1, overlaps included) in a 3D box above the base,
    every one mirrored (zones v), RPY: the FMM's relative error against the direct sum, over
    all receivers and three components, is below the precision asked."""
    rng = np.random.default_rng(6)
    n = 2000
    pos = rng.uniform([0.0, A, 0.0], [14 * D, 40 * D, 14 * D], (n, 3))
    d = rng.uniform(0.8 * D, 1.2 * D, n)
    q = rng.normal(0.0, 0.01, (n, 3))
    fmm = FmmSum(precision, stokeslet_sum)
    got = SourceSet(pos, d, 0.0, "v", True, approximate=fmm).apply(q)
    exact = SourceSet(pos, d, 0.0, "v", True).apply(q)
    assert np.abs(got[:, 2]).max() > 0.1 * np.abs(got).max()        # z really used
    assert np.linalg.norm(got - exact) / np.linalg.norm(exact) < precision
    assert max(fmm.errors) < precision
