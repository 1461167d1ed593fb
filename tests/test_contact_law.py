"""A contact law is composed of sub-models: a second normal law is one class and one registration.

This module registers, in itself only, a linear normal spring ("linear", LAMMPS's hooke) and a
contact law of it with Tsuji damping and Mindlin friction, names that law in a case's
[grains] contact_law, and checks the collision it gives against the linear spring-dashpot's
closed form: with F_n = k delta - gamma v_n and zeta = gamma / (2 sqrt(m_eff k)), the
restitution e = exp(-pi zeta / sqrt(1 - zeta^2)) and the contact time
t_c = pi / (omega_n sqrt(1 - zeta^2)), omega_n = sqrt(k / m_eff).  Nothing in dem/ changes.
"""
from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

from dem import Grains, Simulation
from dem.damping import TsujiDamping
from dem.material import CONTACT_LAWS
from dem.submodels import SUB_MODELS, ContactModel, SubModel, register
from dem.tangential import MindlinTangential
from hybrid import case as casefile
from hybrid.runner import SceneRun, continue_run
from hybrid.scene import make_bed, material
from scenes import TINY_POUR

D, RHO = 1.0e-3, 2400.0
MASS = RHO * math.pi / 6.0 * D ** 3


@njit(inline="always")
def linear_stiffness(r_eff, c):
    return c[0]


@njit(inline="always")
def linear_force(delta, kn, c):
    return kn * delta, 1.0, 1.0


@dataclass(frozen=True)
class LinearNormal(SubModel):
    """F_e = k delta; stiffness: k (N/m, > 0)."""
    stiffness_n: float
    stiffness = staticmethod(linear_stiffness)
    force = staticmethod(linear_force)

    def __post_init__(self):
        if not self.stiffness_n > 0:
            self.fail("stiffness_n", "positive")

    def coefficients(self):
        return np.array([self.stiffness_n])


def damping_ratio(restitution: float) -> float:
    """zeta of the linear spring-dashpot whose restitution is ``restitution``."""
    log_e = math.log(restitution)
    return -log_e / math.sqrt(math.pi ** 2 + log_e ** 2)


@dataclass(frozen=True)
class LinearLaw:
    """k = youngs_modulus x diameter (N/m), Tsuji damping of alpha = 2 zeta(e) (with the
    linear spring's dashpot factor 1, gamma = 2 zeta sqrt(m_eff k)), Mindlin friction."""
    youngs_modulus: float
    diameter: float
    restitution: float
    friction: float
    poisson_ratio: float

    @classmethod
    def from_coefficients(cls, c):
        return cls(c["youngs_modulus"], c["diameter"], c["restitution"], c["friction"],
                   c["poisson_ratio"])

    @property
    def stiffness(self) -> float:
        return self.youngs_modulus * self.diameter

    def contact_model(self) -> ContactModel:
        nu = self.poisson_ratio
        g_eff = self.youngs_modulus / (4.0 * (1.0 + nu) * (2.0 - nu))
        return ContactModel(LinearNormal(self.stiffness),
                            TsujiDamping(2.0 * damping_ratio(self.restitution)),
                            MindlinTangential(g_eff, self.friction))

    def rayleigh_time(self, radius, density):
        """pi sqrt(m / k): the contact's half period on a wall, the time scale of dt."""
        return math.pi * math.sqrt(density * 4.0 / 3.0 * math.pi * radius ** 3 / self.stiffness)


@pytest.fixture(scope="module", autouse=True)
def linear_law():
    """The model and the law registered for this module's tests only (other modules see
    "linear" unregistered)."""
    register("normal", "linear")(LinearNormal)
    CONTACT_LAWS.register("linear")(LinearLaw)
    try:
        yield
    finally:
        CONTACT_LAWS.unregister("linear")
        SUB_MODELS["normal"].unregister("linear")


def linear_case(restitution: float):
    return casefile.validate({"grains": {"contact_law": "linear", "youngs_modulus": 1.0e5,
                                         "restitution": restitution, "diameter": D,
                                         "density": RHO}})


def test_the_registration_table_holds_the_kinds_and_checks_a_model():
    """The laws of dem/ are registered by kind; a model missing its kind's compiled functions
    or keeping more history than its slot is refused at registration, and a coefficient out
    of range where the model is built, naming the model and the coefficient."""
    assert SUB_MODELS["normal"]["linear"] is LinearNormal
    assert {k: SUB_MODELS[k].names() for k in ("damping", "tangential", "rolling")} == {
        "damping": ("tsuji", "wet"), "tangential": ("mindlin",), "rolling": ("sds",)}
    assert "hertz" in SUB_MODELS["normal"]
    with pytest.raises(TypeError, match="lacks its compiled force"):
        register("normal", "broken")(type("Broken", (SubModel,), {"stiffness": linear_stiffness}))
    with pytest.raises(TypeError, match="keeps 1 history entries"):
        register("normal", "greedy")(type("Greedy", (LinearNormal,), {"history": 1}))
    assert "broken" not in SUB_MODELS["normal"] and "greedy" not in SUB_MODELS["normal"]
    with pytest.raises(ValueError,
                       match="linear normal model: stiffness_n = -1.0 must be positive"):
        LinearNormal(-1.0)
    with pytest.raises(ValueError, match="tsuji damping model: alpha = -0.1"):
        TsujiDamping(-0.1)


@pytest.mark.parametrize("restitution", [0.3, 0.8])
def test_a_law_registered_here_gives_the_linear_spring_dashpots_collision(restitution):
    """Two grains of the case's law ([grains] contact_law = "linear") meet head on, no
    gravity: the restitution and contact time are the closed form's (module docstring),
    to 1e-3 at 2000 steps per contact (the dashpot's jump at first touch is O(dt))."""
    case = linear_case(restitution)
    law = material(case)
    assert isinstance(law, LinearLaw)
    k, m_eff, v = law.stiffness, MASS / 2.0, 0.05
    zeta = damping_ratio(restitution)
    t_c = math.pi / (math.sqrt(k / m_eff) * math.sqrt(1.0 - zeta ** 2))
    grains = Grains.create([[0.0, 0.0], [1.1 * D, 0.0]], 0.5 * D, RHO,
                           vel=[[v, 0.0], [-v, 0.0]])
    sim = Simulation(grains, law, t_c / 2000, gravity=(0.0, 0.0))
    steps_in_contact = 0
    while sim.grains.vel[0, 0] > 0 or sim.n_contacts[0] > 0:
        sim.run(1)
        steps_in_contact += int(sim.n_contacts[0] > 0)
    e = (sim.grains.vel[1, 0] - sim.grains.vel[0, 0]) / (2 * v)
    assert e == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta ** 2)), rel=1e-3)
    assert steps_in_contact * sim.dt == pytest.approx(t_c, rel=1e-3)
    assert abs(sim.grains.vel[0, 1]) < 1e-15 and sim.hist.max() == sim.hist.min() == 0.0


def test_the_case_prepares_a_bed_with_the_registered_law():
    """The pour of a tiny case with the linear law settles in its container (walls, a
    compression wall, the floor: the wall loop of the composed law too), every grain above
    the floor and inside the walls to within the linear spring's overlap under the whole
    load (the compression force and the grains' weight, ~3e-5 m)."""
    raw = tomllib.loads(TINY_POUR)
    raw["grains"].update(contact_law="linear", youngs_modulus=1.0e5)
    case = casefile.validate(raw)
    pos = make_bed(case)
    width = case["preparation"]["container_width"]
    # no contact carries more than the compression force and every grain's weight
    load = case["preparation"]["compression_force"] + 10 * MASS * case["scene"]["gravity"]
    overlap = load / material(case).stiffness
    assert pos.shape == (10, 2) and np.all(np.isfinite(pos))
    assert pos[:, 1].min() > 0.5 * D - overlap
    assert np.abs(pos[:, 0]).max() < 0.5 * width - 0.5 * D + overlap
    # and released through a run, its preflight included: Hertz's impact limit does not
    # apply to it (none is checked), the grains land on the base
    run = SceneRun(case, pos, model=5, t_end=0.2)
    result = continue_run(run, None, show_progress=False)
    assert result.summary["preflight"]["predictors"]["hertz_dt_limit"] is None
    assert result.summary["status"] in ("settled", "t_end") and result.summary["T1"] > 0


@pytest.mark.slow
def test_the_composed_loops_are_not_compiled_again_by_a_second_process():
    """numba's disk cache holds the loops of a composition: of two processes stepping a Hertz
    scene with rolling resistance, the second (at the latest) loads them, no compilation."""
    code = ("from dem import Grains, Material, Simulation\n"
            "g = Grains.create([[0.0, 0.0], [0.0, 0.99e-3]], 0.5e-3, 2400.0)\n"
            "s = Simulation(g, Material(3e7, 0.3, 0.5, 0.5, rolling_friction=0.1), 1e-6)\n"
            "s.run(3)\n"
            "st = [f.stats for f in (s._integrator.advance, s._kernel.compute_forces)]\n"
            "print(sum(sum(x.cache_hits.values()) for x in st),"
            " sum(sum(x.cache_misses.values()) for x in st))\n")
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=600) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    assert sum(map(int, runs[0].stdout.split())) == 2
    assert runs[1].stdout.split() == ["2", "0"]



def test_two_laws_loops_have_their_own_compiled_symbols():
    """The loops of two compositions come from one factory: their compiled symbols must
    differ by what they are built from, not only by numba's per-process counter, or a loop
    compiled here could link to another law's loaded from the cache another process wrote
    (a Hertz collision once ran the linear spring's pair coefficients: t_c 18 us, not 85)."""
    from dem.contacts import contact_kernel
    from dem.integrate import integrator
    from dem.material import Material
    laws = [LinearLaw(1e5, D, 0.5, 0.5, 0.3), Material(3e7, 0.3, 0.5, 0.5)]
    names = []
    for law in laws:
        grains = Grains.create([[0.0, 0.0], [0.99 * D, 0.0]], 0.5 * D, RHO)
        Simulation(grains, law, 1e-7, gravity=(0.0, 0.0)).run(2)
        kernel = contact_kernel(law.contact_model().composition())
        loops = [*kernel, *integrator(kernel)]
        names.append({f.py_func.__qualname__.split("_")[-1]: [o.fndesc.mangled_name
                                                              for o in f.overloads.values()]
                      for f in loops if f.overloads})
    for digest_names in names:
        for digest, mangled in digest_names.items():
            assert mangled and all(digest in m for m in mangled), (digest, mangled)
    assert not set(names[0]) & set(names[1])
