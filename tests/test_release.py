"""The state at release and how the bed is let go (docs/release.md), against hand computations.

* Two Hertz spheres at overlap delta store E = 8/15 E_eff sqrt(R_eff) delta^{5/2} and press
  with F = 4/3 E_eff sqrt(R_eff) delta^{3/2} (Johnson 1985, sect. 4.2), in 2D and 3D.
* A bed stored "relaxed" (the lid lifted off, resettled under gravity alone) holds less
  elastic energy and smaller contact forces than the same pour stored "pressed": the lid's
  compression force (0.002 N here, ~160 grain weights) is gone, only the bed's own weight
  (30 grains) loads its contacts.
* A panel withdrawn at v holds each grain until its edge passes the grain's centre, at
  t_i = (x_i - x_edge) / v; then the grain falls freely (no friction, no fluid): it has
  dropped by g (t - t_i)^2 / 2, and a covered grain has not moved.
* A 3D grain beyond the base in z (|x| inside) stops the run, as one beyond it in x does.
* The bed cache key of the old default state ("pressed") is the key of the beds shipped
  before the key existed; the release keys of [scene] do not enter it.
"""
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from dem import Simulation
from dem.elastic import contact_state
from dem.grains import Grains
from dem.material import Material
from dem.walls import Walls
from hybrid.core import case as casefile
from hybrid.core.runner import SceneRun
from hybrid.core.scene import bed_path, make_bed, material, release_walls
from scenes import TINY_POUR

E, NU, D, RHO, G = 3.0e7, 0.3, 1.0e-3, 2400.0, 9.81
GRAIN_WEIGHT = RHO * math.pi / 6.0 * D ** 3 * G
CASES = Path(__file__).resolve().parents[1] / "cases"


@pytest.mark.parametrize("dimension", [2, 3])
def test_stored_energy_of_two_spheres_is_hertz_by_hand(dimension):
    """Two grains of d = 1 mm, 4 um overlap, plus a third 0.1 um clear of them (no contact):
    one contact, E and F from the closed forms with E_eff = E / (2 (1 - nu^2)), R_eff = d / 4."""
    delta = 4e-6
    pos = np.zeros((3, dimension))
    pos[1, 0] = D - delta
    pos[2, 1] = 0.5 * D * math.sqrt(3.0) + D          # far above both
    mat = Material(E, NU, 0.5, 0.5)
    s = contact_state(pos, np.full(3, 0.5 * D), mat, GRAIN_WEIGHT)
    e_eff, r_eff = E / (2.0 * (1.0 - NU ** 2)), 0.25 * D
    assert s["contacts"] == 1
    assert s["elastic_energy"] == pytest.approx(8.0 / 15.0 * e_eff * math.sqrt(r_eff) * delta ** 2.5,
                                                rel=1e-9)
    force = 4.0 / 3.0 * e_eff * math.sqrt(r_eff) * delta ** 1.5
    assert s["max_contact_force"] == pytest.approx(force, rel=1e-9)
    assert s["max_contact_force_weights"] == pytest.approx(force / GRAIN_WEIGHT, rel=1e-9)
    assert s["max_overlap"] == pytest.approx(delta, rel=1e-6)


def _tiny_pour(state: str) -> dict:
    raw = tomllib.loads(TINY_POUR)
    raw["grains"]["count"] = 30
    raw["preparation"] |= {"container_height": 0.03, "release_state": state}
    return casefile.validate(raw)


def test_relaxed_bed_stores_less_than_the_pressed_one():
    """The same pour (seed 1) stored both ways: relaxing removes most of the lid's energy.
    Measured: 2.7e-8 J and 0.0020 N (165 grain weights) pressed, 5.0e-10 J and 2.3e-4 N
    (19 weights) relaxed; the bound, a factor 5, is the physics: the relaxed bed carries at
    most its own weight (30 grains) in a column, the pressed one the lid's 160 weights."""
    states = {}
    for state in ("pressed", "relaxed"):
        case = _tiny_pour(state)
        pos = make_bed(case)
        states[state] = contact_state(pos, np.full(len(pos), 0.5 * D), material(case),
                                      GRAIN_WEIGHT)
    p, r = states["pressed"], states["relaxed"]
    assert p["max_contact_force"] > 0.5 * _tiny_pour("pressed").preparation.compression_force / 2
    assert r["elastic_energy"] < p["elastic_energy"] / 5.0
    assert r["max_contact_force"] < p["max_contact_force"] / 5.0
    assert r["max_contact_force_weights"] < 30.0 + 1.0       # at most the bed's own weight


@pytest.mark.parametrize("dimension", [2, 3])
def test_sliding_panel_holds_each_grain_until_its_edge_passes(dimension):
    """Three grains resting on a panel at y = 0 (centres at x = -2, 0, 2 mm), its edge at
    x = -3 mm moving at 0.5 m/s: uncovered at 2, 6 and 10 ms.  At 8 ms the first has fallen
    g (6 ms)^2 / 2 = 177 um, the second g (2 ms)^2 / 2 = 19.6 um, the third not at all.
    Frictionless, so the panel sliding under a grain does not drag it."""
    speed, edge, x = 0.5, -3e-3, np.array([-2e-3, 0.0, 2e-3])
    r = 0.5 * D
    pos = np.zeros((3, dimension))
    pos[:, 0] = x
    pos[:, 1] = r
    if dimension == 3:
        pos[:, 2] = [1e-3, -1e-3, 0.0]                  # anywhere in z: the edge spans it
    grains = Grains.create(pos, r, RHO)
    down = np.zeros(dimension)
    down[1] = -G
    sim = Simulation(grains, Material(E, NU, 0.5, 0.0), 5e-6, gravity=down,
                     walls=Walls.panel(0.0, edge, speed, dimension))
    rest = r - (GRAIN_WEIGHT / (4.0 / 3.0 * E / (2 * (1 - NU ** 2)) * math.sqrt(r))) ** (2 / 3)
    sim.run(int(round(8e-3 / sim.dt)))
    t = sim.time
    uncovered = (x - edge) / speed
    for i in range(2):
        fall = 0.5 * G * (t - uncovered[i]) ** 2
        assert rest - grains.pos[i, 1] == pytest.approx(fall, rel=0.02)
    assert abs(grains.pos[2, 1] - rest) < 0.05e-6           # held: at its weight's overlap
    assert np.allclose(grains.pos[:, 0], x, atol=1e-12)     # nothing pushed it sideways
    assert sim.wall_motion[0, 0, 0] == pytest.approx(edge + speed * t, rel=1e-9)
    assert list(sim.n_contacts) == [0, 0, 1] and not sim.n_fixed_contacts.any()   # not landed


SCENE3D = """
[grains]
count = 8
youngs_modulus = 3.0e5
[scene]
dimension = 3
release_height = 0.005
base_width = 0.02
[preparation]
method = "lattice"
container_width = 0.002
[run]
model = 1
dt = 5.0e-5
t_end = 0.05
output_interval = 2.0e-3
"""


def test_a_grain_past_the_base_in_z_stops_the_run():
    """A 3D run where one grain is moved to z = 11 mm (|x| < 1 mm) past the 10 mm half-width of
    the base: the next output's health check fails the run, naming the base."""
    case = casefile.validate(tomllib.loads(SCENE3D))
    run = SceneRun(case, make_bed(case), check_stability=False)
    run.sim.grains.pos[0, 2] = 0.011
    run.advance(until_step=run.per_output)
    assert run.status == "failed"
    assert "left the base (|x| or |z| > 0.01 m)" in run.message and "base_width" in run.message


def test_sliding_panel_of_a_scene_starts_a_radius_before_the_bed():
    """[scene] release = "sliding-panel": the run's one wall is the panel at the bed's bottom
    (y = release_height), its edge a radius before the lowest x of the bed, moving at
    panel_speed; the instant release has none.  Grains on the panel have not landed (T1)."""
    raw = tomllib.loads(SCENE3D)
    raw["scene"] |= {"release": "sliding-panel", "panel_speed": 0.8}
    case = casefile.validate(raw)
    run = SceneRun(case, make_bed(case), check_stability=False)
    g = run.sim.grains
    n = case.grains.count
    motion = run.sim.wall_motion[0]
    assert run.sim.walls.count == 1
    assert motion[0, 0] == pytest.approx(g.pos[:n, 0].min() - 0.5 * D, rel=1e-12)
    assert motion[0, 1] == pytest.approx(0.005) and run.sim.walls.point[0, 1] == 0.005
    assert np.min(g.pos[:n, 1] - g.radius[:n]) == pytest.approx(0.005, rel=1e-12)
    assert list(motion[2]) == [0.8, 0.0, 0.0]
    assert release_walls(casefile.validate(tomllib.loads(SCENE3D)), g) is None
    run.advance(until_step=run.per_output)           # resting on the panel is not landing
    assert run.recorder.t1 is None and run.status == "t_end"


def test_cache_key_of_the_old_default_is_the_shipped_beds():
    """The shipped paper bed (cached before release_state existed) keeps its name whether the
    key is left out or given as "pressed"; "relaxed" is another bed; [scene] release does not
    change the bed."""
    case = casefile.load(CASES / "paper.toml")
    shipped = bed_path(case, CASES)
    assert shipped.name == "bed-b3dd7a0dfe79.npz" and shipped.is_file()
    case = case.replace({"preparation": {"release_state": "pressed"}})
    assert bed_path(case, CASES) == shipped
    case = case.replace({"scene": {"release": "sliding-panel"}})
    assert bed_path(case, CASES) == shipped
    case = case.replace({"preparation": {"release_state": "relaxed"}})
    assert bed_path(case, CASES) != shipped
