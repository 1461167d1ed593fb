"""Hertz-Mindlin contacts (eqs. 1-2, Table 1) against classical contact mechanics.

Independent numbers: Hertz's contact time and maximum overlap, the restitution of
the damped Hertz ODE integrated here with solve_ivp, Tsuji's published alpha(e) fit,
energy conservation, the static Hertz overlap and the sliding-to-rolling transition
of a sphere (v_final = 5/7 v0, deceleration mu g).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dem import Grains, Material, Simulation, Walls

E, NU, R, RHO, G = 3.0e7, 0.3, 5.0e-4, 2400.0, 9.81
MASS = RHO * 4.0 / 3.0 * math.pi * R ** 3
E_EFF = E / (2.0 * (1.0 - NU ** 2))           # Table 1, same material on both sides
FLOOR = Walls(np.array([[0.0, 0.0]]), np.array([[0.0, 1.0]]))


def head_on(restitution, v_rel=0.2, dt=2e-7, steps=1200):
    """Two equal grains approaching along x at relative speed v_rel, no gravity, no fluid.

    Returns (contact time from the per-step contact count, post/pre relative speed, max overlap).
    """
    gap = 2e-6
    g = Grains.create([[-R - gap, 0.0], [R + gap, 0.0]], R, RHO,
                      vel=[[0.5 * v_rel, 0.0], [-0.5 * v_rel, 0.0]])
    sim = Simulation(g, Material(E, NU, restitution, 0.0), dt, gravity=(0.0, 0.0),
                     coupling_steps=1)
    rows = []
    sim.run(steps, observer=lambda s: rows.append(
        (s.n_contacts[0], 2 * R - (s.grains.pos[1, 0] - s.grains.pos[0, 0]))))
    rows = np.array(rows)
    assert rows[-1, 0] == 0 and rows[0, 0] == 0, "collision not complete inside the window"
    v_after = g.vel[1, 0] - g.vel[0, 0]
    return rows[:, 0].sum() * dt, v_after / v_rel, rows[:, 1].max()


def test_hertz_contact_time_and_overlap():
    """Elastic head-on collision: t_c = 2.9432 delta_max / v and delta_max from energy balance.

    delta_max = (15 m_eff v^2 / (16 E_eff sqrt(R_eff)))^(2/5), m_eff = m/2, R_eff = R/2.
    t_c ~ 89 us is resolved by 445 steps, so counting steps is good to ~0.3 %; 2 % allowed.
    """
    v = 0.2
    m_eff, r_eff = MASS / 2.0, R / 2.0
    d_max = (15.0 * m_eff * v ** 2 / (16.0 * E_EFF * math.sqrt(r_eff))) ** 0.4
    t_c, e, overlap = head_on(1.0, v)
    assert t_c == pytest.approx(2.9432 * d_max / v, rel=0.02)
    assert overlap == pytest.approx(d_max, rel=0.01)
    assert e == pytest.approx(1.0, abs=1e-4)          # undamped: no loss


def restitution_by_ode(alpha, v=0.2):
    """Integrate m_eff x'' = -k_n x^{3/2} - alpha sqrt(m_eff k_n) x^{1/4} x' (SI units) to separation."""
    m_eff, r_eff = MASS / 2.0, R / 2.0
    kn = 4.0 / 3.0 * math.sqrt(r_eff) * E_EFF
    gamma = alpha * math.sqrt(m_eff * kn)

    def rhs(_t, s):
        x = max(s[0], 0.0)
        return [s[1], (-kn * x ** 1.5 - gamma * x ** 0.25 * s[1]) / m_eff]

    def separated(_t, s):
        return s[0]
    separated.terminal, separated.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 1e-3), [0.0, v], events=separated, method="LSODA",
                    rtol=1e-10, atol=[1e-16, 1e-12], first_step=1e-10, max_step=1e-6)
    assert sol.t_events[0].size == 1
    return -sol.y_events[0][0][1] / v


def tsuji_fit(e):
    """The polynomial fit of Tsuji et al. (1992) alpha(e) as quoted by LAMMPS."""
    return (1.2728 - 4.2783 * e + 11.087 * e ** 2 - 22.348 * e ** 3 + 27.467 * e ** 4
            - 18.022 * e ** 5 + 4.8218 * e ** 6)


@pytest.mark.parametrize("e", [0.3, 0.5, 0.8])
def test_restitution_matches_request_and_ode(e):
    """Measured post/pre relative speed = requested e (1 %), and = the e of the contact ODE
    integrated here for Material.alpha (1 %; measured error ~1e-3 from the 2e-7 s step)."""
    mat = Material(E, NU, e, 0.0)
    _, measured, _ = head_on(e)
    assert measured == pytest.approx(e, rel=0.01)
    assert restitution_by_ode(mat.alpha) == pytest.approx(e, rel=1e-4)
    assert measured == pytest.approx(restitution_by_ode(mat.alpha), rel=0.01)


@pytest.mark.parametrize("e", [0.3, 0.5, 0.8])
def test_restitution_independent_of_impact_speed(e):
    """Tsuji damping (delta^{1/4}) makes e independent of the impact speed (ODE scaling)."""
    _, slow, _ = head_on(e, v_rel=0.05, steps=1500)
    _, fast, _ = head_on(e, v_rel=0.4, steps=1200)
    assert slow == pytest.approx(fast, rel=0.01)


@pytest.mark.parametrize("e", [0.3, 0.5, 0.8])
def test_alpha_against_tsuji_fit(e):
    """Material.alpha against the published Tsuji fit, which is alpha/sqrt(2) in the m_eff convention.

    The fit was made with the particle mass m = 2 m_eff of a pair of equal grains; LAMMPS
    documents (since 2Sep2026, after Marshall 2009) alpha/sqrt(2) = fit(e).  The fit's own
    error is a few per cent (0.6 % at e = 0.8), hence 3 %.
    """
    assert Material(E, NU, e, 0.0).alpha == pytest.approx(math.sqrt(2.0) * tsuji_fit(e), rel=0.03)


def test_energy_conserved_in_elastic_frictionless_box():
    """5 frictionless elastic grains, 4 flat walls, no gravity: KE after ~100+ collisions equals
    the initial KE (measured ~1e-5 with 100+ steps per contact; 1e-3 allowed), read at a moment
    with no active contact so no energy is stored in springs."""
    half = 2.0e-3
    pos = np.array([[-1e-3, -1e-3], [1e-3, -1e-3], [-1e-3, 1e-3], [1e-3, 1e-3], [0.0, 0.0]])
    vel = np.random.default_rng(3).uniform(-0.1, 0.1, (5, 2))
    g = Grains.create(pos, R, RHO, vel=vel)
    box = Walls.box(-half, half, -half)
    walls = Walls(np.vstack([box.point, [[0.0, half]]]), np.vstack([box.normal, [[0.0, -1.0]]]))
    sim = Simulation(g, Material(E, NU, 1.0, 0.0), 1e-6, gravity=(0.0, 0.0), walls=walls,
                     coupling_steps=100)
    ke0 = g.kinetic_energy()
    starts = [0]
    was = [np.zeros(5, bool)]

    def count(s):
        now = s.n_contacts > 0
        starts[0] += int(np.sum(now & ~was[0]))
        was[0] = now
    sim.run(200000, observer=count)
    for _ in range(1000):
        if sim.n_contacts.sum() == 0:
            break
        sim.run(10)
    assert sim.n_contacts.sum() == 0
    assert starts[0] > 50                               # many collisions really happened
    per_grain = np.sum(g.vel ** 2, axis=1) / np.sum(vel ** 2, axis=1)
    assert np.max(np.abs(per_grain - 1.0)) > 0.2        # energy was exchanged between grains
    assert np.all(np.abs(g.pos) < half)                 # nobody escaped
    assert g.kinetic_energy() == pytest.approx(ke0, rel=1e-3)
    assert np.all(g.omega == 0.0)                       # frictionless: no spin


@pytest.mark.parametrize("below", ["wall", "fixed grain"])
def test_static_hertz_overlap(below):
    """A grain at rest under gravity: overlap = (m g / k_n)^(2/3), k_n = 4/3 sqrt(R_eff) E_eff.

    Damping (e = 0.3) settles the ~0.5 ms oscillation within the 0.1 s run; measured 4e-12.
    """
    mat = Material(E, NU, 0.3, 0.5)
    if below == "wall":
        g = Grains.create([[0.0, R]], R, RHO)
        sim = Simulation(g, mat, 5e-6, gravity=(0.0, -G), walls=FLOOR, coupling_steps=100)
        r_eff = R
    else:
        r2 = 1.0e-3
        g = Grains.create([[0.0, R + r2], [0.0, 0.0]], [R, r2], RHO, fixed=[0, 1])
        sim = Simulation(g, mat, 5e-6, gravity=(0.0, -G), coupling_steps=100)
        r_eff = R * r2 / (R + r2)
    sim.run(20000)
    kn = 4.0 / 3.0 * math.sqrt(r_eff) * E_EFF
    expected = (MASS * G / kn) ** (2.0 / 3.0)
    overlap = R - g.pos[0, 1] if below == "wall" else R + 1.0e-3 - (g.pos[0, 1] - g.pos[1, 1])
    assert overlap == pytest.approx(expected, rel=1e-6)
    assert sim.n_fixed_contacts[0] == 1


def test_sliding_sphere_decelerates_then_rolls_at_five_sevenths():
    """A sphere launched sliding (v0, omega = 0) on a floor with friction mu: dv/dt = -mu g while
    slipping, slip ends at t* = 2 v0 / (7 mu g), then it rolls at v = 5/7 v0 with omega = -v/R.

    Both follow from angular momentum about the contact point; the discrete scheme keeps it to
    rounding, so 1e-6 on the final speed and 1e-4 on the slope are generous.
    """
    mu, v0, dt = 0.5, 0.05, 5e-6
    mat = Material(E, NU, 0.3, mu)
    kn = 4.0 / 3.0 * math.sqrt(R) * E_EFF
    g = Grains.create([[0.0, R - (MASS * G / kn) ** (2.0 / 3.0)]], R, RHO, vel=[[v0, 0.0]])
    sim = Simulation(g, mat, dt, gravity=(0.0, -G), walls=FLOOR, coupling_steps=1)
    rows = []
    sim.run(4000, observer=lambda s: rows.append((s.time, s.grains.vel[0, 0], s.grains.omega[0])))
    t, vx, om = np.array(rows).T
    t_star = 2.0 * v0 / (7.0 * mu * G)
    sl = (t > 0.1 * t_star) & (t < 0.8 * t_star)
    assert np.polyfit(t[sl], vx[sl], 1)[0] == pytest.approx(-mu * G, rel=1e-4)
    assert vx[-1] == pytest.approx(5.0 / 7.0 * v0, rel=1e-6)
    assert om[-1] == pytest.approx(-vx[-1] / R, rel=1e-6)
    t_reach = t[np.argmax(vx <= 5.0 / 7.0 * v0 * (1.0 + 1e-3))]
    assert t_reach == pytest.approx(t_star, abs=3 * dt + 1e-3 * v0 / (mu * G))


def test_oblique_frictional_collision_conserves_momenta():
    """Two spinning grains meet off-centre with friction (e = 0.8, mu = 0.5), no gravity.
    Linear momentum is conserved exactly; angular momentum about the origin (orbital + 2/5 m R^2
    omega) up to the couple -delta F_t that the overlap delta puts between the two contact
    points: O(delta_max / R) ~ 1 % (measured 0.6 %), against the ~135 % of L0 that moves between
    spin and orbit (a sign error in the tangential torque would break it by far more).
    Equal grains get equal spin changes (torque -R F_t on both)."""
    g = Grains.create([[-R - 2e-6, 0.4 * R], [R + 2e-6, -0.4 * R]], R, RHO,
                      vel=[[0.1, 0.0], [-0.1, 0.0]])
    g.omega[:] = [300.0, -100.0]

    def ang(gr):
        return float(np.sum(gr.mass * (gr.pos[:, 0] * gr.vel[:, 1] - gr.pos[:, 1] * gr.vel[:, 0]))
                     + np.sum(gr.inertia * gr.omega))
    p0, l0, ke0 = (g.mass[:, None] * g.vel).sum(0), ang(g), g.kinetic_energy()
    sim = Simulation(g, Material(E, NU, 0.8, 0.5), 2e-7, gravity=(0.0, 0.0), coupling_steps=100)
    touched = [False]

    def seen(s):
        touched[0] |= bool(s.n_contacts[0])
    sim.run(4000, observer=seen)
    assert touched[0] and sim.n_contacts.sum() == 0
    np.testing.assert_allclose((g.mass[:, None] * g.vel).sum(0), p0, atol=1e-12 * MASS * 0.1)
    d_omega = g.omega - [300.0, -100.0]
    assert abs(d_omega[0]) > 50                       # friction really acted
    assert d_omega[0] == pytest.approx(d_omega[1], rel=1e-9)
    assert ang(g) == pytest.approx(l0, rel=0.02)
    assert g.kinetic_energy() < ke0


def test_contact_network_normal_force_by_hand():
    """Simulation.contacts (the force chains of the frames): grain 0 pressed into grain 1 by
    delta = 2 um and approaching it at 0.05 m/s, grain 1 resting on a fixed grain 2 (the base:
    m_eff = m_1) by 1 um; grain 3 apart.  F_n = k_n delta^{3/2} - gamma_n delta^{1/4} v_n with
    k_n = 4/3 sqrt(R_eff) E_eff, gamma_n = alpha sqrt(m_eff k_n) (Table 1) computed here, and
    it is the force the engine applies (no gravity, no tangential motion: F_0 = F_n n)."""
    mat = Material(E, NU, 0.5, 0.3)
    d01, d12, v = 2e-6, 1e-6, 0.05
    y1 = 0.0
    pos = [[0.0, y1 + 2 * R - d01], [0.0, y1], [0.0, y1 - 2 * R + d12], [0.01, 0.0]]
    g = Grains.create(pos, R, RHO, fixed=[0, 0, 1, 0], vel=[[0.0, -v], [0.0, 0.0], [0.0, 0.0],
                                                               [0.0, 0.0]])
    sim = Simulation(g, mat, 1e-8, gravity=(0.0, 0.0))
    pairs, fn = sim.contacts()
    assert pairs.tolist() == [[0, 1], [1, 2]]

    def hand(delta, m_eff, r_eff, v_n):
        kn = 4.0 / 3.0 * math.sqrt(r_eff) * E_EFF
        return kn * delta ** 1.5 - mat.alpha * math.sqrt(m_eff * kn) * delta ** 0.25 * v_n

    # n points from j = 1 to i = 0 (+y); v_n = (v_0 - v_1) . n = -v (approaching)
    want = [hand(d01, MASS / 2.0, R / 2.0, -v), hand(d12, MASS, R / 2.0, 0.0)]
    np.testing.assert_allclose(fn, want, rtol=1e-10)   # delta from positions: ~1e-13
    assert fn[0] > hand(d01, MASS / 2.0, R / 2.0, 0.0) > 0      # damping resists the approach
    np.testing.assert_allclose(sim.force[0], [0.0, fn[0]], rtol=1e-12, atol=1e-18)
    before = (sim.grains.pos.copy(), sim.hist.copy(), sim.force.copy())
    sim.contacts()
    for a, b in zip(before, (sim.grains.pos, sim.hist, sim.force)):
        np.testing.assert_array_equal(a, b)                       # reads the state only


def test_snapshot_of_one_entry_history_is_refused():
    """A snapshot whose contact history holds one entry per pair (the tangential one only, as
    before the rolling and wet entries) is refused with a ValueError, not run on garbage."""
    g = Grains.create([[0.0, 0.0], [0.0, 2 * R - 1e-6]], R, RHO)
    sim = Simulation(g, Material(E, NU, 0.5, 0.5), 1e-7, gravity=(0.0, 0.0))
    snap = sim.snapshot()
    sim.restore(snap)                                   # its own snapshot fits
    snap["hist"] = snap["hist"][::3].copy()
    with pytest.raises(ValueError, match="contact history"):
        sim.restore(snap)
