"""Bugs an audit planted, one at a time, that the suite once let pass (issue 8, item 9).

Each test here asserts an independent number or an observable behaviour that the planted bug
changes (docs/testing.md lists every planted bug and the test that now catches it):

* the reported drag points up on a settling grain and balances its buoyant weight
  (m - m_f) g, in final_state.npz, the frames and the VTK files (bug: drag's sign flipped);
* summary.json's T2-T1 and the printed table equal the reported T2 minus T1 (bug: T2 + T1);
* a grain outside the base stops the run with exit 3, "left the base", the last good state
  and no final state (bug: the base check switched off);
* a grain flung upwards at 30 m/s stops the run as an energy blow-up (bug: the check off);
* the solid fraction a grain sees, through the force model's update path, is eq. 3 of the
  current positions after its neighbours move (bug: phi never refreshed).
"""
import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from dem import Grains, Material, Simulation
from hybrid.core import case as casefile
from hybrid.cli import EXIT_RUN_FAILED, main
from hybrid.forces import AddedMass, FluidForces, ForceModel, HydrodynamicDrag
from hybrid.core.runner import SceneRun, continue_run
from hybrid.core.scene import make_bed
from scenes import LATTICE_40, SOFT_RUN

RHO, D, RHO_F, G = 2400.0, 1.0e-3, 1030.0, 9.81
#: buoyant weight (m - m_f) g of one grain (N): what the drag balances at terminal velocity
WEIGHT = (RHO - RHO_F) * math.pi / 6.0 * D ** 3 * G

#: one grain settling alone, model 1 (hydrodynamic drag, no added mass): the quadratic-drag
#: transient has the time scale v_t / g' ~ 20 ms, so at 0.2 s it is gone (tanh(10) ~ 1 - 4e-9)
SINGLE = """
[grains]
count = 1
youngs_modulus = 3.0e5
[scene]
release_height = 0.05
base_width = 0.02
[run]
model = 1
dt = 5.0e-5
t_end = 0.2
frame_interval = 0.05
"""

#: the fault corpus's 40-grain lattice (tests/test_faults.py), falling 1 cm with model 1:
#: it settles (T2 ~ 0.47 s) in ~0.3 s of wall time
LATTICE = LATTICE_40 + SOFT_RUN


def write_case(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_reported_drag_points_up_and_balances_the_weight(tmp_path, capsys):
    """At terminal velocity the drag on the falling grain is +(m - m_f) g along y (it points
    up, against the motion) and zero along x: in final_state.npz, in the last frame and in
    the last VTK file ParaView opens (through the .pvd, read back with pyvista)."""
    import pyvista as pv
    out = tmp_path / "run"
    assert main(["run", str(write_case(tmp_path, SINGLE)), "--quiet", "--vtk",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    with np.load(out / "final_state.npz") as z:
        vel, drag = z["vel"][0], z["drag"][0]
    assert vel[1] < -0.05                                   # it falls ...
    assert drag[1] == pytest.approx(WEIGHT, rel=1e-4)      # ... and the drag holds it up
    assert abs(drag[0]) < 1e-6 * WEIGHT
    last = sorted((out / "frames").glob("grains_*.npz"))[-1]
    with np.load(last) as z:
        assert z["time"] == pytest.approx(0.2)
        assert z["drag"][0, 1] == pytest.approx(WEIGHT, rel=1e-4)
    pvd = ET.parse(out / "vtk" / "grains.pvd").getroot()
    newest = max(pvd.iter("DataSet"), key=lambda e: float(e.get("timestep")))
    mesh = pv.read(out / "vtk" / newest.get("file"))
    assert mesh.point_data["drag"][0, 1] == pytest.approx(WEIGHT, rel=1e-4)
    assert abs(mesh.point_data["drag"][0, 0]) < 1e-6 * WEIGHT


def test_t2_minus_t1_is_the_difference_of_the_reported_times(tmp_path, capsys):
    """A settled run: summary.json's "T2-T1" equals its T2 - T1 and the printed summary's
    row shows that number (the times themselves: first base contact, then settling)."""
    out = tmp_path / "run"
    path = write_case(tmp_path, LATTICE.format(base_width=0.04, model=1, t_end=3.0))
    assert main(["run", str(path), "--quiet", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "settled"
    assert 0 < s["T1"] < s["T2"] < s["simulated_time"]
    assert s["T2-T1"] == pytest.approx(s["T2"] - s["T1"], rel=1e-12)
    row = next(line for line in printed.splitlines() if line.startswith("T2 - T1 (s)"))
    assert row.split()[4] == f"{s['T2'] - s['T1']:.3g}"


def test_grain_outside_the_base_fails_the_run(tmp_path):
    """A 5 mm wide lattice over a 2 mm base: grains are released beyond |x| = 1 mm, outside
    the base.  A real `hybrid run` exits 3 naming the cause and the fix, writes the failed
    status and the last good state, and no final state."""
    out = tmp_path / "run"
    path = write_case(tmp_path, LATTICE.format(base_width=0.002, model=1, t_end=0.5))
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "run", str(path), "--quiet",
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    said = proc.stdout + proc.stderr
    assert proc.returncode == EXIT_RUN_FAILED, said
    assert "left the base" in said and "base_width" in said and "Traceback" not in said
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and "left the base" in s["message"]
    assert (out / "last_good_state.npz").is_file() and not (out / "final_state.npz").exists()


def flung_lattice(out, speed):
    """A 40-grain lattice released 1 cm above the base with model 5 (Stokes drag), its top
    grain flung upwards at ``speed`` (m/s; nothing above it to hit), run into ``out``:
    (the summary, the bed's height (m) of grain centres)."""
    case = casefile.validate({"grains": {"count": 40, "youngs_modulus": 3e5},
                              "scene": {"release_height": 0.01, "base_width": 0.04},
                              "preparation": {"method": "lattice", "container_width": 0.005},
                              "run": {"model": 5, "dt": 5e-5, "t_end": 0.1,
                                      "output_interval": 4e-3}})
    run = SceneRun(case, make_bed(case))
    g = run.sim.grains
    height = float(np.ptp(g.pos[:run.n, 1]))
    g.vel[int(np.argmax(g.pos[:run.n, 1]))] = (0.0, speed)
    return continue_run(run, out, show_progress=False).summary, height


def test_energy_blow_up_fails_the_run(tmp_path):
    """The top grain of the lattice flung upwards at 30 m/s with Stokes drag (model 5: it keeps
    ~97 % of its speed over an output interval, tau = m/(3 pi mu d) = 0.12 s): its kinetic
    energy, 5.7e-4 J, is over 10x all the potential energy the fall can release (~2e-5 J),
    so the run stops as an energy blow-up, keeping the series and the last good state."""
    s = flung_lattice(tmp_path, 30.0)[0]
    assert s["status"] == "failed" and "energy blow-up" in s["message"], s["message"]
    assert s["simulated_time"] < 0.01                 # at the first samples, not at t_end
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"
    assert (tmp_path / "last_good_state.npz").is_file()


def test_solid_fraction_follows_the_neighbours():
    """Three grains in a row at x = 0, 2 d and 4.5 d, moving together at 1 cm/s without
    gravity: each window (10 d wide, eq. 3) holds all three, phi = 3 pi / 400.  Move the third to 6.5 d and run the
    simulation on (the force model's update path, its solid-fraction clock): the first grain
    now holds two, the third two (itself and the second), by hand 2 pi / 400."""
    grains = Grains.create([[0.0, 0.0], [2 * D, 0.0], [4.5 * D, 0.0]], 0.5 * D, RHO)
    grains.vel[:] = (0.0, -0.01)
    forces = FluidForces(ForceModel(HydrodynamicDrag(), AddedMass("none")), RHO_F, 1.08e-3)
    sim = Simulation(grains, Material(1e5, 0.3, 0.5, 0.5), 1e-4, gravity=(0.0, 0.0),
                     provider=forces)
    sim.run(10)
    lone = math.pi / 400.0
    assert np.allclose(forces.state.solid_fraction, 3 * lone, rtol=1e-12)
    sim.grains.pos[2, 0] = 6.5 * D
    sim.run(10)                             # 1 ms, five solid-fraction intervals
    assert np.allclose(forces.state.solid_fraction, [2 * lone, 3 * lone, 2 * lone], rtol=1e-12)
    # and the drag the grains feel uses it: the two grains with the same phi (and the same
    # history) get the same resistance, the middle one, in a denser window, more (eps^-beta)
    c = sim.coupling.resistance[:3]
    assert c[0] == pytest.approx(c[2], rel=1e-12) and c[1] > c[0]


def test_speed_blow_up_fails_the_run(tmp_path):
    """The same lattice, its top grain flung upwards at 5 m/s: kinetic energy 1.6e-5 J, below
    the energy check's limit (10 x ~2e-5 J), but 5 m/s is over 3x the free-fall speed from the
    bed's top to the base, sqrt(2 g (0.01 m + bed height + 0.01 m)) ~ 0.7 m/s (a blown-up
    model-4 run looks like this: a few grains at 8-45 m/s, the energy check silent)."""
    s, bed_height = flung_lattice(tmp_path, 5.0)
    assert 3 * math.sqrt(2 * 9.81 * (0.01 + bed_height + 0.01)) < 4.0
    assert s["status"] == "failed" and "speed blow-up" in s["message"], s["message"]
    assert s["simulated_time"] < 0.01
