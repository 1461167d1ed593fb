"""Blake's image system for the base ([disturbance] wall = "blake") against closed forms.

Reference numbers: the wall self-mobilities of a sphere at height h (radii) above a no-slip
plane -- Rotne-Prager-Blake (Swan & Brady 2007) 1 - 9/(8h) + 1/(2h^3) - 1/(8h^5) normal and
1 - 9/(16h) + 1/(8h^3) - 1/(16h^5) parallel, the point-force Blake leading terms 9/(8h) and
9/(16h), and the paper's mirror 3/(4h) and 3/(8h) (an image of strength -q at distance 2h);
Blake's (1971) formula written out below in 3D numpy; no slip on the wall; reciprocity and
positive definiteness of the grand mobility.
"""
import numpy as np
import pytest

from hybrid.core.case import CaseError, validate
from hybrid.forces import StokesletDisturbance
from hybrid.forces.disturbance import SourceSet, stokeslet_sum
from hybrid.core.scene import lattice_bed

D = 1.0e-3
A = 0.5 * D
HEIGHTS = [1.0, 1.25, 2.0, 3.5, 10.0]


def blake_3d(x, y, h_src_axis=2):
    """Blake (1971): velocity at x per unit force at y (both (3,), wall z = 0, z up), times
    8 pi mu: G(r) - G(R) + 2h (d_ja d_ak - d_j3 d_3k) d/dR_k [h R_i/R^3 - (d_i3/R + R_i R_3/R^3)],
    r = x - y, R = x - y', y' = (y1, y2, -h), h = y3.  Returns M[i, j]."""
    e3 = np.eye(3)[h_src_axis]
    h = y[2]
    r = x - y
    big_r = x - np.array([y[0], y[1], -h])

    def g(v):
        n = np.linalg.norm(v)
        return np.eye(3) / n + np.outer(v, v) / n ** 3

    n = np.linalg.norm(big_r)
    # dP[i, k] = d/dR_k [h R_i/R^3 - (delta_i3/R + R_i R_3/R^3)]
    dp = (h * (np.eye(3) / n ** 3 - 3 * np.outer(big_r, big_r) / n ** 5)
          + np.outer(e3, big_r) / n ** 3
          - (np.eye(3) * big_r[2] + np.outer(big_r, e3)) / n ** 3
          + 3 * big_r[2] * np.outer(big_r, big_r) / n ** 5)
    sign = np.diag([1.0, 1.0, -1.0])                 # d_ja d_ak - d_j3 d_3k, as [j, k]
    return g(r) - g(big_r) + 2 * h * dp @ sign.T


def in_plane(m3):
    """The 2D block: the plane's x is 3D axis 0, its y (wall normal) 3D axis 2."""
    return m3[np.ix_([0, 2], [0, 2])]


def _free(v):
    n = np.linalg.norm(v)
    return np.eye(3) / n + np.outer(v, v) / n ** 3


def self_mobility(h, kernel, wall, dense=True):
    """1 + W of one grain at h radii above the wall: its mobility relative to 3 pi mu d."""
    src = SourceSet(np.array([[0.3, h * A]]), np.array([D]), 0.0, "v", kernel == "rpy",
                    dense=dense, wall=wall)
    w = src.matrix if dense else np.stack([src.apply(e.reshape(1, 2)).ravel() for e in np.eye(2)], 1)
    return np.eye(2) + w


@pytest.mark.parametrize("dense", [True, False], ids=["dense", "matrix-free"])
@pytest.mark.parametrize("h", HEIGHTS)
def test_self_mobility_rotne_prager_blake(h, dense):
    """RPY kernel + Blake: the Swan-Brady self terms, both operators; no normal-parallel coupling."""
    m = self_mobility(h, "rpy", "blake", dense)
    assert m[1, 1] == pytest.approx(1 - 9 / (8 * h) + 1 / (2 * h ** 3) - 1 / (8 * h ** 5), rel=1e-12)
    assert m[0, 0] == pytest.approx(1 - 9 / (16 * h) + 1 / (8 * h ** 3) - 1 / (16 * h ** 5), rel=1e-12)
    assert m[0, 1] == m[1, 0] == 0.0


@pytest.mark.parametrize("h", HEIGHTS)
def test_self_mobility_point_blake_and_the_papers_mirror(h):
    """Oseen kernel: point Blake 1 - 9/(8h), 1 - 9/(16h); the paper's mirror 1 - 3/(4h), 1 - 3/(8h)
    (the issue's claim: the mirror slows a grain approaching the wall by 3a/(4h), not 9a/(8h)).
    With RPY the mirror is 1 - 3/(4h) + 1/(8h^3) normal and 1 - 3/(8h) - 1/(16h^3) parallel."""
    blake = self_mobility(h, "oseen", "blake")
    assert np.diag(blake) == pytest.approx([1 - 9 / (16 * h), 1 - 9 / (8 * h)], rel=1e-12)
    mirror = self_mobility(h, "oseen", "mirror")
    assert np.diag(mirror) == pytest.approx([1 - 3 / (8 * h), 1 - 3 / (4 * h)], rel=1e-12)
    mirror_rpy = self_mobility(h, "rpy", "mirror")
    assert np.diag(mirror_rpy) == pytest.approx(
        [1 - 3 / (8 * h) - 1 / (16 * h ** 3), 1 - 3 / (4 * h) + 1 / (8 * h ** 3)], rel=1e-12)


def test_a_grain_sees_its_own_image_through_the_solve():
    """The self-consistent solve with Stokes drag: a lone grain moving at v feels
    F = 3 pi mu d (v - u) = 3 pi mu d (I + W)^-1 v, so the force ratio is 1 / self-mobility."""
    h = 2.0
    pos = np.array([[0.0, h * A]])
    for v, axis, expected in (((0.0, -0.01), 1, 1 - 9 / (8 * h) + 1 / (2 * h ** 3) - 1 / (8 * h ** 5)),
                              ((0.01, 0.0), 0, 1 - 9 / (16 * h) + 1 / (8 * h ** 3) - 1 / (16 * h ** 5))):
        for operator in ("dense", "matrix-free"):
            src = StokesletDisturbance(zones="v", wall="blake", operator=operator, tolerance=1e-12)
            vel = np.array([v])
            u = src.fluid_velocity(pos, vel, np.array([D]), np.zeros((1, 2)))
            ratio = (vel - u)[0, axis] / vel[0, axis]
            assert ratio == pytest.approx(1 / expected, rel=1e-9), operator


def test_blake_reference_has_no_slip_in_3d():
    """The test's own Blake formula: all three components vanish on the wall z = 0."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        y = rng.uniform([-1, -1, 0.2], [1, 1, 2])
        x = np.array([*rng.uniform(-3, 3, 2), 0.0])
        scale = np.abs(_free(x - y)).max()
        assert np.abs(blake_3d(x, y)).max() < 1e-13 * scale


def test_no_slip_on_the_wall_in_the_plane():
    """One source and its point Blake image (kernel oseen, min_height 0: the bare field):
    both in-plane velocity components vanish at random points of the wall, for random
    strengths and heights; the paper's mirror leaves a slip (its r r^T part does not cancel
    away from the foot of the grain)."""
    rng = np.random.default_rng(2)
    wall_y = -0.004
    for _ in range(5):
        x, h = rng.uniform(-0.01, 0.01), rng.uniform(0.5 * D, 20 * D)
        q = rng.normal(0.0, 0.05, (1, 2))
        src = np.array([[x, wall_y + h], [x, wall_y - h]])
        recv = np.column_stack([rng.uniform(-0.03, 0.03, 16), np.full(16, wall_y)])
        strength = np.vstack([q, -q])
        d = np.full(2, D)
        blake, mirror, real = np.empty((3, 16, 2))
        stokeslet_sum(recv, src, strength, d, False, blake, 1, wall_y, 0.0)
        stokeslet_sum(recv, src, strength, d, False, mirror)
        stokeslet_sum(recv, src[:1], q, d[:1], False, real)
        scale = np.abs(real).max()
        assert np.abs(blake).max() < 1e-12 * scale
        assert np.abs(mirror).max() > 0.1 * scale


def test_pair_field_matches_blakes_formula():
    """The code's point-Blake sum (source + image, kernel oseen) at random receivers equals
    3d/8 x Blake's formula written out in 3D (the plane z = 0 of it)."""
    rng = np.random.default_rng(3)
    to3 = lambda p: np.array([p[0], 0.0, p[1]])
    for _ in range(6):
        s = rng.uniform([-0.01, 1.5 * A], [0.01, 30 * A])
        recv = rng.uniform([-0.02, 1.5 * A], [0.02, 40 * A], (12, 2))
        q = rng.normal(0.0, 0.05, 2)
        out = np.empty((12, 2))
        stokeslet_sum(recv, np.array([s, [s[0], -s[1]]]), np.array([q, -q]), np.full(2, D),
                      False, out, 1, 0.0)
        ref = np.array([0.375 * D * in_plane(blake_3d(to3(r), to3(s))) @ q for r in recv])
        np.testing.assert_allclose(out, ref, rtol=1e-11, atol=1e-13 * np.abs(ref).max())


def faxen_blake(x, y, a, step):
    """(1 + a^2/6 lap_x)(1 + a^2/6 lap_y) of Blake's image part (Blake - G(r)), in-plane,
    by central differences of blake_3d (3D Laplacians, the out-of-plane direction included)."""
    to3 = lambda p: np.array([p[0], 0.0, p[1]])
    img = lambda xx, yy: blake_3d(xx, yy) - _free(xx - yy)
    x3, y3 = to3(x), to3(y)
    e = np.eye(3) * step

    def lap_y(xx):
        return sum(img(xx, y3 + ek) + img(xx, y3 - ek) - 2 * img(xx, y3) for ek in e) / step ** 2

    def faxen_y(xx):
        return img(xx, y3) + a * a / 6 * lap_y(xx)

    lap_x = sum(faxen_y(x3 + ek) + faxen_y(x3 - ek) - 2 * faxen_y(x3) for ek in e) / step ** 2
    return in_plane(faxen_y(x3) + a * a / 6 * lap_x)


def test_rotne_prager_blake_pair_terms_are_faxen_corrected_blake():
    """RPY kernel + Blake, two grains: W's off-diagonal block equals the free RPY tensor
    (r > d) plus the Faxen-corrected Blake image (central differences of the formula above)."""
    rng = np.random.default_rng(4)
    for _ in range(3):
        pos = np.array([rng.uniform([0, 1.2 * A], [0.1 * D, 6 * A]),
                        rng.uniform([2.5 * D, 1.2 * A], [6 * D, 12 * A])])
        w_blake = SourceSet(pos, np.full(2, D), 0.0, "v", True, dense=True, wall="blake").matrix
        r = pos[0] - pos[1]
        n = np.linalg.norm(r)
        free_rpy = (1 / n + 2 * A ** 2 / (3 * n ** 3)) * np.eye(2) + (1 / n ** 3 - 2 * A ** 2 / n ** 5) * np.outer(r, r)
        got = w_blake[0:2, 2:4]
        ref = 0.375 * D * (free_rpy + faxen_blake(pos[0], pos[1], A, 1e-2 * A))
        np.testing.assert_allclose(got, ref, rtol=2e-5, atol=1e-7 * np.abs(ref).max())


def test_grand_mobility_is_symmetric_and_positive_definite_near_the_wall():
    """A hex-packed bed of 120 touching grains, its lowest row one radius above the wall (and
    a copy sunk to h = 0.24 a, a grain nestled in the bumpy base: heights floored at a):
    I + W with RPY + Blake is symmetric (reciprocity) and its smallest eigenvalue is positive;
    the oseen point-Blake one is not (as the free Oseen kernel at contact)."""
    base = lattice_bed(120, D, 10)
    base = base - [0.0, base[:, 1].min()]
    for lowest in (A, 0.24 * A):
        pos = np.ascontiguousarray(base + [0.0, lowest])
        w = SourceSet(pos, np.full(len(pos), D), 0.0, "v", True, dense=True, wall="blake").matrix
        a = np.eye(len(w)) + w
        np.testing.assert_allclose(a, a.T, rtol=0, atol=1e-12)
        assert np.linalg.eigvalsh(a).min() > 0.01, lowest
    w = SourceSet(np.ascontiguousarray(base + [0.0, A]), np.full(len(base), D), 0.0, "v", False,
                  dense=True, wall="blake").matrix
    assert np.linalg.eigvalsh(np.eye(len(w)) + 0.5 * (w + w.T)).min() < 0.0


def test_wall_option_in_the_case_file():
    """[disturbance] wall: default "mirror"; "blake" reaches the source; a wrong name is named."""
    assert validate({}).disturbance.wall == "mirror"
    case = validate({"disturbance": {"wall": "blake"}, "run": {"model": 4}})
    assert StokesletDisturbance.from_case(case).wall == "blake"
    assert "blake wall" in StokesletDisturbance.from_case(case).describe()
    with pytest.raises(CaseError, match=r"\[disturbance\] wall = 'Blake'.*'mirror', 'blake'"):
        validate({"disturbance": {"wall": "Blake"}})


def test_cli_names_a_wrong_wall(tmp_path):
    """hybrid run with [disturbance] wall = "blaek": exit 2, the key and the choices, no traceback."""
    import subprocess
    import sys
    case = tmp_path / "case.toml"
    case.write_text('[disturbance]\nwall = "blaek"\n')
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "run", str(case), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "[disturbance] wall = 'blaek'" in proc.stderr and "'mirror', 'blake'" in proc.stderr
    assert "Traceback" not in proc.stderr
