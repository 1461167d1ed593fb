"""A contact law is composed of sub-models: a second normal law is one class and one registration.

This module registers, in itself only, a linear normal spring ("linear", LAMMPS's hooke), names
it in a case's [contact] normal beside the default Tsuji damping and Mindlin friction, and
checks the collision it gives against the linear spring-dashpot's closed form: with
F_n = k delta - gamma v_n and zeta = gamma / (2 sqrt(m_eff k)), the restitution
e = exp(-pi zeta / sqrt(1 - zeta^2)) and the contact time t_c = pi / (omega_n sqrt(1 - zeta^2)),
omega_n = sqrt(k / m_eff).  Nothing in dem/ or hybrid/ changes.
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

from dem import Grains, Material, Simulation
from dem.damping import TsujiDamping, WetDamping
from dem.normal import HertzNormal, damping_for_restitution
from dem.rolling import SDSRolling
from dem.submodels import KINDS, SUB_MODELS, SubModel, register
from dem.tangential import MindlinTangential
from hybrid.core import case as casefile
from hybrid.cli import main
from hybrid.core.runner import SceneRun, continue_run
from hybrid.core.scene import make_bed, material
from scenes import TINY_POUR

D, RHO = 1.0e-3, 2400.0
MASS = RHO * math.pi / 6.0 * D ** 3


@njit(inline="always")
def linear_stiffness(r_eff, c):
    """k = 4 E R_eff (N/m): E d for two grains of diameter d (R_eff = d/4), 2 E d on a wall."""
    return 4.0 * c[0] * r_eff


@njit(inline="always")
def linear_force(delta, kn, c):
    return kn * delta, 1.0, 1.0


def damping_ratio(restitution: float) -> float:
    """zeta of the linear spring-dashpot whose restitution is ``restitution``."""
    if restitution == 0.0:
        return 1.0
    log_e = math.log(restitution)
    return -log_e / math.sqrt(math.pi ** 2 + log_e ** 2)


@dataclass(frozen=True)
class LinearNormal(SubModel):
    """F_e = k delta, k = 4 E R_eff; youngs_modulus: the law's E (Pa, > 0).  With the dashpot
    factor 1, Tsuji's gamma = alpha sqrt(m_eff k) is a viscous dashpot of zeta = alpha / 2."""
    youngs_modulus: float
    stiffness = staticmethod(linear_stiffness)
    force = staticmethod(linear_force)

    @staticmethod
    def damping_ratio(restitution):
        return 2.0 * damping_ratio(restitution)

    @staticmethod
    def damping_table():
        return np.array([2.0 * damping_ratio(e) for e in np.linspace(0.0, 1.0, 101)])

    @staticmethod
    def time_scale(law, radius, density):
        """pi sqrt(m / k): the contact's half period on a wall, the time scale of dt."""
        mass = density * 4.0 / 3.0 * math.pi * radius ** 3
        return math.pi * math.sqrt(mass / (4.0 * law.youngs_modulus * radius))

    def __post_init__(self):
        if not self.youngs_modulus > 0:
            self.fail("youngs_modulus", "positive")

    def coefficients(self):
        return np.array([self.youngs_modulus])


@pytest.fixture(scope="module", autouse=True)
def linear_model():
    """The model registered for this module's tests only (other modules see "linear"
    unregistered)."""
    register("normal", "linear")(LinearNormal)
    try:
        yield
    finally:
        SUB_MODELS["normal"].unregister("linear")


def linear_case(restitution: float):
    return casefile.validate({"grains": {"youngs_modulus": 1.0e5, "restitution": restitution,
                                         "diameter": D, "density": RHO},
                              "contact": {"normal": "linear"}})


def test_the_registration_table_holds_the_kinds_and_checks_a_model():
    """The laws of dem/ are registered by kind; a model missing its kind's compiled functions
    or keeping more history than its slot is refused at registration, and a coefficient out
    of range where the model is built, naming the model and the coefficient."""
    assert SUB_MODELS["normal"]["linear"] is LinearNormal
    assert {k: SUB_MODELS[k].names() for k in ("damping", "tangential", "rolling")} == {
        "damping": ("tsuji", "wet"), "tangential": ("mindlin",), "rolling": ("sds",)}
    assert SUB_MODELS["normal"]["hertz"] is HertzNormal
    with pytest.raises(TypeError, match=r"lacks damping_ratio, damping_table, force, "
                                        r"time_scale: .*dem\.submodels\.NormalModel"):
        register("normal", "broken")(type("Broken", (SubModel,), {"stiffness": linear_stiffness}))
    with pytest.raises(TypeError, match="keeps 1 history entries"):
        register("normal", "greedy")(type("Greedy", (LinearNormal,), {"history": 1}))
    assert "broken" not in SUB_MODELS["normal"] and "greedy" not in SUB_MODELS["normal"]
    with pytest.raises(ValueError,
                       match="linear normal model: youngs_modulus = -1.0 must be positive"):
        LinearNormal(-1.0)
    with pytest.raises(ValueError, match="tsuji damping model: alpha = -0.1"):
        TsujiDamping(-0.1)


def test_the_default_contact_section_is_the_papers_law():
    """No [contact] section: Hertz (E_eff = E / (2 (1 - nu^2))), Tsuji damping of the
    restitution's alpha, Mindlin (G_eff = E / (4 (1 + nu) (2 - nu))) with the Coulomb
    friction, no rolling resistance (paper eqs. 1-2, Table 1)."""
    case = casefile.validate({"grains": {"youngs_modulus": 2.0e7, "poisson_ratio": 0.25,
                                         "restitution": 0.6, "friction": 0.4}})
    E, nu = 2.0e7, 0.25
    assert material(case).contact_model() == (
        HertzNormal(E / (2 * (1 - nu * nu))), TsujiDamping(damping_for_restitution(0.6)),
        MindlinTangential(E / (4 * (1 + nu) * (2 - nu)), 0.4), None)


def test_the_contact_section_chooses_the_built_in_models_with_their_coefficients():
    """[contact] damping = "wet", rolling = "sds": the wet model of the [fluid] viscosity and
    [contact] critical_stokes, the sds model of [contact] rolling_friction; normal and
    tangential stay the defaults."""
    case = casefile.validate({"fluid": {"viscosity": 2.0e-3},
                              "contact": {"damping": "wet", "rolling": "sds",
                                          "critical_stokes": 5.0, "rolling_friction": 0.3}})
    model = material(case).contact_model()
    assert isinstance(model.normal, HertzNormal)
    assert isinstance(model.tangential, MindlinTangential)
    assert isinstance(model.damping, WetDamping)
    alpha = damping_for_restitution(case.grains.restitution)
    assert (model.damping.alpha, model.damping.restitution_viscosity,
            model.damping.critical_stokes, model.damping.restitution) == (
        alpha, 2.0e-3, 5.0, case.grains.restitution)
    assert model.rolling == SDSRolling(0.3)


#: the built-in class of each kind, subclassed as a probe registered under another name
BUILT_IN = {"normal": HertzNormal, "damping": TsujiDamping, "tangential": MindlinTangential,
            "rolling": SDSRolling}


@pytest.mark.parametrize("kind", KINDS)
def test_the_contact_section_selects_a_registered_model_of_each_kind(kind):
    """A model registered here under "probe" in one kind's table is chosen by
    [contact] <kind> = "probe", and only that kind changes."""
    probe = register(kind, "probe")(type("Probe", (BUILT_IN[kind],), {}))
    try:
        model = material(casefile.validate({"contact": {kind: "probe"}})).contact_model()
    finally:
        SUB_MODELS[kind].unregister("probe")
    default = material(casefile.validate({})).contact_model()
    for k in KINDS:
        chosen, usual = getattr(model, k), getattr(default, k)
        if k == kind:
            assert type(chosen) is probe
        else:
            assert type(chosen) is type(usual)


@dataclass(frozen=True)
class PickyLinear(LinearNormal):
    """The linear spring, valid only for grains of no Poisson effect (a made-up range: a
    coefficient in the schema's range that a registered model refuses)."""
    poisson_ratio: float = 0.0

    def __post_init__(self):
        if self.poisson_ratio != 0.0:
            self.fail("poisson_ratio", "0 for the picky model")


@pytest.mark.parametrize("text, says", [
    ('[contact]\nnormal = "Hertz"\n', ("[contact] normal = 'Hertz'", "'hertz'")),
    ('[contact]\ndamping = "dry"\n', ("[contact] damping = 'dry'", "'tsuji'", "'wet'")),
    ('[contact]\nrolling_friction = 0.0\n', ("[contact] rolling_friction = 0.0", "(0, 1]")),
    ('[contact]\nfriction = 0.3\n', ("unknown key 'friction' in [contact]", "rolling")),
    ('[grains]\nrestitution_model = "wet"\n',
     ("[grains] restitution_model has moved", "[contact] damping = 'wet'")),
    ('[grains]\nrolling_friction = 0.1\n',
     ("[grains] rolling_friction has moved", "[contact] rolling = 'sds'")),
    ('[grains]\npoisson_ratio = 0.3\n[contact]\nnormal = "picky"\n',
     ("[contact] normal = 'picky'", "poisson_ratio = 0.3 must be 0 for the picky model",
      "[grains] or [contact] key")),
])
def test_a_bad_contact_section_is_a_user_error_naming_the_key(tmp_path, capsys, text, says):
    """hybrid run with a wrong [contact] name or coefficient (or a key that moved there):
    exit 2 before anything runs, one message naming the key and what to write, no
    traceback; a coefficient a registered model refuses is named by that model."""
    register("normal", "picky")(PickyLinear)
    try:
        (tmp_path / "case.toml").write_text(text)
        code = main(["run", str(tmp_path / "case.toml"), "--out", str(tmp_path / "out"),
                     "--quiet"])
    finally:
        SUB_MODELS["normal"].unregister("picky")
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and not (tmp_path / "out").exists()
    for needle in says:
        assert needle in err, (needle, err)


@pytest.mark.parametrize("restitution", [0.3, 0.8])
def test_a_law_registered_here_gives_the_linear_spring_dashpots_collision(restitution):
    """Two grains of the case's law ([contact] normal = "linear") meet head on, no
    gravity: the restitution and contact time are the closed form's (module docstring),
    to 1e-3 at 2000 steps per contact (the dashpot's jump at first touch is O(dt))."""
    case = linear_case(restitution)
    law = material(case)
    assert isinstance(law.contact_model().normal, LinearNormal)
    k, m_eff, v = law.youngs_modulus * D, MASS / 2.0, 0.05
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
    raw["grains"].update(youngs_modulus=1.0e5)
    raw["contact"] = {"normal": "linear"}
    case = casefile.validate(raw)
    pos = make_bed(case)
    width = case.preparation.container_width
    # no contact carries more than the compression force and every grain's weight
    load = case.preparation.compression_force + 10 * MASS * case.scene.gravity
    overlap = load / (material(case).youngs_modulus * D)      # the softest contact's k = E d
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
            "s = Simulation(g, Material(3e7, 0.3, 0.5, 0.5, rolling='sds'), 1e-6)\n"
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
    laws = [Material(1e5, 0.3, 0.5, 0.5, normal="linear"), Material(3e7, 0.3, 0.5, 0.5)]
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
