"""The Navier-Stokes reference coupled two ways to the DEM (hybrid.core.ns_reference), against
numbers computed here.

* The exchange conserves momentum (a 2D scene of 12 grains through SceneRun, before any grain
  reaches the base): the drag ledger's grains + fluid is exactly the last step's resistance
  impulse (which the grains take back in the coming sub-cycle); the pressure-gradient force
  the grains received is exactly minus the fluid's phi grad p; and the grains' momentum is
  what gravity, buoyancy, drag and the pressure force gave them, sum m v + n W t.
* A lone grain in 3D, two-way, approaches the one-way terminal speed of its drag law (Stokes,
  v_t = (rho - rho_f) g d^2 / (18 mu), solved here) as the cell grows against d: the grain's
  own disturbance, smoothed over a cell, shrinks like d / h.
* Hindered settling of a homogeneous suspension in 3D (free grains on a lattice, no contacts,
  a closed box with free-slip side walls): the suspension's core falls at the speed the
  case's drag law predicts under model A (solved here by bisection, see
  ``law_hindered_speed``), and beside Richardson-Zaki with n of Garside & Al-Dibouni 1977.
* Resume: a run checkpointed half way and resumed ends bit for bit where the uninterrupted
  one does, fluid included.
"""
import math

import numpy as np
import pytest

from dem.engine import Simulation
from dem.grains import Grains
from fluid_ref import NavierStokes, UniformGrid
from fluid_ref.particle_grid import ParticleGrid
from hybrid.core import case as casefile
from hybrid.forces.model import FluidForces
from hybrid.core.ns_reference import KERNEL_HALF_WIDTH, NavierStokesFluid
from hybrid.core.runner import SceneRun, continue_run
from hybrid.core.scene import force_model, gravity_vector, make_bed, material

RHO, D, RHO_F, G = 2400.0, 1.0e-3, 1030.0, 9.81
VOLUME = math.pi / 6.0 * D ** 3
MASS = RHO * VOLUME
WEIGHT = (RHO - RHO_F) * VOLUME * G                       # buoyant weight (N)

SCENE_2D = {
    "grains": {"count": 12},
    "scene": {"release_height": 0.01, "base_width": 0.04},
    "preparation": {"method": "lattice", "container_width": 0.004},
    "reference": {"physics": "navier-stokes", "cell_size": 2e-3, "height": 0.04},
    "run": {"t_end": 0.05, "model": 1},
}


@pytest.fixture(scope="module")
def run2d():
    case = casefile.validate(SCENE_2D)
    run = SceneRun(case, make_bed(case), fluid="reference")
    continue_run(run, show_progress=False)
    return run


def test_the_run_says_it_used_navier_stokes(run2d):
    dist = run2d.forces.model.disturbance
    assert isinstance(dist, NavierStokesFluid)
    report = run2d.result().summary["disturbance"]
    assert report["physics"] == "navier-stokes" and "physics" in report["why"]


def test_exchange_conserves_momentum(run2d):
    """Drag: grains + fluid == the last step's resistance impulse; pressure: the grains'
    -V grad p (the last sub-cycle's included) + the fluid's phi grad p == 0; grains: their
    momentum is gravity + buoyancy + drag + pressure (no grain has reached the base)."""
    dist, sim = run2d.forces.model.disturbance, run2d.sim
    scale = np.abs(dist.grain_impulse).max()
    assert scale > 0
    assert np.allclose(dist.owed(), dist._given, rtol=0, atol=1e-12 * scale)
    since = sim.time - run2d.forces._last_disturbance       # into the current sub-cycle
    pressure_grains = dist.pressure_impulse + dist.grain_force.sum(axis=0) * since
    assert np.abs(pressure_grains).max() > 1e-3 * scale       # a pressure force acts
    # that sub-cycle is not over, so the fluid's reaction of its step is counted in full:
    # compare the completed part only
    completed = dist.pressure_impulse + dist.grain_force.sum(axis=0) * dist._last_dt
    assert np.allclose(completed, -dist.pressure_reaction, rtol=0, atol=1e-10 * scale)
    assert run2d.recorder.t1 is None
    n = run2d.n
    drag = dist.grain_impulse + sim.resistance_impulse[:n].sum(axis=0)
    by_hand = MASS * sim.grains.vel[:n].sum(axis=0) + np.array([0.0, n * WEIGHT * sim.time])
    assert np.allclose(by_hand, drag + pressure_grains, rtol=0, atol=1e-9 * n * WEIGHT * sim.time)


def _coupled(case, model, pos, grid, walls=None, max_dt=2e-3, dt=4e-5):
    """A Simulation of free grains at pos coupled to a NavierStokes fluid on ``grid``."""
    ns = NavierStokes(grid, case.fluid.density, case.fluid.viscosity, walls=walls)
    source = NavierStokesFluid(ns, ParticleGrid(grid, KERNEL_HALF_WIDTH * D), 0.5, max_dt,
                               why="test")
    fm = force_model(case, model)
    fm.disturbance = source
    # eq. 3 every 2 ms: the grains move under 0.1 mm in it, and the suspension is homogeneous
    forces = FluidForces(fm, case.fluid.density, case.fluid.viscosity,
                         solid_fraction_interval=2e-3)
    grains = Grains.create(pos, 0.5 * D, RHO)
    sim = Simulation(grains, material(case), dt, gravity=gravity_vector(case), provider=forces,
                     coupling_steps=5, density=RHO)
    return sim, source


SOFT = {"youngs_modulus": 3.0e5}           # no contacts happen: a longer DEM step


@pytest.mark.parametrize("dummy", [0])
def test_lone_grain_approaches_the_one_way_terminal_speed(dummy):
    mu = 0.02
    case = casefile.validate({"grains": {"count": 1, **SOFT}, "fluid": {"viscosity": mu},
                              "scene": {"dimension": 3}, "run": {"model": 5}})
    v_t = (RHO - RHO_F) * G * D ** 2 / (18.0 * mu)          # Stokes, eq. 16's balance
    errors = []
    for cells_per_d in (2, 4, 8):
        h = cells_per_d * D
        n = 12
        grid = UniformGrid((-n * h / 2, 0.0, -n * h / 2), (n * h / 2, n * h, n * h / 2), (n, n, n))
        centre = np.array([[0.5 * h, (n // 2 + 0.5) * h, 0.5 * h]])
        sim, _ = _coupled(case, 5, centre, grid)
        sim.run(int(round(0.05 / sim.dt)))                  # 7.5 relaxation times m / (3 pi mu d)
        v = -sim.grains.vel[0, 1]
        errors.append(v / v_t - 1.0)
    # two-way the grain drags its fluid along and falls faster; less so as the cell grows
    assert all(e > 0 for e in errors)
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.1


def _law_resistance_over_slip(speed, phi, mu):
    """c / |v - u| (kg/m) of the paper's hydrodynamic law (eqs. 6-9, Di Felice 1994, the case's
    defaults: C_d = 0.63 + 4.8 / sqrt(Re), beta = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2),
    Re = rho_f d |v| / mu with the grain's own speed), written here from the paper."""
    re = RHO_F * D * speed / mu
    cd = 0.63 + 4.8 / math.sqrt(re)
    beta = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
    return 0.5 * cd * RHO_F * math.pi * D ** 2 / 4.0 * (1.0 - phi) ** -beta


def _bisect(f, lo, hi, steps=200):
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if f(mid) < 0 else (lo, mid)
    return math.sqrt(lo * hi)


def law_hindered_speed(eps, phi_law, mu):
    """The grains' fall speed V (m/s) in a homogeneous suspension in a closed box under
    model A: the fluid flows back at phi V / eps (continuity), so the slip is w = V / eps;
    the fluid's balance -eps dp/dy = n c w puts -V_p dp/dy = (phi / eps) c w on each grain,
    and the grain's balance is c w / eps = W' (buoyant weight)."""
    return _bisect(lambda v: _law_resistance_over_slip(v, phi_law, mu) * (v / eps) ** 2 / eps
                   - WEIGHT, 1e-6, 10.0)


def garside_exponent(re):
    """Richardson-Zaki's n at the terminal Reynolds number, Garside & Al-Dibouni 1977."""
    return (5.1 + 0.27 * re ** 0.9) / (1.0 + 0.1 * re ** 0.9)


def test_hindered_settling_of_a_homogeneous_suspension():
    """A cubic lattice (spacing 1.6 d, phi = 0.128) filling a closed 24 mm box of 2 mm cells,
    free-slip walls, mu = 0.02 Pa s (terminal Re 1.9): after 6 relaxation times the grains of
    the middle third fall at the law's model-A speed (within 3 %; measured 0.01 %).  Against
    Richardson-Zaki with Garside & Al-Dibouni's n at the terminal Re (3.9 here: n = 4.49) the
    law itself predicts a 3.8 % faster fall (its effective n, ln(V / v_t) / ln(eps), is 4.22:
    its Re is the grain's speed, not the slip, and Di Felice's voidage function is meant for
    the superficial slip); the test allows 8 %."""
    mu = 0.02
    case = casefile.validate({"grains": {"count": 1, **SOFT}, "fluid": {"viscosity": mu},
                              "scene": {"dimension": 3}, "run": {"model": 1}})
    n, h, spacing = 12, 2 * D, 1.6 * D
    side = n * h
    grid = UniformGrid((-side / 2, 0.0, -side / 2), (side / 2, side, side / 2), (n, n, n))
    k = int(side / spacing)
    axis = (np.arange(k) + 0.5) * spacing
    x, y, z = np.meshgrid(axis - side / 2, axis, axis - side / 2, indexing="ij")
    pos = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    walls = {w: "free-slip" for w in ("left", "right", "front", "back", "bottom", "top")}
    sim, source = _coupled(case, 1, pos, grid, walls=walls)
    sim.run(int(round(0.04 / sim.dt)))
    middle = (pos[:, 1] > side / 3) & (pos[:, 1] < 2 * side / 3)
    v_sim = -float(sim.grains.vel[middle, 1].mean())
    phi = VOLUME / spacing ** 3
    phi_law = float(sim.provider.state.solid_fraction[middle].mean())
    v_law = law_hindered_speed(1.0 - phi, phi_law, mu)
    assert v_sim == pytest.approx(v_law, rel=0.03)
    v_t = _bisect(lambda v: _law_resistance_over_slip(v, 0.0, mu) * v * v - WEIGHT, 1e-6, 10.0)
    n_rz = garside_exponent(RHO_F * D * v_t / mu)
    v_rz = v_t * (1.0 - phi) ** n_rz
    assert v_sim == pytest.approx(v_rz, rel=0.08)


def test_resume_is_bit_for_bit_with_the_fluid(tmp_path):
    """3D: run to the end in one go; again, stopped half way and checkpointed, resumed in a
    new object from the file: series, final state and the fluid's fields equal bit for bit."""
    case = casefile.validate({
        "grains": {"count": 12, "youngs_modulus": 3e5},
        "scene": {"dimension": 3, "release_height": 0.004, "base_width": 0.03},
        "preparation": {"method": "lattice", "container_width": 0.004},
        "reference": {"cell_size": 2e-3, "tank_x": 0.02, "tank_z": 0.02, "water_depth": 0.02},
        "run": {"dt": 5e-5, "t_end": 0.03, "output_interval": 1e-3, "frame_interval": 5e-3,
                "model": 4},
    })
    bed = make_bed(case)
    whole = SceneRun(case, bed, fluid="reference")
    continue_run(whole, show_progress=False)
    first = SceneRun(case, bed, fluid="reference")
    first.advance(until_step=first.n_end // 2, out_dir=tmp_path)
    first.checkpoint(tmp_path)
    assert 0 < first.sim.step < first.n_end
    resumed = SceneRun.resume(tmp_path)
    continue_run(resumed, tmp_path, show_progress=False)
    a, b = whole.result(), resumed.result()
    assert np.array_equal(a.series, b.series)
    for key in ("pos", "vel", "omega", "fluid_velocity"):
        assert np.array_equal(a.final[key], b.final[key]), key
    fa, fb = whole.forces.model.disturbance.ns, resumed.forces.model.disturbance.ns
    for u, v in zip(fa.velocity, fb.velocity):
        assert np.array_equal(u, v)
    assert np.array_equal(fa.pressure, fb.pressure) and fa.time == fb.time
    assert np.array_equal(whole.forces.model.disturbance.owed(), resumed.forces.model.disturbance.owed())


BAD_3D = """
[grains]
count = 12
[scene]
dimension = 3
base_width = 0.03
[preparation]
method = "lattice"
container_width = 0.004
[reference]
{line}
"""


@pytest.mark.parametrize("line,names", [
    ("cell_size = 1.0e-3", ["[reference] cell_size = 0.001", "at least 1.5 d", "0.0015"]),
    ("cell_size = 5.0e-3", ["[reference] cell_size = 0.005", "wider than the bed"]),
    ("tank_x = 0.005", ["[reference] tank_x = 0.005", "cuts the bed"]),
    ("cfl = 1.5", ["[reference] cfl = 1.5", "in (0, 1]"]),
    ("water_depth = 0.05", ["[reference] water_depth = 0.05", "out of the water"]),
])
def test_bad_input_is_refused_before_the_run(tmp_path, capsys, line, names):
    """hybrid run --fluid reference refuses, before any bed or run, with exit 2 and a message
    naming the field and the fix (the default release is 0.1 m above the base)."""
    from hybrid.cli import EXIT_USER_ERROR, main
    (tmp_path / "bad.toml").write_text(BAD_3D.format(line=line))
    code = main(["run", str(tmp_path / "bad.toml"), "--fluid", "reference", "--quiet",
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == EXIT_USER_ERROR and "Traceback" not in err
    for name in names:
        assert name in err
    assert not (tmp_path / "out").exists()


def test_grains_just_below_the_floor_are_coupled_and_far_ones_feel_still_fluid():
    """A grain nestled in the base's hollows (centre 0.5 d below the floor) is taken onto the
    floor: its whole volume is in the fraction and it is pushed by the pressure; one 2 d below
    is outside: nothing of it in the fluid, u = 0 and no force on it."""
    n, h = 8, 2 * D
    grid = UniformGrid((-n * h / 2, 0.0, -n * h / 2), (n * h / 2, n * h, n * h / 2), (n, n, n))
    ns = NavierStokes(grid, RHO_F, 1e-3)
    source = NavierStokesFluid(ns, ParticleGrid(grid, KERNEL_HALF_WIDTH * D), 0.5, 1e-3)
    source.schedule.quantum = 1e-4
    pos = np.array([[0.0, -0.5 * D, 0.0], [0.002, -2 * D, 0.0], [0.0, 0.008, 0.0]])
    vel = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -0.1, 0.0]])
    c = np.full(3, 1e-4)
    u = source.fluid_velocity(pos, vel, np.full(3, D), np.zeros((3, 3)), c, np.zeros((3, 3)))
    assert (1.0 - ns.fraction).sum() * grid.cell_volume == pytest.approx(2 * VOLUME, rel=1e-12)
    assert source.outside_max == 1
    assert not u[1].any() and not source.grain_force[1].any()
    assert u[2, 1] < 0                   # the falling grain drags its fluid down
