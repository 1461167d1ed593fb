"""The 3D DEM core (issue 10 item 1, ``[scene] dimension = 3``) against classical mechanics.

Independent numbers: Hertz's closed-form contact time, the restitution the law was
calibrated for, the 5/7 v0 rolling of a sliding sphere reached at t* = 2 v0 / (7 mu g), the
-5/7 mu_r g deceleration of a sphere rolling against a constant rolling torque, conservation
of energy and of linear and angular momentum, a brute-force pair list, random-loose packing
of a poured bed, the 2D engine on a motion in the x-y plane, and the case-file message.
Same grains as tests/test_contacts.py: d = 1 mm glass-like spheres, E = 30 MPa.
"""
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dem import Grains, Material, Simulation, Walls
from dem.bed import PourProtocol, prepare_bed
from dem.neighbours import build_pairs

E, NU, R, RHO, G = 3.0e7, 0.3, 5.0e-4, 2400.0, 9.81
MASS = RHO * 4.0 / 3.0 * math.pi * R ** 3
E_EFF = E / (2.0 * (1.0 - NU ** 2))           # Table 1, same material on both sides
KN_WALL = 4.0 / 3.0 * math.sqrt(R) * E_EFF    # a sphere on a plane: R_eff = R
FLOOR = Walls(np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
NO_GRAVITY = (0.0, 0.0, 0.0)


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def head_on(axis, restitution, v_rel=0.2, dt=2e-7, steps=1200):
    """Two equal spheres approaching along the unit ``axis`` at relative speed v_rel, no
    gravity: (contact time from the per-step contact count, post/pre relative speed)."""
    gap = 2e-6
    pos = np.outer([-1.0, 1.0], (R + gap) * axis)
    vel = np.outer([0.5, -0.5], v_rel * axis)
    g = Grains.create(pos, R, RHO, vel=vel)
    sim = Simulation(g, Material(E, NU, restitution, 0.5), dt, gravity=NO_GRAVITY,
                     coupling_steps=1)
    touching = []
    sim.run(steps, observer=lambda s: touching.append(s.n_contacts[0]))
    assert touching[0] == 0 and touching[-1] == 0, "collision not complete inside the window"
    v_after = np.dot(g.vel[1] - g.vel[0], axis)
    assert np.allclose(np.cross(g.vel[1] - g.vel[0], axis), 0.0, atol=1e-12)   # stays head-on
    assert np.all(np.abs(g.omega) < 1e-9 * v_rel / R)          # no spin from it (rounding)
    return sum(touching) * dt, v_after / v_rel


AXES = [unit([1.0, 1.0, 1.0]), unit([0.3, -1.0, 2.0]), np.array([1.0, 0.0, 0.0])]


def test_hertz_head_on_collision_along_oblique_axes():
    """Elastic: t_c = 2.87 (m_eff^2 / (R_eff E_eff^2 v))^(1/5) (Hertz; 445 steps resolve it,
    2 % allowed) and e = 1 (1e-4), the same along (1,1,1)/sqrt 3, an arbitrary axis and x
    (rotation invariance: t_c to a step, e to 1e-9)."""
    v, dt = 0.2, 2e-7
    m_eff, r_eff = MASS / 2.0, R / 2.0
    t_hertz = 2.87 * (m_eff ** 2 / (r_eff * E_EFF ** 2 * v)) ** 0.2
    results = [head_on(axis, 1.0, v, dt) for axis in AXES]
    for t_c, e in results:
        assert t_c == pytest.approx(t_hertz, rel=0.02)
        assert e == pytest.approx(1.0, abs=1e-4)
    for t_c, e in results[1:]:
        assert t_c == pytest.approx(results[0][0], abs=1.01 * dt)
        assert e == pytest.approx(results[0][1], rel=1e-9)


@pytest.mark.parametrize("restitution", [0.3, 0.8])
def test_damped_head_on_collision_gives_the_laws_restitution(restitution):
    """Damped: the post/pre relative speed is the law's restitution (1 %, as in 2D) along
    every axis, the same along all of them to the discrete collision's phase against the
    steps, which the rounding of the start positions shifts (measured 6e-6, 1e-4 allowed; the
    two oblique axes agree to 2e-13)."""
    es = [head_on(axis, restitution)[1] for axis in AXES]
    assert es[0] == pytest.approx(restitution, rel=0.01)
    assert es[1:] == pytest.approx([es[0]] * 2, rel=1e-4)


def on_floor(vel, omega, mat, dt=5e-6):
    """A sphere resting on FLOOR at its static Hertz overlap, moving at ``vel``, spinning at
    ``omega``, under gravity."""
    g = Grains.create([[0.0, R - (MASS * G / KN_WALL) ** (2.0 / 3.0), 0.0]], R, RHO,
                      vel=[vel])
    g.omega[0] = omega
    return g, Simulation(g, mat, dt, gravity=(0.0, -G, 0.0), walls=FLOOR, coupling_steps=1)


def test_sliding_sphere_rolls_at_five_sevenths_of_its_speed():
    """A sphere launched sliding at v0 along (3, 0, 4)/5 on a floor, no spin, friction mu:
    it decelerates at mu g while slipping, slip ends at t* = 2 v0 / (7 mu g), then it rolls
    without slipping at 5/7 v0 (angular momentum about the contact point), omega = n x v / R
    (n = +y), all in the direction of launch.  Same tolerances as the 2D test."""
    mu, v0, dt = 0.5, 0.05, 5e-6
    u = np.array([0.6, 0.0, 0.8])
    g, sim = on_floor(v0 * u, 0.0, Material(E, NU, 0.3, mu), dt)
    rows = []
    sim.run(4000, observer=lambda s: rows.append((s.time, *s.grains.vel[0], *s.grains.omega[0])))
    rows = np.array(rows)
    t, vel, om = rows[:, 0], rows[:, 1:4], rows[:, 4:7]
    speed = vel @ u
    t_star = 2.0 * v0 / (7.0 * mu * G)
    sl = (t > 0.1 * t_star) & (t < 0.8 * t_star)
    assert np.polyfit(t[sl], speed[sl], 1)[0] == pytest.approx(-mu * G, rel=1e-4)
    assert speed[-1] == pytest.approx(5.0 / 7.0 * v0, rel=1e-6)
    np.testing.assert_allclose(vel[-1], speed[-1] * u, atol=1e-9 * v0)      # no sideways drift
    np.testing.assert_allclose(om[-1], np.cross([0.0, 1.0, 0.0], vel[-1]) / R, rtol=1e-6,
                               atol=1e-9 * v0 / R)
    t_reach = t[np.argmax(speed <= 5.0 / 7.0 * v0 * (1.0 + 1e-3))]
    assert t_reach == pytest.approx(t_star, abs=3 * dt + 1e-3 * v0 / (mu * G))


@pytest.mark.parametrize("mu_r", [0.1, 0.2])
def test_rolling_resistance_stops_a_rolling_sphere_at_the_predicted_rate(mu_r):
    """A sphere rolling without slip at v0 along (1, 0, -1)/sqrt 2 (omega = n x v / R) against
    the rolling sds torque at its cap: with the torque mu_r F_n R, F_n = m g, opposing the
    spin and the friction force f at the contact keeping it rolling (v = R |omega|),

        m dv/dt = f,   I d|omega|/dt = R f - mu_r m g R,   dv/dt = R d|omega|/dt,
        => dv/dt (m + I / R^2) = -mu_r m g  =>  a = -mu_r g / (1 + 2/5) = -5/7 mu_r g

    (I = 2/5 m R^2), so it stops after 7 v0 / (5 mu_r g) at s = 7 v0^2 / (10 mu_r g), rolling
    without slip all the way (|f| = 2/7 mu_r m g < mu m g).  Same tolerances as the 2D test:
    the slope 1 %, the distance 2 %."""
    v0 = 0.05
    u = unit([1.0, 0.0, -1.0])
    g, sim = on_floor(v0 * u, np.cross([0.0, 1.0, 0.0], v0 * u) / R,
                      Material(E, NU, 0.5, 0.5, rolling="sds" if mu_r > 0 else "none",
                               rolling_friction=mu_r))
    rows = [(0.0, 0.0, v0, v0 / R)]
    sim.coupling_steps = 100
    sim.run(20000, observer=lambda s: rows.append(
        (s.time, s.grains.pos[0] @ u, s.grains.vel[0] @ u, np.linalg.norm(s.grains.omega[0]))))
    t, x, v, spin = np.array(rows).T
    rolling = (v > 0.2 * v0) & (v < 0.8 * v0)
    assert np.polyfit(t[rolling], v[rolling], 1)[0] == pytest.approx(-5.0 / 7.0 * mu_r * G,
                                                                     rel=0.01)
    assert np.allclose(v[rolling], R * spin[rolling], rtol=1e-3)
    assert x[-1] == pytest.approx(7.0 * v0 ** 2 / (10.0 * mu_r * G), rel=0.02)
    assert abs(v[-1]) < 1e-4 * v0
    assert abs(g.pos[0] @ np.cross(u, [0.0, 1.0, 0.0])) < 1e-9        # on its straight line


@pytest.mark.parametrize("steps, position_tol, spin_tol", [(3000, 1e-12, 1e-12),
                                                          (10000, 1e-5, 1e-3)])
def test_motion_in_the_x_y_plane_is_the_2d_engine(steps, position_tol, spin_tol):
    """Three spheres with z = 0, spins about z, rolling friction, on a fixed sphere and a
    floor: the 3D engine gives the 2D engine's trajectories and spins, and no z motion at
    all; the 2D code is the one tests/test_contacts.py and tests/test_rolling.py check.  The
    two differ by rounding only (the 3D slider's vector projection against the 2D scalar one),
    which the contacts amplify: measured, of the largest excursion in position and of the
    largest spin, 1e-16 and 1e-15 after 3000 steps (the first contacts made) and about 1e8
    times that after 10^4, the amplification of the contact sequence whatever the rounding's
    seed (2e-8 / 1e-6 before issue 19's reciprocals, 1.6e-7 / 1.1e-5 after: the seed 8x
    larger).  So the engine is checked at rounding level after 3000 steps, and after 10^4
    steps against an error of order 1 (a wrong sign or factor), far above the amplified
    rounding."""
    pos2 = np.array([[0.0, 1.5 * R], [2.05 * R, 1.6 * R], [0.8 * R, 3.4 * R], [4 * R, -0.5 * R]])
    vel2 = np.array([[0.05, 0.0], [-0.08, 0.02], [0.01, -0.1], [0.0, 0.0]])
    spin = np.array([30.0, -80.0, 10.0, 0.0])
    mat = Material(E, NU, 0.5, 0.4, rolling="sds", rolling_friction=0.1)
    out = []
    for dim in (2, 3):
        pos = np.column_stack([pos2, np.zeros(4)])[:, :dim]
        vel = np.column_stack([vel2, np.zeros(4)])[:, :dim]
        g = Grains.create(pos, R, RHO, vel=vel, fixed=[0, 0, 0, 1])
        if dim == 2:
            g.omega[:] = spin
        else:
            g.omega[:, 2] = spin
        floor = Walls(FLOOR.point[:, :dim], FLOOR.normal[:, :dim])
        sim = Simulation(g, mat, 2e-6, gravity=(0.0, -G, 0.0)[:dim], walls=floor,
                         coupling_steps=50)
        sim.run(steps)
        out.append(g)
    g2, g3 = out
    scale = np.max(np.abs(g2.pos[:3] - pos2[:3]))
    assert scale > 0.1 * R                                     # they really moved
    assert np.max(np.abs(g2.omega[:3] - spin[:3])) > 1.0       # contacts turned the spins
    np.testing.assert_allclose(g3.pos[:, :2], g2.pos, atol=position_tol * scale, rtol=0)
    np.testing.assert_allclose(g3.omega[:, 2], g2.omega, rtol=0,
                               atol=spin_tol * np.abs(spin).max())
    assert np.all(g3.pos[:, 2] == 0.0) and np.all(g3.omega[:, :2] == 0.0)


@pytest.mark.parametrize("mu_r", [0.0, 0.05])
def test_oblique_frictional_collision_conserves_momenta_in_3d(mu_r):
    """Two spinning spheres (spins about three axes) meet off-centre in 3D with friction
    (and rolling resistance), no gravity, no walls: linear momentum exact (rounding), angular
    momentum about the origin (orbital m r x v + I omega) to the couple of the overlap
    between the two contact points, O(delta_max / R) ~ 1 % (2 % allowed, as in 2D), while
    the spins change by far more than that (a wrong sign in a torque breaks it).  Without
    rolling resistance equal grains get equal spin changes (torque -R n x F_t on both)."""
    g = Grains.create([[-R - 2e-6, 0.4 * R, 0.2 * R], [R + 2e-6, -0.4 * R, -0.1 * R]], R, RHO,
                      vel=[[0.1, 0.0, 0.02], [-0.1, 0.01, 0.0]])
    omega0 = np.array([[300.0, -50.0, 120.0], [-100.0, 200.0, 40.0]])
    g.omega[:] = omega0

    def ang(gr):
        return (np.sum(gr.mass[:, None] * np.cross(gr.pos, gr.vel), axis=0)
                + np.sum(gr.inertia[:, None] * gr.omega, axis=0))
    p0, l0, ke0 = (g.mass[:, None] * g.vel).sum(0), ang(g), g.kinetic_energy()
    sim = Simulation(g, Material(E, NU, 0.8, 0.5, rolling="sds" if mu_r > 0 else "none",
                                 rolling_friction=mu_r), 2e-7,
                     gravity=NO_GRAVITY, coupling_steps=100)
    touched = [False]
    sim.run(4000, observer=lambda s: touched.__setitem__(0, touched[0] or bool(s.n_contacts[0])))
    assert touched[0] and sim.n_contacts.sum() == 0
    np.testing.assert_allclose((g.mass[:, None] * g.vel).sum(0), p0, atol=1e-12 * MASS * 0.1)
    d_omega = g.omega - omega0
    assert np.linalg.norm(d_omega[0]) > 50                   # friction really acted
    if mu_r == 0:
        np.testing.assert_allclose(d_omega[0], d_omega[1], rtol=1e-9, atol=1e-9)
    assert np.linalg.norm(ang(g) - l0) < 0.02 * np.linalg.norm(l0)
    assert g.kinetic_energy() < ke0


def test_elastic_gas_in_a_closed_box_conserves_energy():
    """Seven frictionless elastic spheres in a closed cube (six walls), no gravity: kinetic
    energy after many collisions equals the initial one (the integrator's error, measured
    ~1e-5; 1e-3 allowed, as in 2D), read when no contact stores energy; nobody escapes."""
    half = 2.0e-3
    pos = np.array([[-1, -1, -1], [1, -1, 1], [-1, 1, 1], [1, 1, -1], [0, 0, 0], [1, 0, 0],
                    [-1, 0, 1]], dtype=float) * 1.0e-3
    vel = np.random.default_rng(3).uniform(-0.1, 0.1, (7, 3))
    g = Grains.create(pos, R, RHO, vel=vel)
    eye = np.eye(3)
    walls = Walls(np.vstack([-half * eye, half * eye]), np.vstack([eye, -eye]))
    sim = Simulation(g, Material(E, NU, 1.0, 0.0), 1e-6, gravity=NO_GRAVITY, walls=walls,
                     coupling_steps=100)
    ke0 = g.kinetic_energy()
    starts, was = [0], [np.zeros(7, bool)]

    def count(s):
        now = s.n_contacts > 0
        starts[0] += int(np.sum(now & ~was[0]))
        was[0] = now
    sim.run(100000, observer=count)
    for _ in range(1000):
        if sim.n_contacts.sum() == 0:
            break
        sim.run(10)
    assert sim.n_contacts.sum() == 0
    assert starts[0] > 30                                # many collisions really happened
    assert np.all(np.abs(g.pos) < half)
    assert g.kinetic_energy() == pytest.approx(ke0, rel=1e-3)
    assert np.all(g.omega == 0.0)


def test_momentum_exact_without_walls():
    """A cluster of 12 spheres thrown together, friction and damping on, no walls, no gravity:
    total momentum is conserved to rounding (every contact force acts on both grains)."""
    rng = np.random.default_rng(7)
    pos = rng.uniform(-1.5e-3, 1.5e-3, (12, 3))
    pos = pos[np.min(np.linalg.norm(pos[:, None] - pos[None], axis=2) + 9 * np.eye(12), 1)
              > 2 * R][:8]
    vel = -pos * 50.0 + rng.normal(0, 0.01, pos.shape)          # towards the centre
    g = Grains.create(pos, R, RHO, vel=vel)
    g.omega[:] = rng.normal(0.0, 100.0, (len(pos), 3))
    p0 = (g.mass[:, None] * g.vel).sum(0)
    sim = Simulation(g, Material(E, NU, 0.5, 0.5, rolling="sds", rolling_friction=0.1), 1e-6,
                     gravity=NO_GRAVITY, coupling_steps=100)
    contacts = [0]
    sim.run(20000, observer=lambda s: contacts.__setitem__(0, contacts[0] + s.n_contacts.sum()))
    assert contacts[0] > 0
    scale = np.sum(g.mass[:, None] * np.abs(vel))
    np.testing.assert_allclose((g.mass[:, None] * g.vel).sum(0), p0, atol=1e-12 * scale)


def brute_force_pairs(pos, radius, fixed, skin):
    """The O(N^2) pair list: (i, j), i < j, not both fixed, closer than r_i + r_j + skin, in
    key order i N + j."""
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    close = dist < radius[:, None] + radius[None] + skin
    both_fixed = (fixed[:, None] != 0) & (fixed[None] != 0)
    return np.nonzero(np.triu(close & ~both_fixed, k=1))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_pair_list_equals_brute_force(seed):
    """build_pairs on random 3D points of two sizes, a third of them fixed and one flung far
    away, equals the O(N^2) list of pairs (i < j, not both fixed) closer than r_i + r_j + skin,
    in key order i N + j."""
    rng = np.random.default_rng(seed)
    n = 300
    pos = rng.uniform(0.0, 8e-3, (n, 3))
    pos[0] = [1.0, -2.0, 0.5]
    radius = np.where(rng.random(n) < 0.5, R, 0.6 * R)
    fixed = (rng.random(n) < 0.33).astype(np.uint8)
    skin = 0.6 * R
    pair_i, pair_j, keys = build_pairs(pos, radius, fixed, skin)
    i, j = brute_force_pairs(pos, radius, fixed, skin)
    assert len(i) > 100
    np.testing.assert_array_equal(pair_i, i)
    np.testing.assert_array_equal(pair_j, j)
    np.testing.assert_array_equal(keys, i * n + j)


@pytest.mark.parametrize("dim", [2, 3])
def test_pair_list_with_a_wide_fixed_base_equals_brute_force(dim):
    """A cluster of mobile grains over a fixed base patch 30 times wider (the fixed grains
    far from every mobile one are left out of the search, dem.neighbours._within_reach):
    the pairs equal the O(N^2) list, among them fixed grains just inside the reach of the
    cluster's edge; with no mobile grain there is no pair."""
    rng = np.random.default_rng(7)
    base = rng.uniform(-0.05, 0.05, (1500, dim))
    base[:, 1] = rng.uniform(-R, R, 1500)
    cluster = rng.uniform(-1.5e-3, 1.5e-3, (120, dim))
    cluster[:, 1] += 2 * R
    pos = np.concatenate([cluster, base])
    radius = np.concatenate([np.full(len(cluster), 0.6 * R), np.full(len(base), R)])
    fixed = np.concatenate([np.zeros(len(cluster), np.uint8), np.ones(len(base), np.uint8)])
    skin = 0.6 * R
    pair_i, pair_j, keys = build_pairs(pos, radius, fixed, skin)
    i, j = brute_force_pairs(pos, radius, fixed, skin)
    assert np.sum(j >= len(cluster)) > 5            # mobile-fixed pairs are among them
    np.testing.assert_array_equal(pair_i, i)
    np.testing.assert_array_equal(pair_j, j)
    np.testing.assert_array_equal(keys, i * len(pos) + j)
    none = build_pairs(base.copy(), radius[len(cluster):].copy(), fixed[len(cluster):].copy(), skin)
    assert all(len(a) == 0 for a in none)


def volume_fraction(centres, radius, box_lo, box_hi, points=40):
    """Solid volume fraction in the box: the share of a regular grid of points^3 sample points
    lying inside a sphere."""
    axes = [np.linspace(lo, hi, points) for lo, hi in zip(box_lo, box_hi)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    dist, _ = cKDTree(centres).query(grid)
    return float(np.mean(dist < radius))


def test_a_3d_pour_settles_into_a_random_packing():
    """The pour-and-compress protocol (dem.bed) with 260 spheres in a 6 d square container:
    at rest (every sphere slower than settle_speed), inside the container, overlaps below
    1 % of d, and in a central box (1 d from the side walls, 1 d above the floor, 1.5 d below
    the top) a solid volume fraction between random loose and random close packing,
    0.55-0.64."""
    d = 2 * R
    protocol = PourProtocol(container_width=6 * d, container_height=20 * d, wall_grain_count=3,
                            compression_force=0.01)
    bed = prepare_bed(260, d, RHO, Material(E, NU, 0.5, 0.5), 5e-6, G, protocol, 1,
                      dimension=3)
    pos = bed.pos
    assert pos.shape == (260, 3)
    assert np.all(np.abs(pos[:, [0, 2]]) < 3 * d) and np.all(pos[:, 1] > 0)
    pairs = cKDTree(pos).query_pairs(2 * R, output_type="ndarray")
    overlap = 2 * R - np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    assert overlap.max() < 0.01 * d
    top = np.sort(pos[:, 1])[-20]
    phi = volume_fraction(pos, R, (-2 * d, d, -2 * d), (2 * d, top - 1.5 * d, 2 * d))
    assert top - 2.5 * d > 3 * d                               # the box holds a few layers
    assert 0.55 <= phi <= 0.64, phi


def test_the_case_checks_the_dimension(tmp_path):
    """[scene] dimension = 4 in a case file: exit 2 and a message naming the field, its range
    and the default, no traceback (a real hybrid run)."""
    case = tmp_path / "case.toml"
    case.write_text("[scene]\ndimension = 4\n")
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "run", str(case), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "[scene] dimension = 4 is out of range: it must be 2 or 3" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_3d_release_scene_lands_on_its_square_base():
    """[scene] dimension = 3 with a lattice bed: the base is a square patch of
    (ceil(base_width / d_b) + 1)^2 fixed grains on a square lattice of pitch d_b, tops at y = 0,
    centred on x = z = 0; the bed (fcc layers, touching: nearest centres d apart) starts with
    its lowest bottom release_height above y = 0 on the release axis, and dropped (DEM only,
    no fluid) it comes to rest on the base: every grain in contact, none off the base, none
    lower than a grain nested in a hole of the base, whose centre is at
    -d_b/2 + sqrt((d + d_b)^2 / 4 - d_b^2 / 2) (touching four base grains; -0.5 mm here), to
    the Hertz overlap (1 % of d)."""
    from hybrid.core import case as case_file
    from hybrid.core.scene import base_grains, gravity_vector, make_bed, material, release
    case = case_file.validate({
        "grains": {"count": 32}, "scene": {"dimension": 3, "release_height": 0.003,
                                           "base_width": 0.03},
        "preparation": {"method": "lattice", "container_width": 0.004}})
    d, db = case.grains.diameter, case.scene.base_grain_diameter
    base = base_grains(case)
    assert base.count == 16 ** 2 and np.all(base.fixed == 1)
    np.testing.assert_allclose(base.pos[:, 1] + base.radius, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.unique(np.round(base.pos[:, 0] / db, 9)), np.arange(16) - 7.5)
    np.testing.assert_allclose(base.pos[:, [0, 2]].mean(axis=0), 0.0, atol=1e-15)
    bed = make_bed(case)
    assert bed.shape == (32, 3)
    near = cKDTree(bed).query(bed, k=2)[0][:, 1]
    np.testing.assert_allclose(near, d, rtol=1e-12)                   # touching
    grains = release(case, bed)
    mobile = grains.fixed == 0
    low = grains.pos[mobile, 1] - grains.radius[mobile]
    assert low.min() == pytest.approx(case.scene.release_height, rel=1e-12)
    np.testing.assert_allclose(grains.pos[mobile][:, [0, 2]].mean(axis=0), 0.0, atol=0.3 * d)
    sim = Simulation(grains, material(case), 5e-6, gravity=gravity_vector(case),
                     coupling_steps=200)
    sim.run(40000)                                                    # 0.2 s: fall ~27 ms
    nested = -0.5 * db + math.sqrt((d + db) ** 2 / 4 - db ** 2 / 2)
    assert np.all(grains.pos[mobile, 1] > nested - 0.01 * d)
    assert np.all(np.abs(grains.pos[mobile][:, [0, 2]]) < 0.015)
    assert np.all(sim.n_contacts[mobile] > 0)
    assert np.all(grains.pos[mobile, 1] < 0.5 * case.scene.release_height)
