"""Wet restitution ([contact] damping = "wet") against Legendre et al. (2005)'s fit.

A grain dropped on the base (a flat wall: the sphere-on-plane geometry of Gondret et al.
2002 and Legendre et al. 2005) with gravity and drag off, so that the impact speed is the
one set: the measured rebound/impact speed equals e_dry exp(-35/St), St = rho_s v d / (9 mu),
within 3 % for St = 20..500 (measured within 0.8 %, the error of ~100-300 steps per contact
and of the e -> alpha table), and there is no rebound (below 1e-4 of the impact speed;
measured 2e-6) below the critical Stokes number.  The dry e of the same pair is first
checked to equal the set e.  The viscosity is only the coefficient of the law (no drag
exists here); 2e-4 Pa s keeps the impact speeds at 4 mm/s to 0.4 m/s for St = 5..500.
"""
import math

import numpy as np
import pytest

from dem import Grains, Material, Simulation, Walls
from dem.normal import DAMPING_TABLE_POINTS, damping_for_restitution, damping_table

E, NU, R, RHO, MU, E_DRY = 3.0e7, 0.3, 5.0e-4, 2400.0, 2.0e-4, 0.5
FLOOR = Walls(np.array([[0.0, 0.0]]), np.array([[0.0, 1.0]]))


def impact_speed(stokes, r_eff=R, m_eff=None):
    """Approach speed (m/s) of impact Stokes number ``stokes`` = m_eff v / (6 pi mu R_eff^2)
    (= rho v d / (9 mu) for a sphere on a plane)."""
    m_eff = RHO * 4.0 / 3.0 * math.pi * R ** 3 if m_eff is None else m_eff
    return stokes * 6.0 * math.pi * MU * r_eff ** 2 / m_eff


def drop(material, v0, on="wall", dt=5e-7):
    """Rebound/impact speed of one grain hitting the base at v0 (no gravity, no fluid):
    on a flat wall, or head-on on a fixed base grain of twice its radius."""
    if on == "wall":
        g = Grains.create([[0.0, R + 1e-7]], R, RHO, vel=[[0.0, -v0]])
        sim = Simulation(g, material, dt, gravity=(0.0, 0.0), walls=FLOOR, coupling_steps=1)
    else:
        g = Grains.concatenate([Grains.create([[0.0, 3 * R + 1e-7]], R, RHO, vel=[[0.0, -v0]]),
                                Grains.create([[0.0, 0.0]], 2 * R, RHO, fixed=[1])])
        sim = Simulation(g, material, dt, gravity=(0.0, 0.0), coupling_steps=1)
    touched = []

    def separated(s):
        touched.append(s.n_contacts[0] > 0)
        return any(touched) and not touched[-1]
    sim.run(100000, observer=separated)
    assert any(touched) and not touched[-1], "the collision did not end inside the window"
    return g.vel[0, 1] / v0


def wet(**kw):
    return Material(E, NU, E_DRY, 0.5, damping="wet", restitution_viscosity=MU, **kw)


def test_dry_restitution_of_the_drop_is_the_set_one():
    """The same pair with the dry law rebounds at e_dry (1 %) whatever the speed."""
    for v0 in (impact_speed(20), impact_speed(500)):
        assert drop(Material(E, NU, E_DRY, 0.5), v0) == pytest.approx(E_DRY, rel=0.01)


@pytest.mark.parametrize("stokes", [20.0, 50.0, 150.0, 500.0])
def test_wet_rebound_follows_legendre(stokes):
    """e / e_dry = exp(-35 / St) (Legendre et al. 2005) on the wall, within 3 %."""
    assert drop(wet(), impact_speed(stokes)) == pytest.approx(
        E_DRY * math.exp(-35.0 / stokes), rel=0.03)


@pytest.mark.parametrize("stokes", [5.0, 9.5])
def test_no_rebound_below_critical_stokes(stokes):
    """Below St_c = 10 the collision is critically damped: nothing comes back."""
    assert abs(drop(wet(), impact_speed(stokes))) < 1e-4


def test_critical_stokes_is_the_threshold():
    """St = 15 rebounds with St_c = 10 (e = e_dry exp(-35/15) = 0.048) and does not with
    St_c = 20."""
    v0 = impact_speed(15.0)
    assert drop(wet(), v0) == pytest.approx(E_DRY * math.exp(-35.0 / 15.0), rel=0.05)
    assert abs(drop(wet(critical_stokes=20.0), v0)) < 1e-4


def test_grain_on_base_grain_uses_the_pair_stokes_number():
    """On a fixed base grain of radius 2R: St = m v / (6 pi mu R_eff^2), R_eff = 2R/3, so an
    impact at the St = 50 of that pair rebounds at e_dry exp(-35/50) (3 %), not at that of
    the wall's St for the same speed (2.25 times smaller)."""
    r_eff = R * 2 * R / (3 * R)
    measured = drop(wet(), impact_speed(50.0, r_eff=r_eff), on="grain")
    assert measured == pytest.approx(E_DRY * math.exp(-35.0 / 50.0), rel=0.03)
    assert measured > 1.2 * E_DRY * math.exp(-35.0 / (50.0 / 2.25))


def test_damping_table_inverts_the_contact_ode():
    """The kernel's e -> alpha table equals the dry law's brentq solution to 1e-3."""
    e = np.linspace(0.0, 1.0, DAMPING_TABLE_POINTS)
    for want in (0.05, 0.1, 0.3, 0.5, 0.8, 0.95):
        assert np.interp(want, e, damping_table()) == pytest.approx(
            damping_for_restitution(want), abs=1e-3)


def test_wet_law_needs_a_viscosity_and_a_known_model():
    with pytest.raises(ValueError, match="restitution_viscosity"):
        Material(E, NU, E_DRY, 0.5, damping="wet")
    with pytest.raises(ValueError, match="did you mean 'wet'"):
        Material(E, NU, E_DRY, 0.5, damping="Wet", restitution_viscosity=MU)
