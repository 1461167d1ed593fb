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
    """300 grains of one diameter, 20 % uncounted, in a 30 d square: the cell search finds
    the brute force's neighbours, lattice edges included.  One grain more or less in a
    window changes that phi by ONE (pi / 400: at least 1 % of it here, with fewer than 100
    grains in a window; 1e10 times the tolerance) and an empty window must stay exactly 0;
    the tolerance leaves the compiled sum its last bits (a kernel built for another CPU, or
    with fused multiply-adds, may round a sum differently from Python)."""
    rng = np.random.default_rng(3)
    pos = np.vstack([rng.uniform(0.0, 30 * D, (280, 2)), lattice(4, 5 * D)])
    d = np.full(len(pos), D)
    counted = (rng.random(len(pos)) < 0.8).astype(np.uint8)
    expected = plain_python_phi(pos, d, counted)
    np.testing.assert_allclose(local_solid_fraction(pos, d, counted), expected, rtol=1e-12,
                               atol=0)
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


# -- the definitions eq. 3 leaves open: self term and window ([force_model] solid_fraction_*) --
from scipy.integrate import quad  # noqa: E402

from hybrid.core.case import CaseError, validate  # noqa: E402
from hybrid.forces.solid_fraction import SolidFraction, disc_fraction_in_window  # noqa: E402
from hybrid.core.scene import fluid_forces, lattice_bed  # noqa: E402

HEX = math.pi / (2.0 * math.sqrt(3.0))      # area fraction of touching discs on a hex lattice


def phi_with(pos, diameter=D, self_term="include", window="box"):
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    d = np.broadcast_to(np.asarray(diameter, dtype=np.float64), (len(pos),)).copy()
    return SolidFraction(self_term, window).of(pos, d, np.ones(len(pos), np.uint8))


def fraction_by_quadrature(dx, dy, h, r):
    """Area of the disc (centre (dx, dy)) inside [-h, h]^2 over its area: the integral over x
    of its chord clipped to the window, by scipy's quad."""
    def chord(x):
        s = math.sqrt(max(r * r - (x - dx) ** 2, 0.0))
        return max(0.0, min(h, dy + s) - max(-h, dy - s))
    lo, hi = max(-h, dx - r), min(h, dx + r)
    if hi <= lo:
        return 0.0
    # the chord's kinks: where the circle crosses y = +-h
    kinks = [dx + sign * math.sqrt(r * r - (edge - dy) ** 2) for edge in (-h, h) for sign in (-1, 1)
             if abs(edge - dy) < r]
    points = [p for p in [dx, *kinks] if lo < p < hi]
    return quad(chord, lo, hi, points=points or None, epsabs=1e-15, epsrel=1e-12,
                limit=200)[0] / (math.pi * r * r)


def hex_patch():
    """A 41 x 41 hex lattice of touching grains and its interior grains (8 d from every edge)."""
    pos = np.ascontiguousarray(lattice_bed(41 * 41, D, 41))
    mid = pos.mean(axis=0)
    return pos, np.all(np.abs(pos - mid) < 8 * D, axis=1)


def test_lone_grain_include_and_exclude():
    """A lone grain: pi/400 when it counts itself (box or smooth), 0 without (voidage one)."""
    for window in ("box", "smooth"):
        assert phi_with([[0.3, -0.2]], window=window)[0] == pytest.approx(ONE, rel=1e-12)
        assert phi_with([[0.3, -0.2]], self_term="exclude", window=window)[0] == 0.0


def test_hex_patch_box_is_jumpy_and_smooth_is_the_area_fraction():
    """Box: rows at k sqrt(3)/2 d, |k| <= 5 (11 rows): 5 rows of 9 centres (offsets m d, |m| < 5)
    and 6 of 10 (offsets (m + 1/2) d) = 105 grains, phi = 105 pi/400 = 0.825 at every interior
    grain (104 without itself); smooth: the true pi/(2 sqrt 3) = 0.907 to < 1 %."""
    pos, inner = hex_patch()
    assert phi_with(pos)[inner] == pytest.approx(np.full(inner.sum(), 105 * ONE), rel=1e-12)
    assert phi_with(pos, self_term="exclude")[inner] == pytest.approx(104 * ONE, rel=1e-12)
    smooth = phi_with(pos, window="smooth")[inner]
    assert np.abs(smooth / HEX - 1.0).max() < 0.01
    assert 105 * ONE / HEX - 1.0 < -0.09        # the box misses 9 %


@pytest.mark.parametrize("point", [(4.8, 1.0), (4.8, 4.6), (5.0, 5.0), (-5.3, 0.2), (0.1, -4.75),
                                   (5.49, -5.2), (0.0, 0.0), (6.0, 0.0)])
def test_disc_fraction_against_quadrature(point):
    """The closed form (segments, four corner areas) against scipy's quad of clipped chords."""
    dx, dy = point
    assert disc_fraction_in_window(dx * D, dy * D, 5 * D, 0.5 * D) == pytest.approx(
        fraction_by_quadrature(dx * D, dy * D, 5 * D, 0.5 * D), rel=1e-9, abs=1e-12)


def test_smooth_phi_is_continuous_as_a_grain_crosses_the_edge():
    """A neighbour moves from 4 d to 6 d in steps of d/100: the box jumps by one grain (pi/400)
    at 5 d; the smooth phi changes by at most the chord's slope (2 step/(pi r) of a grain,
    0.0127 pi/400) a step, is 1.5 grains with the centre on the edge and 1 / 2 grains past it."""
    xs = np.linspace(4.0, 6.0, 201) * D
    box = np.array([phi_with([[0.0, 0.0], [x, 0.3 * D]])[0] for x in xs])
    smooth = np.array([phi_with([[0.0, 0.0], [x, 0.3 * D]], window="smooth")[0] for x in xs])
    assert np.abs(np.diff(box)).max() == pytest.approx(ONE, rel=1e-12)
    assert np.abs(np.diff(smooth)).max() < 0.0128 * ONE
    assert smooth[100] == pytest.approx(1.5 * ONE, rel=1e-12)            # centre on the edge
    assert smooth[[0, 50, 150, 200]] == pytest.approx([2 * ONE, 2 * ONE, ONE, ONE], rel=1e-12)


def smooth_by_quadrature(pos, diameter):
    """Smooth eq. 3 by brute force over all pairs, each weight by quadrature."""
    phi = []
    for xi, yi, di in zip(pos[:, 0], pos[:, 1], diameter):
        area = sum(0.25 * np.pi * dj ** 2 * fraction_by_quadrature(xj - xi, yj - yi, 5 * di, 0.5 * dj)
                   for xj, yj, dj in zip(pos[:, 0], pos[:, 1], diameter))
        phi.append(area / (10.0 * di) ** 2)
    return np.array(phi)


def test_smooth_window_equals_brute_force_with_mixed_diameters():
    """60 grains d .. 3 d in a 25 d square: the cell search reaches every disc that overlaps a
    window (centres up to 5 d_i + r_j away), against a brute-force sum of quadratures."""
    rng = np.random.default_rng(5)
    pos = rng.uniform(0.0, 25 * D, (60, 2))
    d = rng.uniform(D, 3 * D, 60)
    np.testing.assert_allclose(phi_with(pos, d, window="smooth"), smooth_by_quadrature(pos, d),
                               rtol=1e-9)


def test_case_keys_reach_the_force_model():
    """[force_model] solid_fraction_self / _window: defaults eq. 3 as written; set, they reach the
    fluid forces of a run; a wrong value is a CaseError naming the key and its choices."""
    case = validate({})
    assert (case.force_model.solid_fraction_self, case.force_model.solid_fraction_window) \
        == ("include", "box")
    case = validate({"force_model": {"solid_fraction_self": "exclude",
                                     "solid_fraction_window": "smooth"}, "run": {"model": 1}})
    assert fluid_forces(case).solid_fraction_rule == SolidFraction("exclude", "smooth")
    with pytest.raises(CaseError, match=r"\[force_model\] solid_fraction_window = 'gauss'.*'box', 'smooth'"):
        validate({"force_model": {"solid_fraction_window": "gauss"}})


def test_lone_grain_settles_like_an_isolated_sphere_only_without_itself():
    """One grain, model 1 (eqs. 6-9, no added mass), 0.6 s from rest: "exclude" settles at the
    force balance with eps = 1 (an isolated sphere, brentq of eqs. 6-9 written out here);
    "include" (eq. 3 as written, eps = 1 - pi/400) 1.4 % slower, as the issue says."""
    from scipy.optimize import brentq
    rho, rho_f, mu, g = 2400.0, 1030.0, 1.08e-3, 9.81
    d = 1.0e-3
    weight = (rho - rho_f) * math.pi * d ** 3 / 6.0 * g

    def terminal(eps):
        def excess(v):
            re = rho_f * d * v / mu
            beta = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
            cd = 0.63 + 4.8 / math.sqrt(re)
            return 0.5 * cd * rho_f * math.pi * d * d / 4.0 * eps ** (-beta) * v * v - weight
        return brentq(excess, 1e-4, 10.0, xtol=1e-14)

    speeds = {}
    for self_term in ("include", "exclude"):
        grain = Grains.create([[0.0, 0.0]], 0.5 * d, rho)
        ff = FluidForces(ForceModel(HydrodynamicDrag(), AddedMass("none")), rho_f, mu,
                         solid_fraction_rule=SolidFraction(self_term))
        sim = Simulation(grain, Material(1.0e5, 0.3, 0.5, 0.5), 1e-4, gravity=(0.0, -g),
                         skin=0.02, provider=ff)
        sim.run(6000)
        speeds[self_term] = -sim.grains.vel[0, 1]
    assert speeds["exclude"] == pytest.approx(terminal(1.0), rel=1e-4)
    assert speeds["include"] == pytest.approx(terminal(1.0 - ONE), rel=1e-4)
    assert speeds["include"] / speeds["exclude"] - 1.0 == pytest.approx(-0.014, abs=0.001)


def test_cli_names_a_wrong_solid_fraction_option(tmp_path):
    """hybrid run with [force_model] solid_fraction_self = "itself": exit 2, the key and the
    choices, no traceback."""
    import subprocess
    import sys
    case = tmp_path / "case.toml"
    case.write_text('[force_model]\nsolid_fraction_self = "itself"\n')
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "run", str(case), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "[force_model] solid_fraction_self = 'itself'" in proc.stderr
    assert "'include', 'exclude'" in proc.stderr and "Traceback" not in proc.stderr
