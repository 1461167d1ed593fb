"""One registry per law family, options checked where they are constructed, one preset table.

* every law refuses a misspelt or out-of-range option with a message naming the option, the
  bad value and the allowed choices (no silent fall-through to a default law);
* a drag law registered here, in the test, and nowhere else, is a valid case-file choice and
  runs through hybrid.core.scene and hybrid.core.runner: a new law is one module plus one registration;
* the case file's error for an unknown law lists the registered names;
* a preset added to PRESETS alone is a valid [run] model and --models entry.
"""
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from dem.material import Material
from dem.normal import HertzNormal
from dem.submodels import SUB_MODELS
from dem.registry import Registry, UnknownLaw
from hybrid.core import case as casefile
from hybrid.forces import (ADDED_MASS_LAWS, DRAG_LAWS, FLUID_VELOCITY_SOURCES, PRESETS, AddedMass,
                           HydrodynamicDrag, Preset, StokesDrag, StokesletDisturbance,
                           UpdateClock, numbers_text)


@pytest.mark.parametrize("build,option,value,choices", [
    (lambda: AddedMass("zubr"), "law", "'zubr'", ("'none'", "'constant'", "'paper'", "'zuber'")),
    (lambda: AddedMass("Paper"), "law", "'Paper'", ("'paper'", "lower case")),
    (lambda: AddedMass("constant", -0.5), "coefficient", "-0.5", ("zero or positive",)),
    (lambda: AddedMass(max_solid_fraction=1.0), "max_solid_fraction", "1.0", ("(0, 1)",)),
    (lambda: HydrodynamicDrag(cd_form="dalavalle"), "cd_form", "'dalavalle'",
     ("'paper'", "'dallavalle'")),
    (lambda: HydrodynamicDrag(beta_log="log"), "beta_log", "'log'", ("'log10'", "'ln'")),
    (lambda: HydrodynamicDrag(reynolds_velocity="relativ"), "reynolds_velocity", "'relativ'",
     ("'particle'", "'relative'")),
    (lambda: HydrodynamicDrag(re_min=0.0), "re_min", "0.0", ("positive",)),
    (lambda: HydrodynamicDrag(min_voidage=1.5), "min_voidage", "1.5", ("(0, 1)",)),
    (lambda: StokesletDisturbance(kernel="RPY"), "kernel", "'RPY'", ("'oseen'", "'rpy'")),
    (lambda: StokesletDisturbance(solve="selfconsistent"), "solve", "'selfconsistent'",
     ("'lagged'", "'self-consistent'")),
    (lambda: StokesletDisturbance(zones="vi"), "zones", "'vi'", ("'i'", "'v'")),
    (lambda: StokesletDisturbance(operator="sparse"), "operator", "'sparse'",
     ("'auto'", "'dense'", "'matrix-free'")),
    (lambda: UpdateClock("adaptiv", 1e-3), "update clock", "'adaptiv'", ("'adaptive'", "'fixed'")),
    (lambda: Material(3e7, 0.6, 0.5, 0.5), "poisson_ratio", "0.6", ("[0, 0.5)",)),
    (lambda: Material(3e7, 0.3, 1.5, 0.5), "restitution", "1.5", ("(0, 1]",)),
    (lambda: Material(-3e7, 0.3, 0.5, 0.5), "youngs_modulus", "-30000000.0", ("positive",)),
    (lambda: DRAG_LAWS["stoke"], "drag law", "'stoke'", ("'hydrodynamic'", "'stokes'",
                                                         "did you mean 'stokes'")),
    (lambda: FLUID_VELOCITY_SOURCES["stokelet"], "fluid-velocity source", "'stokelet'",
     ("'none'", "'stokeslet'")),
    (lambda: Material(3e7, 0.3, 0.5, 0.5, normal="linear"), "contact law: normal", "'linear'",
     ("'hertz'",)),
    (lambda: Material(3e7, 0.3, 0.5, 0.5, rolling="sds", rolling_friction=0.0),
     "sds rolling model: rolling_friction", "0.0", ("positive", "rolling = 'none'")),
    (lambda: Material(3e7, 0.3, 0.5, -0.5), "mindlin tangential model: friction", "-0.5",
     ("zero or positive",)),
])
def test_law_refuses_a_bad_option_naming_it(build, option, value, choices):
    """Constructing a law (or looking one up) with a wrong option raises ValueError whose
    message holds the option's name, the value given and what is allowed."""
    with pytest.raises(ValueError) as info:
        build()
    msg = str(info.value)
    for needle in (option, value, *choices):
        assert needle in msg, (needle, msg)


def test_registry_names_are_exact_lower_case_and_registered_once():
    """A name is a lower-case word (case files spell it one way); a second law under a taken
    name is refused rather than replacing the first; unregister undoes register."""
    laws = Registry("test law")
    with pytest.raises(ValueError, match="lower-case"):
        laws.register("Stokes")
    laws.register("first")(int)
    with pytest.raises(ValueError, match="already registered"):
        laws.register("first")
    assert laws.names() == ("first",) and "first" in laws and laws["first"] is int
    laws.unregister("first")
    assert "first" not in laws and len(laws) == 0
    with pytest.raises(UnknownLaw, match="'first' is not one of"):
        laws["first"]


def test_each_family_holds_what_the_scene_builds():
    """The registries hold the laws the presets name, keyed by their case-file names."""
    assert DRAG_LAWS["hydrodynamic"] is HydrodynamicDrag and DRAG_LAWS["stokes"] is StokesDrag
    assert FLUID_VELOCITY_SOURCES["stokeslet"] is StokesletDisturbance
    assert SUB_MODELS["normal"]["hertz"] is HertzNormal
    for preset in PRESETS.values():
        assert preset.drag in DRAG_LAWS and preset.added_mass in ADDED_MASS_LAWS
        assert preset.disturbance in FLUID_VELOCITY_SOURCES


# -- a drag law registered in the test only ------------------------------------------------------
#: its resistance, in multiples of Stokes' 3 pi mu d
FAKE_FACTOR = 10.0


class TenfoldStokesDrag:
    """A linear drag ten times Stokes': c = 10 x 3 pi mu d (kg/s), independent of phi."""
    name = "tenfold-stokes"
    uses_solid_fraction = False

    @classmethod
    def from_case(cls, case):
        return cls()

    def resistance(self, vel, fluid_vel, phi, diameter, rho_f, mu, out):
        out[:] = FAKE_FACTOR * 3.0 * math.pi * mu * diameter

    def force(self, vel, fluid_vel, phi, diameter, rho_f, mu):
        c = FAKE_FACTOR * 3.0 * math.pi * mu * diameter
        return -c[:, None] * (vel - fluid_vel)


@pytest.fixture
def fake_drag():
    DRAG_LAWS.register(TenfoldStokesDrag.name)(TenfoldStokesDrag)
    try:
        yield TenfoldStokesDrag.name
    finally:
        DRAG_LAWS.unregister(TenfoldStokesDrag.name)


#: one 1 mm grain released 5 cm above the base; soft grains allow the long step
LONE_GRAIN = {"grains": {"count": 1, "youngs_modulus": 3.0e5},
              "scene": {"release_height": 0.05, "base_width": 0.02},
              "preparation": {"method": "lattice", "container_width": 0.005},
              "run": {"model": 5, "dt": 5.0e-5, "t_end": 0.1, "output_interval": 2.0e-3}}


def test_a_registered_drag_law_is_a_case_choice_and_runs(fake_drag):
    """[force_model] drag = "tenfold-stokes", registered here only, validates and runs through
    hybrid.core.scene and hybrid.core.runner.  With a linear drag c, no added mass and no disturbance
    (model 5's other parts), a grain released from rest falls as

        v(t) = -v_t (1 - exp(-t/tau)),   v_t = (m - m_f) g / c,   tau = m / c,

    here tau = 12 ms; the series' mean v_y must follow it at every row to 1e-5 of v_t (the
    implicit trapezoidal drag's error is ~ (dt/tau)^2 / 12 ~ 1e-6; measured 5e-7)."""
    from hybrid.core.runner import run_scene
    from hybrid.core.scene import make_bed
    raw = {k: dict(v) for k, v in LONE_GRAIN.items()} | {"force_model": {"drag": fake_drag}}
    case = casefile.validate(raw)
    result = run_scene(case, make_bed(case), show_progress=False, stop_when_settled=False)
    assert result.summary["force_model"].startswith(f"drag={fake_drag},")
    g, f = case.grains, case.fluid
    d = g.diameter
    m, m_f = g.density * math.pi / 6.0 * d ** 3, f.density * math.pi / 6.0 * d ** 3
    c = FAKE_FACTOR * 3.0 * math.pi * f.viscosity * d
    v_t, tau = (m - m_f) * case.scene.gravity / c, m / c
    t, vy = result.series[:, 0], result.series[:, 3]
    assert len(t) >= 40 and t[-1] > 8 * tau
    np.testing.assert_allclose(vy, -v_t * -np.expm1(-t / tau), rtol=0, atol=1e-5 * v_t)


def test_a_law_lacking_its_protocol_is_refused_naming_what_it_lacks():
    """A drag law without ``force`` is refused at registration (DragLaw); a source factory
    whose source lacks the clock and the checkpoint methods is refused where it is built
    (FluidVelocitySource), naming them; neither is left registered or built."""
    from hybrid.forces.source import build
    half = type("HalfDrag", (), {"name": "half", "uses_solid_fraction": False,
                                 "resistance": TenfoldStokesDrag.resistance,
                                 "from_case": TenfoldStokesDrag.from_case})
    with pytest.raises(TypeError, match=r"drag law 'half' .*lacks force: .*drag\.DragLaw"):
        DRAG_LAWS.register("half")(half)
    assert "half" not in DRAG_LAWS

    class Stateless:
        updates = 0

        def fluid_velocity(self, pos, vel, diameter, u_prev, resistance=None, impulse=None):
            return np.zeros_like(vel)

        def describe(self):
            return "stateless"

    FLUID_VELOCITY_SOURCES.register("stateless")(
        type("StatelessFactory", (), {"from_case": classmethod(lambda cls, case: Stateless())}))
    try:
        with pytest.raises(TypeError, match=r"'stateless' built Stateless, which lacks "
                                            r"from_state, mark, report, restore, schedule, "
                                            r"to_state"):
            build("stateless", casefile.defaults())
    finally:
        FLUID_VELOCITY_SOURCES.unregister("stateless")
    assert build("none", casefile.defaults()) is None


def test_advise_works_for_a_case_of_a_registered_drag_law(fake_drag):
    """hybrid advise for cases naming the drag law registered here (once a StopIteration).
    2D, a lone grain: the advice among the compositions of the paper's parts (docs/advise.md:
    the reference physics is theirs), whose dimension step is the lone sphere's.  3D, 40
    grains on a lattice with the law and nothing else (model 5's other parts): the dimension
    advice of that configuration, piloted in both dimensions (a small lattice: its cost is
    the pilots' ratio), says that no measured run stands in for its outcomes (the law is
    named, whether 3D is needed None, not "no") nor for the cost model; the reports render."""
    from hybrid.studies import advise_report
    from hybrid.studies.advise import CANDIDATES, advise, advise_3d, chosen_configuration
    from hybrid.core.scene import make_bed
    from scenes import LATTICE_40
    lone = casefile.validate({k: dict(v) for k, v in LONE_GRAIN.items()}
                             | {"force_model": {"drag": fake_drag}})
    advice = advise(lone, make_bed(lone), 0.05)
    assert chosen_configuration(advice) in CANDIDATES
    assert advice["dimension"]["outcomes"][0]["outcome"] == "terminal_speed"
    assert "dimension (2D against 3D)" in advise_report.text(advice)
    raw = tomllib.loads(LATTICE_40.format(base_width=0.02))
    raw["scene"]["dimension"] = 3
    raw |= {"run": {"model": 5, "dt": 5.0e-5, "t_end": 0.05, "output_interval": 4.0e-3},
            "force_model": {"drag": fake_drag}}
    case = casefile.validate(raw)
    advice = advise_3d(case, make_bed(case), 0.05)
    assert (advice["configuration"]["drag"], advice["configuration"]["disturbance"]) == (
        fake_drag, False)
    dim = advice["dimension"]
    assert (dim["grains_2d"], dim["grains_3d"]) == (10, 40)
    assert dim["needs_3d"] is None and dim["recommendation"] is None and dim["outcomes"] == []
    assert f"the {fake_drag} drag law" in dim["measured_on"]
    assert dim["cost"]["model"]["ratio"] is None
    assert dim["cost"]["ratio"] == pytest.approx(dim["cost"]["cost_3d"] / dim["cost"]["cost_2d"])
    text = advise_report.text_3d(advice)
    assert "whether 3D is needed is not known" in text and f"{fake_drag} drag law" in text
    assert "## Dimension" in advise_report.markdown_3d(advice)


def test_unknown_law_error_lists_the_registered_names(fake_drag):
    """The case file's error for drag = "x" names the key and every registered drag law, the
    one registered a moment ago included; once it is removed it is refused again."""
    with pytest.raises(casefile.CaseError) as info:
        casefile.validate({"force_model": {"drag": "x"}})
    msg = str(info.value)
    for needle in ("[force_model] drag", "'x'", "'preset'", "'hydrodynamic'", "'stokes'",
                   f"'{fake_drag}'"):
        assert needle in msg, (needle, msg)
    DRAG_LAWS.unregister(fake_drag)
    try:
        with pytest.raises(casefile.CaseError, match="drag"):
            casefile.validate({"force_model": {"drag": fake_drag}})
    finally:
        DRAG_LAWS.register(fake_drag)(TenfoldStokesDrag)


@pytest.mark.parametrize("section,key,value,names", [
    ("force_model", "drag", "Stokes", ("'hydrodynamic'", "'stokes'")),
    ("force_model", "added_mass", "zubr", ("'none'", "'constant'", "'paper'", "'zuber'")),
    ("force_model", "disturbance", "stokes", ("'none'", "'stokeslet'")),
    ("contact", "normal", "linear", ("'hertz'",)),
    ("contact", "rolling", "SDS", ("'none'", "'sds'")),
])
def test_case_file_refuses_an_unregistered_law(tmp_path, section, key, value, names):
    """Through the command line: exit 2, one message naming the key, the value and the
    registered names (names are exact: "Stokes" is not "stokes"), no traceback."""
    path = tmp_path / "case.toml"
    path.write_text(f'[{section}]\n{key} = "{value}"\n')
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "run", str(path), "--quiet"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    for needle in (f"[{section}] {key}", repr(value), *names):
        assert needle in proc.stderr, (needle, proc.stderr)
    assert not (tmp_path / "results").exists()


# -- the preset table ------------------------------------------------------------------------------
def test_a_preset_added_to_the_table_is_a_model_everywhere(monkeypatch):
    """Preset 7 (Stokes drag, Zuber's added mass, no disturbance) added to PRESETS alone: the
    case file accepts [run] model = 7 and builds those parts, --models reads it, and the
    model lists in messages grow to 1-7."""
    from hybrid.cli import _model_list
    from hybrid.core.scene import force_model
    with pytest.raises(casefile.CaseError, match="1 to 6"):
        casefile.validate({"run": {"model": 7}})
    monkeypatch.setitem(PRESETS, 7, Preset("stokes", "zuber", "none"))
    case = casefile.validate({"run": {"model": 7}})
    fm = force_model(case)
    assert (fm.drag.name, fm.added_mass.law, fm.disturbance) == ("stokes", "zuber", None)
    assert _model_list("1,7") == [1, 7]
    assert numbers_text() == "1-7"
    with pytest.raises(casefile.CaseError, match="1 to 7"):
        casefile.validate({"run": {"model": 8}})


def test_models_command_lists_presets_and_registered_laws():
    """hybrid models: one line per preset of PRESETS with its parts, then each law key with
    the names registered in its family."""
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "models"], capture_output=True,
                          text=True, timeout=120, cwd=Path(__file__).resolve().parents[1])
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for number, preset in PRESETS.items():
        line = next(ln for ln in lines if ln.startswith(f"model {number}:"))
        assert f"drag={preset.drag}" in line
    for (section, key), names in casefile.law_choices().items():
        assert f"  [{section}] {key}: {', '.join(names)}" in lines
