"""Rolling resistance ([contact] rolling = "sds", LAMMPS ``rolling sds``) on a grain rolling
to rest on a flat wall, and the options through a real ``hybrid run``.

Closed form, slider regime: a sphere (I = 2/5 m R^2, dem.grains) rolls without slipping,
v = -R omega, on a plane with normal force F_n = m g.  The rolling torque mu_r F_n R (R_eff
= R on a wall) opposes the spin, the friction force f at the contact keeps it rolling:

    m dv/dt = f,    I d(omega)/dt = R f + mu_r m g R,    dv/dt = -R d(omega)/dt
    => f = -mu_r m g R^2 / (I + m R^2),   dv/dt = -mu_r g / (1 + I / (m R^2)) = -5/7 mu_r g

so it stops after t = 7 v0 / (5 mu_r g) at s = v0^2 / (2 a) = 7 v0^2 / (10 mu_r g), as long
as |f| = 2/7 ... here mu_r m g / 1.4 stays below the Coulomb limit mu m g (mu_r < 1.4 mu).
With mu_r = 0 nothing dissipates: it rolls on at v0 (pure rolling, no tangential slip).
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from dem import Grains, Material, Simulation, Walls

E, NU, R, RHO, G, MU = 3.0e7, 0.3, 5.0e-4, 2400.0, 9.81, 0.5
MASS = RHO * 4.0 / 3.0 * math.pi * R ** 3
FLOOR = Walls(np.array([[0.0, 0.0]]), np.array([[0.0, 1.0]]))
#: static Hertz overlap on the wall, (m g / k_n)^(2/3), so that the grain starts at rest vertically
OVERLAP = (MASS * G / (4.0 / 3.0 * math.sqrt(R) * E / (2.0 * (1.0 - NU ** 2)))) ** (2.0 / 3.0)


def roll(mu_r, v0=0.05, t_end=0.1, dt=5e-6):
    """Time series (t, x, v_x, omega) of a grain set rolling at v0, omega0 = -v0/R."""
    g = Grains.create([[0.0, R - OVERLAP]], R, RHO, vel=[[v0, 0.0]])
    g.omega[0] = -v0 / R
    sim = Simulation(g, Material(E, NU, 0.5, MU, rolling="sds" if mu_r > 0 else "none",
                                 rolling_friction=mu_r), dt, walls=FLOOR,
                     coupling_steps=100)
    rows = [(0.0, 0.0, v0, -v0 / R)]
    sim.run(int(round(t_end / dt)), observer=lambda s: rows.append(
        (s.time, s.grains.pos[0, 0], s.grains.vel[0, 0], s.grains.omega[0])))
    return np.array(rows)


@pytest.mark.parametrize("mu_r", [0.1, 0.2])
def test_rolls_to_rest_at_the_predicted_rate_and_distance(mu_r):
    """dv/dt = -5/7 mu_r g while rolling (1 %; measured 1e-12) and it stops at
    7 v0^2 / (10 mu_r g) (2 %; measured 2e-5), rolling without slip all the way."""
    v0 = 0.05
    rows = roll(mu_r, v0)
    t, x, v, omega = rows.T
    rolling = (v > 0.2 * v0) & (v < 0.8 * v0)
    assert np.polyfit(t[rolling], v[rolling], 1)[0] == pytest.approx(-5.0 / 7.0 * mu_r * G,
                                                                     rel=0.01)
    assert np.allclose(v[rolling], -R * omega[rolling], rtol=1e-3)
    assert x[-1] == pytest.approx(7.0 * v0 ** 2 / (10.0 * mu_r * G), rel=0.02)
    assert abs(v[-1]) < 1e-4 * v0                                    # at rest


def test_without_rolling_friction_it_rolls_on():
    """mu_r = 0: v and omega stay v0 and -v0/R (1e-9), x = v0 t, over 0.1 s."""
    v0 = 0.05
    t, x, v, omega = roll(0.0, v0).T
    assert np.allclose(v, v0, rtol=1e-9) and np.allclose(omega, -v0 / R, rtol=1e-9)
    assert x[-1] == pytest.approx(v0 * t[-1], rel=1e-6)


CASE = """
[grains]
count = 12
youngs_modulus = 3.0e5
[contact]
{extra}
[scene]
release_height = 0.005
base_width = 0.02
[preparation]
method = "lattice"
container_width = 0.004
[run]
model = 1
dt = 5.0e-5
t_end = 0.02
output_interval = 4.0e-3
"""


def hybrid_run(tmp_path, extra):
    case = tmp_path / "case.toml"
    case.write_text(CASE.format(extra=extra))
    return subprocess.run([sys.executable, "-m", "hybrid.cli", "run", str(case), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=300)


def test_hybrid_run_records_the_contact_options(tmp_path):
    """A real run with both options finishes (exit 0) and case.json holds them."""
    proc = hybrid_run(tmp_path, 'damping = "wet"\nrolling = "sds"\nrolling_friction = 0.3\n'
                                'critical_stokes = 5.0')
    assert proc.returncode == 0, proc.stderr
    contact = json.loads((tmp_path / "out" / "case.json").read_text())["contact"]
    assert (contact["damping"], contact["rolling"], contact["rolling_friction"],
            contact["critical_stokes"]) == ("wet", "sds", 0.3, 5.0)


@pytest.mark.parametrize("extra, says", [
    ('damping = "Wet"', "[contact] damping"),
    ('rolling = "SDS"', "[contact] rolling"),
    ("rolling_friction = -0.1", "[contact] rolling_friction"),
])
def test_hybrid_run_refuses_bad_contact_options(tmp_path, extra, says):
    """A wrong value is a user error: exit 2, the message names the key, no traceback."""
    proc = hybrid_run(tmp_path, extra)
    assert proc.returncode == 2
    assert says in proc.stderr and "Traceback" not in proc.stderr
