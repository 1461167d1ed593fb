"""A steady coupling is set once (dem.coupling.CouplingProvider.steady; model 5: Stokes drag,
no added mass, no disturbance), and that changes nothing but the time: the grains fall as
with a refresh every coupling interval, to rounding; a law whose arrays change is still
asked every interval."""
from __future__ import annotations

import numpy as np
import pytest

from dem import Grains, Material, Simulation
from hybrid.core import case as casefile
from hybrid.core.scene import fluid_forces

R = 0.5e-3              # m
RHO = 2400.0            # kg/m^3


class Counted:
    """A provider wrapper that counts the engine's requests and can hide ``steady``."""

    def __init__(self, inner, hide_steady: bool = False):
        self.inner, self.hide_steady, self.updates = inner, hide_steady, 0

    @property
    def steady(self):
        return False if self.hide_steady else self.inner.steady

    def update(self, sim, coupling):
        self.updates += 1
        self.inner.update(sim, coupling)


def settling_pair(model: int, hide_steady: bool = False):
    case = casefile.validate({"run": {"model": model}})
    forces = Counted(fluid_forces(case, model), hide_steady)
    g = Grains.create([[0.0, 0.01], [3 * R, 0.01]], R, RHO, vel=[[0.0, 0.0], [0.01, 0.0]])
    sim = Simulation(g, Material(3e7, 0.3, 0.5, 0.5), 5e-6, gravity=(0.0, -9.81),
                     provider=forces, coupling_steps=10)
    return sim, forces


def test_a_steady_coupling_is_set_once_and_the_grains_fall_the_same():
    """Two grains settling in model 5 for 20 ms (4000 steps, 400 intervals): set once (at the
    start) instead of 401 times; velocities agree with the refreshed run to 1e-12 of the
    terminal speed (the refresh only adds and subtracts the same force, a rounding)."""
    steady, asked = settling_pair(5)
    steady.run(4000)
    refreshed, always = settling_pair(5, hide_steady=True)
    refreshed.run(4000)
    assert asked.updates == 1 and always.updates == 401
    v_t = np.abs(refreshed.grains.vel[:, 1]).max()
    assert v_t > 0.01                                   # they fell
    np.testing.assert_allclose(steady.grains.vel, refreshed.grains.vel, rtol=0,
                               atol=1e-12 * v_t)


@pytest.mark.parametrize("model", [1, 2])
def test_a_law_that_changes_with_the_state_is_asked_every_interval(model):
    """Hydrodynamic drag (eq. 8 depends on |v|) and added mass: not steady."""
    sim, asked = settling_pair(model)
    sim.run(400)
    assert not asked.inner.steady and asked.updates == 41
