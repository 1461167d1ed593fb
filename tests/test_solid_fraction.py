"""Local solid fraction, eq. 3: phi_i = sum_j (pi d_j^2/4) / (10 d_i)^2 over the grains j whose
centres lie strictly inside the 10 d_i x 10 d_i window centred on grain i (itself included).

Expected values are centre counts done by hand on square lattices.  d = 2^-10 m (~0.98 mm)
so lattice coordinates are exact binary numbers and "exactly on the edge" is exact.
"""
import math

import numpy as np
import pytest

from dem import Grains, Material, Simulation
from hybrid.forces import AddedMass, FluidForces, ForceModel, HydrodynamicDrag
from hybrid.forces.solid_fraction import local_solid_fraction

D = 2.0 ** -10
ONE = math.pi / 400.0          # one grain of diameter d in a (10 d)^2 window


def lattice(n, spacing):
    k = np.arange(n) * spacing
    x, y = np.meshgrid(k, k, indexing="ij")
    return np.column_stack([x.ravel(), y.ravel()])


def phi_of(pos, diameter=D):
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    d = np.broadcast_to(np.asarray(diameter, dtype=np.float64), (len(pos),)).copy()
    return local_solid_fraction(pos, d, np.ones(len(pos), np.uint8))


def index_of(pos, x, y):
    return int(np.flatnonzero((pos[:, 0] == x) & (pos[:, 1] == y))[0])


def test_lone_grain():
    """A lone grain counts itself: phi = pi/400."""
    assert phi_of([[0.3, -0.2]])[0] == pytest.approx(ONE, rel=1e-14)


def test_square_lattice_spacing_d_interior_and_corner():
    """Spacing d on a 21 x 21 lattice.  Interior: offsets k d with |k| < 5 -> 9 x 9 = 81 centres
    (the centres at exactly 5 d are outside: strict inequality).  Corner: k = 0..4 -> 5 x 5 = 25.
    Edge middle (x = 0, y = 10 d): 5 x 9 = 45."""
    pos = lattice(21, D)
    phi = phi_of(pos)
    assert phi[index_of(pos, 10 * D, 10 * D)] == pytest.approx(81 * ONE, rel=1e-12)
    assert phi[index_of(pos, 0.0, 0.0)] == pytest.approx(25 * ONE, rel=1e-12)
    assert phi[index_of(pos, 20 * D, 20 * D)] == pytest.approx(25 * ONE, rel=1e-12)
    assert phi[index_of(pos, 0.0, 10 * D)] == pytest.approx(45 * ONE, rel=1e-12)


def test_square_lattice_spacing_one_and_a_half_d():
    """Spacing 1.5 d (no centre on an edge): interior offsets 1.5 k d < 5 d -> |k| <= 3 -> 7 x 7 = 49;
    corner k = 0..3 -> 16."""
    pos = lattice(15, 1.5 * D)
    phi = phi_of(pos)
    assert phi[index_of(pos, 7 * 1.5 * D, 7 * 1.5 * D)] == pytest.approx(49 * ONE, rel=1e-12)
    assert phi[index_of(pos, 0.0, 0.0)] == pytest.approx(16 * ONE, rel=1e-12)


def test_window_edge_is_strict():
    """A neighbour at exactly 5 d (in x, in y, or on the corner) is outside; 1 ulp inside is in."""
    inside = 5 * D * (1.0 - 2.0 ** -40)
    for other, n in [((5 * D, 0.0), 1), ((0.0, -5 * D), 1), ((5 * D, 5 * D), 1),
                     ((inside, 0.0), 2), ((inside, -inside), 2), ((inside, 5 * D), 1)]:
        phi = phi_of([[0.0, 0.0], other])
        assert phi[0] == pytest.approx(n * ONE, rel=1e-12), other


def test_window_scales_with_the_receiving_grain():
    """Grain A (diameter 2d) has a 20 d window; grain B (d) at 7 d is inside A's window but A is
    outside B's 10 d window.  phi_A = (pi (2d)^2/4 + pi d^2/4) / (20 d)^2 = 5 pi / 1600;
    phi_B = pi/400 (itself only)."""
    phi = phi_of([[0.0, 0.0], [7 * D, 0.0]], [2 * D, D])
    assert phi[0] == pytest.approx(5 * math.pi / 1600.0, rel=1e-12)
    assert phi[1] == pytest.approx(ONE, rel=1e-12)


def test_fluid_forces_ignore_fixed_base_grains():
    """Through the force model: fixed (base) grains do not fill windows (the module's stated rule),
    so a grain resting among base grains still has phi = pi/400."""
    mobile = Grains.create([[0.0, 0.5 * D]], 0.5 * D, 2400.0)       # 1.5 d above the top row
    base = Grains.create(lattice(5, D) - [2 * D, 5 * D], 0.5 * D, 2400.0, fixed=np.ones(25))
    g = Grains.concatenate([mobile, base])
    ff = FluidForces(ForceModel(HydrodynamicDrag(), AddedMass("none")), 1030.0, 1.08e-3)
    sim = Simulation(g, Material(3e7, 0.3, 0.5, 0.5), 1e-6, provider=ff)
    assert ff.solid_fraction(sim)[0] == pytest.approx(ONE, rel=1e-12)
    assert ff.state.solid_fraction[0] == pytest.approx(ONE, rel=1e-12)


def plain_python_phi(pos, diameter, counted):
    """Eq. 3 by brute force over all pairs, in index order."""
    phi = []
    for xi, yi, di in zip(pos[:, 0], pos[:, 1], diameter):
        h = 5.0 * di
        area = 0.0
        for xj, yj, dj, cj in zip(pos[:, 0], pos[:, 1], diameter, counted):
            if cj and abs(xj - xi) < h and abs(yj - yi) < h:
                area += 0.25 * np.pi * dj ** 2
        phi.append(area / (10.0 * di) ** 2)
    return np.array(phi)


def test_equals_plain_python_count_on_a_random_cloud():
    """300 grains of one diameter, 20 % uncounted, in a 30 d square: the sums add equal terms,
    so the cell search must give the brute-force result to the last bit, lattice edges included."""
    rng = np.random.default_rng(3)
    pos = np.vstack([rng.uniform(0.0, 30 * D, (280, 2)), lattice(4, 5 * D)])
    d = np.full(len(pos), D)
    counted = (rng.random(len(pos)) < 0.8).astype(np.uint8)
    expected = plain_python_phi(pos, d, counted)
    assert np.array_equal(local_solid_fraction(pos, d, counted), expected)
    assert expected.min() >= 0.0 and expected.max() > 40 * ONE


def test_mixed_diameters_and_far_apart_grains():
    """Diameters d .. 3 d (windows up to 30 d) and two grains 1 km away, each alone: phi = pi/400."""
    rng = np.random.default_rng(4)
    pos = np.vstack([rng.uniform(0.0, 40 * D, (200, 2)), [[1e3, 0.0], [0.0, -1e3]]])
    d = np.concatenate([rng.uniform(D, 3 * D, 200), [D, 2 * D]])
    counted = np.ones(len(pos), np.uint8)
    phi = local_solid_fraction(pos, d, counted)
    assert phi == pytest.approx(plain_python_phi(pos, d, counted), rel=1e-13)
    assert phi[-2:] == pytest.approx([ONE, ONE], rel=1e-14)
