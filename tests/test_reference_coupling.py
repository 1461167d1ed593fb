"""Two-way coupling with the resolved fluid, against numbers computed here.

* The grains' side of the momentum ledger: before any grain touches the base, the drag
  impulse the grains received is their momentum minus what their buoyant weight gave them,
  sum m v + n (m - m_f) g t (internal contacts cancel in pairs; model 1 has no added mass).
* The fluid's side: one fluid step given a sub-cycle's impulse J is, exactly, the response of
  a fresh solver to the force -J / dt per unit depth d spread at the grain (with the grain's
  Brinkman resistance c / d where c > 0): the correction force is applied, over depth d.
* One grain settling with Stokes drag in a viscous fluid (mu = 3 Pa s: the fluid is steady
  after ~0.05 s) falls at v = W / (c (1 - K)), not at Stokes's W / c: K is the steady
  response of the grid at the grain to its own Brinkman pull, computed by stepping the solver
  alone with the resistance spread from c / d and the target velocity 1.
"""
import math

import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid.core.runner import SceneRun, continue_run, run_scene
from hybrid.core.scene import fluid_forces, make_bed, reference_solver

RHO, D, RHO_F, G = 2400.0, 1.0e-3, 1030.0, 9.81
MASS = RHO * math.pi / 6.0 * D ** 3
WEIGHT = (RHO - RHO_F) * math.pi / 6.0 * D ** 3 * G       # buoyant weight (N)


@pytest.fixture(scope="module")
def coupled():
    case = casefile.validate({
        "grains": {"count": 12},
        "scene": {"release_height": 0.01, "base_width": 0.04},
        "preparation": {"method": "lattice", "container_width": 0.004},
        "reference": {"physics": "stokes", "cell_size": 2e-3, "height": 0.04},
        "run": {"t_end": 0.08, "model": 1},
    })
    return run_scene(case, make_bed(case), fluid="reference", show_progress=False)


def test_grains_received_the_drag_their_momentum_says(coupled):
    """Before T1 the momentum balance of the grains is gravity, buoyancy and drag alone: the
    ledger's "grains" entry equals sum m v + n W t (t = 0.08 s falls on a fluid step, so no
    sub-cycle is left uncounted), and the drag points up (it holds the falling grains back)."""
    s = coupled.summary
    assert s["T1"] is None and s["simulated_time"] == pytest.approx(0.08)
    n = s["grains"]
    by_hand = MASS * coupled.final["vel"].sum(axis=0) + np.array([0.0, n * WEIGHT * 0.08])
    grains = np.asarray(s["momentum_exchange"]["grains"])
    assert grains[1] > 0
    assert np.allclose(grains, by_hand, rtol=1e-9, atol=1e-9 * abs(by_hand[1]))


def test_grains_drag_the_fluid_down(coupled):
    """Falling grains push the fluid downwards: the fluid velocity they see points down,
    and it is a fraction of their own speed (the fluid lags the grains)."""
    u = coupled.final["fluid_velocity"]
    v = coupled.final["vel"]
    assert np.mean(u[:, 1]) < 0
    assert np.mean(np.abs(u[:, 1])) < np.mean(np.abs(v[:, 1]))


def small_case(viscosity=1.08e-3):
    return casefile.validate({
        "grains": {"count": 1, "youngs_modulus": 3e5}, "fluid": {"viscosity": viscosity},
        "scene": {"release_height": 0.008, "base_width": 0.02},
        "reference": {"physics": "stokes", "cell_size": 2.5e-3, "height": 0.02},
        "run": {"model": 5, "dt": 5e-5, "t_end": 0.15, "output_interval": 1e-2}})


@pytest.mark.parametrize("resistance", [0.0, 3.0 * math.pi * 1.08e-3 * D])
def test_fluid_receives_what_the_grains_gave_over_one_grain_depth(resistance):
    """The source a run builds (hybrid.core.scene.fluid_forces): a first step with the grain at rest
    gives the fluid nothing; then the grain reports the impulse J (N s) it received in its
    sub-cycle, and the fluid's next step must be that of a fresh solver pushed by -J / dt over
    the depth d (and held by the grain's resistance c / d).  A fluid that never got the
    correction would stay at rest; one spreading the force over 2 d would move half as fast."""
    case = small_case()
    source = fluid_forces(case, fluid="reference").model.disturbance
    pos = np.array([[0.0013, 0.0112]])
    rest = np.zeros((1, 2))
    c = np.array([resistance])
    u = source.fluid_velocity(pos, rest, np.array([D]), rest, c, np.zeros((1, 2)))
    assert np.array_equal(u, rest)
    J = np.array([[2e-9, 7e-9]])                    # mostly up: the drag on a falling grain
    u = source.fluid_velocity(pos, rest, np.array([D]), rest, c, J.copy())

    fresh = reference_solver(case)
    beta = fresh.spread(pos, np.full(1, resistance / D)) if resistance else None
    fresh.step(force=fresh.spread(pos, -J / (fresh.dt * D)), resistance=beta)
    want = fresh.interpolate(pos)
    assert want[0, 1] < 0 and want[0, 0] < 0      # the fluid is pushed down (and left)
    assert np.allclose(u, want, rtol=1e-10, atol=0)


def test_grain_settling_in_the_resolved_fluid_drags_it_along():
    """One grain, Stokes drag c = 3 pi mu d, mu = 3 Pa s (Re ~ 1e-4): at 0.15 s it falls at
    W / (c (1 - K)) to 0.1 %, 64 % faster than alone in still fluid (W / c), because the fluid
    it drags comes with it.  K: the grid's steady velocity at the grain when the resistance
    c / d spread there pulls towards 1 m/s (300 fluid steps of the solver alone)."""
    mu = 3.0
    case = small_case(mu)
    run = SceneRun(case, make_bed(case), fluid="reference")
    final = continue_run(run, None, show_progress=False).final
    c = 3.0 * math.pi * mu * D
    pos = final["pos"][:1]
    fluid = reference_solver(case)
    beta = fluid.spread(pos, np.full(1, c / D))
    pull = fluid.spread(pos, np.array([[0.0, c / D]]))
    target = tuple(np.divide(p, b, out=np.zeros_like(p), where=b > 0) for p, b in zip(pull, beta))
    for _ in range(300):
        fluid.step(resistance=beta, target=target)
    k = fluid.interpolate(pos)[0, 1]
    assert 0.2 < k < 0.6
    assert final["vel"][0, 1] == pytest.approx(-WEIGHT / (c * (1.0 - k)), rel=1e-3)
    assert -final["vel"][0, 1] > 1.5 * WEIGHT / c
