"""Case files (TOML): schema, defaults (the paper's scene) and validation with clear messages.

Every value has a default; a case file overrides what it names.  An unknown
key, a wrong type or a value out of range raises :class:`CaseError` whose
message names the field and the fix.

The choices of a law ([contact] normal, damping, tangential, rolling, [force_model] drag,
added_mass, disturbance) are the names registered in that law family's registry, read when
a value is checked, and [run] model's are the presets of PRESETS: a law or a
preset added there is a valid case-file value with no change here.  Names are
exact and lower case ("rpy", not "RPY").
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import textwrap
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable

from dem.bed import RELEASE_STATES
from dem.bed import PourProtocol as _POUR
from dem.material import Material as _LAW
from dem.material import sub_model_choices
from dem.submodels import KINDS, SUB_MODELS
from hybrid.core import discharge
from hybrid.errors import CaseError, OptionError
from hybrid.core.cloud_model import (ADDED_MASS_CHOICES, CLOUD_MODELS, ENTRAINMENT, ENTRAINMENT_RANGE,
                                     PLACEMENTS)
from hybrid.forces.added_mass import ADDED_MASS_LAWS
from hybrid.forces.added_mass import AddedMass as _ADDED_MASS
from hybrid.forces.disturbance import EVALUATIONS, KERNELS, SOLVES, WALLS, ZONE_SETTINGS
from hybrid.forces.disturbance import StokesletDisturbance as _STOKESLET
from hybrid.forces.drag import BETA_LOGS, CD_FORMS, DRAG_LAWS, REYNOLDS_VELOCITIES
from hybrid.forces.drag import HydrodynamicDrag as _HYDRO
from hybrid.forces.model import PRESETS, numbers_text, parts_of
from hybrid.forces.model import ForceModel as _FORCE_MODEL
from hybrid.forces.oseenlet import MAX_CUTOFF_TOLERANCE
from hybrid.forces.oseenlet import MIN_REYNOLDS as _MIN_REYNOLDS
from hybrid.forces.oseenlet import OseenletDisturbance as _OSEENLET
from hybrid.forces.solid_fraction import SELF_TERMS, WINDOWS
from hybrid.forces.solid_fraction import SolidFraction as _PHI
from hybrid.forces.source import FLUID_VELOCITY_SOURCES
from hybrid.forces.update_clock import CLOCKS


#: how the bed is let go ([scene] release)
RELEASES = ("instant", "sliding-panel")


#: the case-file keys whose value names a registered law, and the registry of each
LAW_KEYS = {**{("contact", kind): SUB_MODELS[kind] for kind in KINDS},
            ("force_model", "drag"): DRAG_LAWS,
            ("force_model", "added_mass"): ADDED_MASS_LAWS,
            ("force_model", "disturbance"): FLUID_VELOCITY_SOURCES,
            ("cloud_model", "model"): CLOUD_MODELS}


def law_choices() -> dict[tuple[str, str], tuple[str, ...]]:
    """The registered names of every law key, now (section, key) -> names."""
    return {key: sub_model_choices(key[1]) if key[0] == "contact" else registry.names()
            for key, registry in LAW_KEYS.items()}


@dataclass(frozen=True)
class Field:
    """The one declaration of a case key: its default, type, check, help and SI unit; the
    Case's attribute, the validation, ``hybrid keys`` and docs/case_keys.md all read it."""
    default: Any
    kind: type                     # float, int, str or bool
    check: Callable[[Any], bool] | None = None
    need: str | Callable[[], str] = ""     # what check demands, for the message (or its maker)
    help: str = ""
    unit: str = ""                 # SI unit of a number ("-": dimensionless); "" for a name

    @property
    def demand(self) -> str:
        """What the check demands, in words ("" for a kind alone)."""
        return self.need() if callable(self.need) else self.need

    @property
    def about(self) -> str:
        """The help with the unit, as messages show it: "grain diameter d (m)"."""
        return f"{self.help} ({self.unit})" if self.unit not in ("", "-") else self.help


def _positive(v): return v > 0
def _non_negative(v): return v >= 0


def _f(default, check=_positive, need="a positive number", help="", unit=""):
    return Field(default, float, check, need, help, unit)


def _c(default, options, help=""):
    """A string that is one of ``options``: a tuple, or a callable giving them when a value is
    checked (a registry's names, which grow as laws register)."""
    names = options if callable(options) else lambda: options
    return Field(default, str, lambda v: v in names(),
                 lambda: "one of " + ", ".join(map(repr, names())), help)


def _preset_or(registry):
    """"preset" (the part of the [run] model's preset) or a name registered in ``registry``."""
    return lambda: ("preset", *registry)


SCHEMA: dict[str, dict[str, Field]] = {
    "grains": {
        "count": Field(450, int, _positive, "a positive whole number", "number of grains", unit="-"),
        "diameter": _f(1.0e-3, help="grain diameter d", unit="m"),
        "density": _f(2400.0, help="grain density rho", unit="kg/m^3"),
        "youngs_modulus": _f(3.0e7, help="Young's modulus E", unit="Pa"),
        "poisson_ratio": _f(0.3, lambda v: 0 <= v < 0.5, "in [0, 0.5)", "Poisson's ratio nu", unit="-"),
        "restitution": _f(0.5, lambda v: 0.05 < v <= 1, "in (0.05, 1]",
                          "normal coefficient of restitution (sets alpha of Table 1)", unit="-"),
        "friction": _f(0.5, _non_negative, "zero or positive", "Coulomb friction mu^c", unit="-"),
    },
    # the contact law as sub-models by name, LAMMPS granular's way (docs/contact.md);
    # defaults: those of dem.material.Material (one home)
    "contact": {
        "normal": _c(_LAW.normal, lambda: sub_model_choices("normal"),
                     "normal contact model: 'hertz', Hertz's law (eq. 1)"),
        "damping": _c(_LAW.damping, lambda: sub_model_choices("damping"),
                      "damping model: 'tsuji', alpha from [grains] restitution for every "
                      "collision; 'wet', e = restitution x exp(-35/St) of the impact Stokes "
                      "number St (Legendre et al. 2005) with the [fluid] viscosity, no rebound "
                      "below critical_stokes"),
        "tangential": _c(_LAW.tangential, lambda: sub_model_choices("tangential"),
                         "tangential model: 'mindlin', Mindlin's spring with the Coulomb cap "
                         "of [grains] friction (eq. 2)"),
        "rolling": _c(_LAW.rolling, lambda: sub_model_choices("rolling"),
                      "rolling resistance: 'none', or 'sds' (LAMMPS 'rolling sds': the rolling "
                      "torque is at most rolling_friction |F_n| R_eff)"),
        "critical_stokes": _f(_LAW.critical_stokes, _non_negative, "zero or positive",
                              "impact Stokes number below which a wet collision does not "
                              "rebound (damping = 'wet')", unit="-"),
        "rolling_friction": _f(_LAW.rolling_friction, lambda v: 0 < v <= 1, "in (0, 1]",
                               "rolling friction mu_r of rolling = 'sds'", unit="-"),
    },
    "fluid": {
        "density": _f(1030.0, help="fluid density rho_f", unit="kg/m^3"),
        "viscosity": _f(1.08e-3, help="dynamic viscosity mu", unit="Pa s"),
    },
    "scene": {
        "dimension": Field(2, int, lambda v: v in (2, 3), "2 or 3",
                           "2: grains move in the x-y plane (the paper's scene); 3: in x, y, z "
                           "(y up), poured into a square container, on a square base", unit="-"),
        "gravity": _f(9.81, help="gravitational acceleration g, acting along -y", unit="m/s^2"),
        "release_height": _f(0.1, _non_negative, "zero or positive",
                             "gap between the bed's lowest grain and the top of the base", unit="m"),
        "base_grain_diameter": _f(2.0e-3, help="diameter of the fixed base grains", unit="m"),
        "base_width": _f(0.8, help="width of the bumpy base, centred on the release axis ("
                         "in 3D the side of a square base)", unit="m"),
        "release": _c("instant", RELEASES, "'instant': every grain free at t = 0; "
                      "'sliding-panel': the bed rests on a panel withdrawn along +x at "
                      "panel_speed, each grain falling once the panel's edge has passed it "
                      "(the experiment's release; docs/release.md)"),
        "panel_speed": _f(0.5, help="speed of the withdrawn panel with release = "
                          "'sliding-panel' (a hand-pulled panel, 0.5-1 m/s)", unit="m/s"),
    },
    "preparation": {
        "method": _c("pour", ("pour", "lattice"),
                     "'pour': the protocol of Fig. 4; 'lattice': a hex-packed column, no settling"),
        "seed": Field(1, int, _non_negative, "a whole number >= 0", "random seed of the bed's preparation (the pour)", unit="-"),
        "lattice_spacing": _f(1.0, lambda v: v >= 1.0, "at least 1 (touching grains)",
                              "centre distance of the 'lattice' bed in grain diameters; above 1 "
                              "a dilute cloud", unit="d"),
        "container_width": _f(_POUR.container_width, help="width of the preparation container (in 3D its "
                              "width in x and in z)", unit="m"),
        "container_height": _f(_POUR.container_height, help="height of the container the grains are poured into", unit="m"),
        "wall_grain_count": Field(_POUR.wall_grain_count, int, _positive, "a positive whole number",
                                  "grains across the rigid compression wall (in 3D a square "
                                  "grid of this many per side)", unit="-"),
        "wall_grain_diameter": _f(_POUR.wall_grain_diameter, help="diameter of the wall grains", unit="m"),
        "compression_force": _f(_POUR.compression_force, help="force on the wall that ends compression", unit="N"),
        "wall_speed": _f(_POUR.wall_speed, help="speed of the descending compression wall", unit="m/s"),
        "settle_speed": _f(_POUR.settle_speed, help="settled when every grain is slower than this", unit="m/s"),
        "max_settle_time": _f(_POUR.max_settle_time, help="give up settling after this much simulated time", unit="s"),
        "release_state": _c(_POUR.release_state, RELEASE_STATES, "the pour's bed as stored: 'pressed' "
                            "(resettled under the stopped compression lid) or 'relaxed' (the "
                            "lid lifted off, resettled under gravity alone; docs/release.md)"),
    },
    "run": {
        "model": Field(4, int, lambda v: v in PRESETS,
                       lambda: numbers_text(through=" to ") + " (paper Table 2)", "force model", unit="-"),
        "dt": _f(5.0e-6, help="time step", unit="s"),
        "t_end": _f(5.0, help="simulated time at which the run stops if not settled", unit="s"),
        "output_interval": _f(2.0e-3, help="time between rows of the time series", unit="s"),
        "frame_interval": _f(0.01, help="time between frames for VTK and snapshots", unit="s"),
        "coupling_steps": Field(10, int, _positive, "a positive whole number",
                                "steps between refreshes of the fluid forces", unit="-"),
        "settle_speed": _f(5.0e-3, help="T2 criterion: every grain slower than this", unit="m/s"),
        "settle_hold": _f(0.02, help="T2 criterion: for at least this long", unit="s"),
    },
    "force_model": {
        "drag": _c("preset", _preset_or(DRAG_LAWS), "drag law (eqs. 8 or 16)"),
        "added_mass": _c("preset", _preset_or(ADDED_MASS_LAWS), "added-mass law"),
        "added_mass_coefficient": _f(_ADDED_MASS.coefficient, _non_negative, "zero or positive",
                                     "C_m of the 'constant' law", unit="-"),
        "disturbance": _c("preset", _preset_or(FLUID_VELOCITY_SOURCES),
                          "neighbour disturbance: the fluid-velocity source"),
        "drag_weight": _f(_FORCE_MODEL.drag_weight, help="factor on the drag force (paper sect. 5.2)", unit="-"),
        "solid_fraction_self": _c(_PHI.self_term, SELF_TERMS, "whether a grain counts in its own "
                                  "eq. 3 window ('include': eq. 3 as written)"),
        "solid_fraction_window": _c(_PHI.window, WINDOWS, "'box': eq. 3's window, a grain counts "
                                    "by its centre; 'smooth': by the area of its disc inside"),
    },
    "drag": {
        "cd_form": _c(_HYDRO.cd_form, CD_FORMS, "eq. 6 as printed, or Dallavalle's squared form"),
        "beta_log": _c(_HYDRO.beta_log, BETA_LOGS, "logarithm in eq. 9"),
        "reynolds_velocity": _c(_HYDRO.reynolds_velocity, REYNOLDS_VELOCITIES, "velocity in Re, eq. 7"),
        "re_min": _f(_HYDRO.re_min, help="floor of Re, so that Re -> 0 stays finite", unit="-"),
        "min_voidage": _f(_HYDRO.min_voidage, lambda v: 0 < v < 1, "in (0, 1)", "floor of eps = 1 - phi", unit="-"),
    },
    "reference": {
        "cell_size": _f(2.5e-3, help="grid spacing of the resolved reference fluid", unit="m"),
        "dt": _f(1.0e-3, help="time step of the reference fluid; the DEM is sub-cycled", unit="s"),
        "height": _f(0.16, help="height of the fluid domain above the base; the width is "
                               "[scene] base_width", unit="m"),
        "top": _c("free-slip", ("free-slip", "no-slip"), "condition at the top of the fluid"),
        "grain_depth": _f(1.0e-3, help="out-of-plane depth over which a grain's force spreads "
                                       "in the 2D fluid; one grain diameter", unit="m"),
        # the Navier-Stokes reference (hybrid.core.ns_reference; docs/navier_stokes_reference.md)
        "physics": _c("auto", ("auto", "stokes", "navier-stokes"), "the reference fluid's "
                      "equations: 'stokes' (unsteady Stokes/Brinkman, 2D), 'navier-stokes' "
                      "(volume-averaged, 2D and 3D), 'auto' (Navier-Stokes where the lone "
                      "grain's Reynolds number exceeds 1)"),
        "cfl": _f(0.5, lambda v: 0 < v <= 1, "in (0, 1]", "Courant number of the "
                  "Navier-Stokes fluid step; the step is at most [reference] dt", unit="-"),
        "tank_x": _f(0.43, help="3D: the tank's length along x, centred on the release "
                                "axis (the paper's tank, 0.43 m)", unit="m"),
        "tank_z": _f(0.195, help="3D: the tank's breadth along z, centred on the release "
                                 "axis (the paper's tank, 0.195 m)", unit="m"),
        "water_depth": _f(0.145, help="3D: the water's depth above the base, the surface "
                                      "a free-slip lid (the paper's 0.145 m)", unit="m"),
    },
    # a continuous discharge (hybrid.core.discharge; docs/discharge.md)
    "source": {
        "rate": _f(0.0, _non_negative, "zero or positive", "mass rate of the discharge (of "
                   "the grains' sphere mass; in 2D also kg/s per d of depth); 0: no source, the "
                   "prepared bed is released", unit="kg/s"),
        "duration": _f(1.0, help="time the source delivers for, from t = 0", unit="s"),
        "x": _f(0.0, None, "a number", "x of the opening's centre", unit="m"),
        "z": _f(0.0, None, "a number", "z of the opening's centre in 3D", unit="m"),
        "height": _f(0.1, help="height of the opening above the base's top", unit="m"),
        "width": _f(0.01, help="width of the opening (in 3D the diameter of a round pipe)", unit="m"),
        "exit_speed": _f(0.0, _non_negative, "zero or positive", "downward speed of a grain "
                         "entering; 0: the lone grain's terminal speed under the run's "
                         "force model", unit="m/s"),
        "seed": Field(1, int, _non_negative, "a whole number, zero or more",
                      "seed of the grains' positions in the opening", unit="-"),
    },
    # the cloud-level integral model of hybrid cloud and hybrid advise's zeroth fidelity
    # (hybrid.core.cloud_model; docs/cloud_model.md)
    "cloud_model": {
        "model": _c("thermal", CLOUD_MODELS.names, "cloud-level model: 'thermal', the "
                    "entraining thermal of Morton, Taylor & Turner 1956 as Bush, Thurber & "
                    "Blanchette 2003 apply it to particle clouds"),
        "entrainment": _f(ENTRAINMENT, lambda v: 0 <= v < 1, "in [0, 1)",
                          f"entrainment coefficient alpha = dr/dz of the thermal; "
                          f"{ENTRAINMENT}: particle clouds, Bush et al. 2003 (measured "
                          f"{ENTRAINMENT_RANGE[0]}-{ENTRAINMENT_RANGE[1]}); 0: no entrainment", unit="-"),
        "added_mass": _c("potential", ADDED_MASS_CHOICES, "added mass of the thermal: "
                         "'potential' (k = 1/2 for the 3D sphere, 1 for the 2D cylinder; Lamb "
                         "1932) or 'none'"),
        "placement": _c("centroid", PLACEMENTS, "where the equivalent sphere (cylinder) of the "
                        "bed starts: its centre at the bed's centroid, or its front at the "
                        "bed's lowest grain"),
    },
    # defaults: those of StokesletDisturbance (one home)
    "disturbance": {
        "kernel": _c(_STOKESLET.kernel, KERNELS, "'oseen' (eq. 14) or Rotne-Prager-Yamakawa"),
        "solve": _c(_STOKESLET.solve, SOLVES, "'lagged' (the paper's literal update) or "
                    "'self-consistent' ((I + W) u = W v)"),
        "zones": _c(_STOKESLET.zones, tuple(ZONE_SETTINGS), "mirror/real zones, Table 6"),
        "wall": _c(_STOKESLET.wall, WALLS, "images of the base: 'mirror' (the paper's, appendix "
                   "A) or 'blake' (Blake's no-slip image; Rotne-Prager-Blake with kernel 'rpy')"),
        "clock": _c(_STOKESLET.clock, CLOCKS, "'adaptive': the update interval follows "
                    "hold_tolerance; 'fixed': an update every interval"),
        "interval": _f(_STOKESLET.interval, help="simulated time between disturbance updates with "
                       "the fixed clock; the first interval of the adaptive clock", unit="s"),
        "hold_tolerance": _f(_STOKESLET.hold_tolerance, lambda v: 0 < v < 1, "in (0, 1)",
                             "error that holding u between updates may put into the grains' "
                             "velocities, relative to their speeds, per interval (adaptive clock; "
                             "docs/stokeslet.md)", unit="-"),
        "tolerance": _f(_STOKESLET.tolerance, lambda v: 0 <= v < 1, "in [0, 1)",
                        "relative residual of the self-consistent solve; 0: follow the error "
                        "budget (3e-3 x hold_tolerance with the adaptive clock, 1e-5 with the "
                        "fixed one)", unit="-"),
        "evaluation": _c(_STOKESLET.evaluation, EVALUATIONS, "how the sum over all grains is "
                         "made without a dense W: 'direct' (all pairs), 'single' (all pairs in "
                         "single precision), 'fmm' (fast multipole); 'single' and 'fmm' with "
                         "wall = 'mirror' only; 'auto' (FMM from the measured crossover on, "
                         "single precision below it where the tolerance allows; docs/scale.md)"),
        "fmm_precision": _f(_STOKESLET.fmm_precision, lambda v: 0 <= v < 1, "in [0, 1)",
                            "relative precision requested of the FMM; 0: a tenth of the solve "
                            "tolerance", unit="-"),
    },
    # defaults: those of OseenletDisturbance (one home); docs/oseenlet.md
    "oseenlet": {
        "cutoff_tolerance": _f(_OSEENLET.cutoff_tolerance,
                               lambda v: 0 <= v <= MAX_CUTOFF_TOLERANCE,
                               f"in [0, {MAX_CUTOFF_TOLERANCE}]",
                               "disturbance = 'oseenlet': pairs whose kernel is below this "
                               "fraction of the self term are dropped (a slow source's: x "
                               "settle_speed/|its velocity|); 0: every pair summed", unit="-"),
        "min_reynolds": _f(_MIN_REYNOLDS, _non_negative, "zero or positive",
                           "disturbance = 'oseenlet': floor of each grain's kernel Reynolds "
                           "number, so that the lagged update contracts near rest "
                           "(docs/oseenlet.md); 0: none", unit="-"),
    },
}

#: [disturbance] keys that the Oseenlet superposition has no use for (a matrix-free cut-off
#: sum with the paper's mirror wall): a value other than the default is refused
OSEENLET_UNUSED = ("wall", "evaluation", "fmm_precision")


#: most steps in one output interval ([run] output_interval / dt): a run shows progress and
#: stops on Ctrl-C only at output boundaries, and 1e9 steps take hours even for the 40-grain
#: test scene (~1e5 steps/s); a smaller dt is a typo (dt = 1e-300 would never reach one)
MAX_STEPS_PER_OUTPUT = 10**9
#: most steps to [run] t_end: the step counter is a 64-bit integer
MAX_STEPS = 2**62
#: the area fraction at which a random pour of equal disks jams (random sequential addition,
#: 0.547: Feder, J. Theor. Biol. 87, 1980); no pour into the container can hold more grains
POUR_JAMMING_FRACTION = 0.547
#: the volume fraction at which a random pour of equal spheres jams (random sequential
#: addition, 0.384: Torquato, Uche & Stillinger, Phys. Rev. E 74, 2006): the 3D pour's limit
POUR_JAMMING_FRACTION_3D = 0.384


def _type_name(kind: type) -> str:
    return {float: "a number", int: "a whole number", str: "a string", bool: "true or false"}[kind]


def _coerce(section: str, key: str, value: Any, fld: Field, option: str | None = None) -> Any:
    """``value`` checked against ``fld``: its type, finiteness and range.  The message names
    the case-file field, or ``option`` (e.g. "--t-end", OptionError) when the value came from
    the command line."""
    where, error = (f"[{section}] {key} = {value!r}", CaseError) if option is None else (
        f"{option} {value!r}", OptionError)
    example = f"{key} = {fld.default!r}" if option is None else f"{option} {fld.default!r}"
    ok = (isinstance(value, bool) if fld.kind is bool else
          isinstance(value, (int, float)) and not isinstance(value, bool) if fld.kind is float else
          isinstance(value, int) and not isinstance(value, bool) if fld.kind is int else
          isinstance(value, str))
    if not ok:
        raise error(f"{where} has the wrong type: it must be {_type_name(fld.kind)} "
                    f"({fld.about}). Example: {example}.")
    if fld.kind is float:
        value = float(value)
        if not math.isfinite(value):
            raise error(f"{where} must be a finite number ({fld.about}). Example: {example}.")
    if fld.check is not None and not fld.check(value):
        raise error(f"{where} is out of range: it must be {fld.demand} ({fld.about}). "
                    f"The default is {fld.default!r}.")
    return value


#: keys that became [contact] keys (the contact law as named sub-models), and what to write
MOVED = {("grains", "contact_law"): "[contact] normal = 'hertz' (the sub-models of each kind: "
                                    "normal, damping, tangential, rolling)",
         ("grains", "restitution_model"): "[contact] damping = 'wet' ('dry' is the default "
                                          "damping = 'tsuji')",
         ("grains", "critical_stokes"): "[contact] critical_stokes",
         ("grains", "rolling_friction"): "[contact] rolling = 'sds' and [contact] "
                                         "rolling_friction (0, no rolling resistance, is the "
                                         "default rolling = 'none')"}


def defaults() -> dict[str, dict[str, Any]]:
    """The declared defaults as a plain dict of sections, the raw form a case file has (to
    edit before validate; a Case of them is ``validate({})``)."""
    return {s: {k: f.default for k, f in fields.items()} for s, fields in SCHEMA.items()}


# -- the case object ---------------------------------------------------------------------------
class Section:
    """Base of a case section: a frozen dataclass whose fields are SCHEMA[section]'s keys,
    typed with their kind and defaulting to their declared default (generated below)."""
    __slots__ = ()

    def to_dict(self) -> dict[str, Any]:
        """The section as a plain dict, in declaration order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def __getitem__(self, key: str) -> Any:
        """``section["key"]``: the scripts' spelling (hybrid.case), the same as the attribute."""
        return getattr(self, key)


class _CaseMethods:
    """What a Case does beside holding its sections (the Case class is generated below)."""
    __slots__ = ()

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The case as a plain dict of sections in declaration order: case.json, checkpoints
        and every cache key are made of it."""
        return {s: getattr(self, s).to_dict() for s in SCHEMA}

    def value(self, section: str, key: str) -> Any:
        """The value of [section] key named by strings (a sweep's "section.key"); CaseError
        naming the nearest known one if there is none."""
        _known(section, key)
        return getattr(getattr(self, section), key)

    def __getitem__(self, section: str) -> Section:
        """``case["run"]["dt"]``: the spelling of scripts outside the project (the LAMMPS peers,
        hybrid.case); hybrid's own code reads attributes."""
        return getattr(self, section)

    @classmethod
    def from_dict(cls, stored: dict[str, dict[str, Any]]) -> "Case":
        """The case of a ``to_dict()`` (case.json, a checkpoint, a sweep record), checked
        again as a case file is (every key is there, [grains] count too)."""
        return _build(stored, stored=True)

    def replace(self, changes: dict[str, dict[str, Any]], option: str | None = None) -> "Case":
        """A new case with ``changes`` ({section: {key: value}}) over this one's values, each
        checked as the case file's and the whole case again; ``option`` (e.g. "--t-end") is
        the command-line flag the values came from, named in the message (OptionError)."""
        draft = _draft(self.to_dict())
        for section, table in changes.items():
            for key, value in table.items():
                _known(section, key)
                setattr(getattr(draft, section), key,
                        _coerce(section, key, value, SCHEMA[section][key], option))
        try:
            _check_consistency(draft)
        except CaseError as exc:
            if option is None:
                raise
            shown = next(iter(next(iter(changes.values())).values()))
            raise OptionError(f"{option} {shown!r}: {exc}") from None
        return _freeze(draft)


def _class_name(section: str) -> str:
    return "".join(w.title() for w in section.split("_")) + "Section"


def _section_class(section: str) -> type:
    cls = dataclasses.make_dataclass(
        _class_name(section),
        [(k, f.kind, dataclasses.field(default=f.default)) for k, f in SCHEMA[section].items()],
        bases=(Section,), frozen=True, slots=True)
    cls.__module__ = __name__
    cls.__doc__ = f"[{section}] of a case file (hybrid keys {section}; docs/case_keys.md)."
    return cls


#: the frozen section classes by section name, made from SCHEMA
SECTIONS: dict[str, type] = {s: _section_class(s) for s in SCHEMA}
globals().update({cls.__name__: cls for cls in SECTIONS.values()})      # so that they pickle

Case = dataclasses.make_dataclass("Case", list(SECTIONS.items()), bases=(_CaseMethods,),
                                  frozen=True, slots=True)
Case.__module__ = __name__
Case.__doc__ = """A validated case: frozen, one attribute per section (``case.grains.diameter``),
each section a frozen dataclass of its declared keys.  Made by validate / load / from_dict,
never by hand; a changed case is ``case.replace({"grains": {"count": 10}})``, checked again."""


def _draft(table: dict[str, dict[str, Any]]) -> SimpleNamespace:
    """A mutable case being checked: a namespace of section namespaces (attribute access as
    the Case has, so the checks and the laws they call read it alike)."""
    return SimpleNamespace(**{s: SimpleNamespace(**table[s]) for s in SCHEMA})


def _freeze(draft: SimpleNamespace) -> Case:
    return Case(**{s: SECTIONS[s](**vars(getattr(draft, s))) for s in SCHEMA})


def _known(section: str, key: str | None = None) -> None:
    """Refuse an unknown section (or key in it), naming the nearest known one."""
    if section not in SCHEMA:
        near = difflib.get_close_matches(section, SCHEMA, n=1)
        hint = f" Did you mean [{near[0]}]?" if near else ""
        raise CaseError(f"unknown section [{section}].{hint} Known sections: "
                        + ", ".join(f"[{s}]" for s in SCHEMA) + ".")
    fields = SCHEMA[section]
    if key is not None and key not in fields:
        near = difflib.get_close_matches(key, fields, n=1)
        hint = f" Did you mean '{near[0]}'?" if near else ""
        raise CaseError(f"unknown key '{key}' in [{section}].{hint} Known keys: "
                        + ", ".join(fields) + ".")


def validate(raw: dict[str, Any]) -> Case:
    """The Case of ``raw`` (parsed TOML) merged over the defaults, checking every key, type
    and range."""
    return _build(raw)


def _build(raw: dict[str, Any], stored: bool = False) -> Case:
    """``stored``: ``raw`` is a whole case's to_dict(), whose [grains] count a [source] set."""
    table = defaults()
    for section, values in raw.items():
        _known(section)
        if not isinstance(values, dict):
            raise CaseError(f"'{section}' must be a table: write it as [{section}] followed by "
                            f"key = value lines.")
        for key, value in values.items():
            if (section, key) in MOVED:
                raise CaseError(f"[{section}] {key} has moved: write {MOVED[section, key]} "
                                f"(docs/contact.md).")
            _known(section, key)
            table[section][key] = _coerce(section, key, value, SCHEMA[section][key])
    case = _draft(table)
    if not stored and discharge.active(case) and "count" in raw.get("grains", {}):
        raise CaseError(f"[grains] count = {raw['grains']['count']} is given with a [source]: the "
                        f"source sets the run's grains (rate x duration / grain mass). Remove "
                        f"count, or the [source] section.")
    _check_consistency(case)
    _check_contact(case)
    return _freeze(case)


def _check_contact(case: SimpleNamespace) -> None:
    """The contact law of [contact] built as a run builds it, on a draft (_draft) of the
    case: a sub-model refuses a coefficient the schema lets through (a registered model's
    own range) as a CaseError."""
    try:
        _LAW.from_case(case)
    except ValueError as exc:
        models = ", ".join(f"{kind} = {getattr(case.contact, kind)!r}" for kind in KINDS)
        raise CaseError(f"the contact law of [contact] {models} refuses the case: {exc}. "
                        f"Each coefficient is the [grains] or [contact] key of its name "
                        f"(docs/contact.md).") from None


def _check_consistency(case: SimpleNamespace) -> None:
    """The checks across keys, on a draft (_draft) of the case."""
    g, f, p, r = case.grains, case.fluid, case.preparation, case.run
    if f.density >= g.density:
        raise CaseError(f"[fluid] density = {f.density} is not below [grains] density = "
                        f"{g.density}: the grains would not sink. Lower the fluid density or "
                        f"raise the grain density.")
    if p.method == "pour" and p.container_width < 2 * g.diameter:
        raise CaseError(f"[preparation] container_width = {p.container_width} m is narrower "
                        f"than two grains (d = {g.diameter} m); widen it.")
    ds = case.disturbance
    if ds.clock == "fixed" and ds.hold_tolerance != SCHEMA["disturbance"]["hold_tolerance"].default:
        raise CaseError(f"[disturbance] hold_tolerance = {ds.hold_tolerance} is set, but clock = "
                        f"\"fixed\" updates every interval = {ds.interval} s whatever the error; "
                        f"remove hold_tolerance or set clock = \"adaptive\".")
    if ds.evaluation in ("single", "fmm") and ds.wall != "mirror":
        raise CaseError(f"[disturbance] evaluation = \"{ds.evaluation}\" sums the mirror wall's images, and "
                        f"wall = \"{ds.wall}\" is set: Blake's image system keeps the direct "
                        f"sum. Set evaluation = \"auto\" (or \"direct\"), or wall = \"mirror\".")
    _check_oseenlet(case)
    if r.output_interval < r.dt:
        raise CaseError(f"[run] output_interval = {r.output_interval} s is shorter than the time "
                        f"step dt = {r.dt} s; make it at least dt.")
    if r.t_end < r.dt:
        raise CaseError(f"[run] t_end = {r.t_end} s is shorter than one time step dt = "
                        f"{r.dt} s, so the run would do nothing; make it at least dt.")
    if r.output_interval / r.dt > MAX_STEPS_PER_OUTPUT or r.t_end / r.dt > MAX_STEPS:
        raise CaseError(f"[run] dt = {r.dt} s makes one output interval ({r.output_interval} "
                        f"s) {r.output_interval / r.dt:.3g} steps and t_end "
                        f"{r.t_end / r.dt:.3g} steps; at most {MAX_STEPS_PER_OUTPUT:.0e} "
                        f"steps per output interval (the run would never report or stop on "
                        f"Ctrl-C). Use the paper's dt = {SCHEMA['run']['dt'].default} s or "
                        f"shorten [run] output_interval.")
    if discharge.active(case) and case.scene.release != "instant":
        raise CaseError(f"[scene] release = \"{case.scene.release}\" lets a bed go, and "
                        f"this case has a [source], whose grains enter through its opening; "
                        f"remove release, or the [source] section.")
    if discharge.active(case):           # no bed is prepared: the source's grains enter
        _check_source(case)
    else:
        _check_pour_fits(g, p, case.scene.dimension)


def _check_oseenlet(case: SimpleNamespace) -> None:
    """The Oseenlet superposition: the plane scene, and no [disturbance] key it would ignore."""
    if parts_of(case.run.model, case.force_model).disturbance != "oseenlet":
        return
    if case.scene.dimension != 2:
        raise CaseError(f"[force_model] disturbance = \"oseenlet\" is written for the plane scene, "
                        f"and [scene] dimension = {case.scene.dimension}; set dimension = 2, "
                        f"or disturbance = \"stokeslet\" in 3D.")
    ds = case.disturbance
    if ds.solve == "self-consistent" and case.drag.reynolds_velocity != "particle":
        raise CaseError(f"[drag] reynolds_velocity = \"{case.drag.reynolds_velocity}\" with "
                        f"disturbance = \"oseenlet\" and [disturbance] solve = \"self-consistent\": "
                        f"with the slip the Oseenlet's kernel depends on u and the solve is not "
                        f"linear. Set reynolds_velocity = \"particle\" or solve = \"lagged\".")
    for key in OSEENLET_UNUSED:
        default = SCHEMA["disturbance"][key].default
        if getattr(ds, key) != default:
            raise CaseError(f"[disturbance] {key} = {getattr(ds, key)!r} is set, but disturbance = "
                            f"\"oseenlet\" has no use for it (a matrix-free sum with the paper's "
                            f"mirror wall, cut off by [oseenlet] cutoff_tolerance; "
                            f"docs/oseenlet.md). Remove {key}, or use disturbance = "
                            f"\"stokeslet\".")


def _check_source(case: SimpleNamespace) -> None:
    """A [source]'s opening inside the scene, a model it supports; the run's grain count is
    the source's (set here: [grains] count is not given with a source)."""
    src, g, r = case.source, case.grains, case.run
    d = g.diameter
    if src.width < d:
        raise CaseError(f"[source] width = {src.width} m is narrower than a grain (d = {d} m); "
                        f"widen the opening.")
    if src.height < d:
        raise CaseError(f"[source] height = {src.height} m puts the opening within a grain of "
                        f"the base (d = {d} m); raise it.")
    half = 0.5 * case.scene.base_width
    axes = ("x", "z") if case.scene.dimension == 3 else ("x",)
    for axis in axes:                    # in 3D the disc lies within the square base patch
        if abs(getattr(src, axis)) + 0.5 * src.width > half:
            raise CaseError(f"[source] {axis} = {getattr(src, axis)} m and width = {src.width} m put "
                            f"the opening beyond the base (|{axis}| up to {half} m); move it in "
                            f"or raise [scene] base_width.")
    count = discharge.grain_count(case)
    if count < 1:
        raise CaseError(f"[source] rate = {src.rate} kg/s for duration = {src.duration} s "
                        f"delivers {src.rate * src.duration:.3g} kg, less than one grain "
                        f"({discharge.grain_mass(case):.3g} kg); raise the rate or the duration.")
    disturbance = parts_of(r.model, case.force_model).disturbance
    if disturbance != "none":
        raise CaseError(discharge.disturbance_refusal(r.model, disturbance))
    g.count = count


def _check_pour_fits(g: SimpleNamespace, p: SimpleNamespace, dimension: int) -> None:
    """Refuse a pour of more grains than the container can hold (POUR_JAMMING_FRACTION, in 3D
    POUR_JAMMING_FRACTION_3D)."""
    if p.method != "pour":
        return
    w, h = p.container_width, p.container_height
    if dimension == 2:
        fraction = g.count * math.pi / 4.0 * g.diameter ** 2 / (w * h)
        jam, box, what = POUR_JAMMING_FRACTION, f"{w} x {h} m", "area"
        packing = "disks"
    else:
        fraction = g.count * math.pi / 6.0 * g.diameter ** 3 / (w * w * h)
        jam, box, what = POUR_JAMMING_FRACTION_3D, f"{w} x {w} x {h} m", "volume"
        packing = "spheres"
    if fraction > jam:
        need = h * fraction / jam
        raise CaseError(f"[grains] count = {g.count} grains of diameter {g.diameter} m "
                        f"would cover {fraction:.3g} times the {what} of the "
                        f"{box} container; a random "
                        f"pour jams at {jam} of it (random sequential packing "
                        f"of {packing}). Lower "
                        f"the count, or raise [preparation] container_height to at least "
                        f"{need:.3g} m (or container_width).")


# -- the key table (docs/case_keys.md, hybrid keys), from the declarations -------------------------
#: the command that writes docs/case_keys.md anew
KEYS_DOC_COMMAND = "python -m hybrid.cli keys --markdown > docs/case_keys.md"


def toml_value(value: Any) -> str:
    """A key's value as a case file (TOML) writes it: true/false, a quoted string, a number."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def keys_markdown() -> str:
    """docs/case_keys.md: every case key, section by section, with its default, SI unit,
    what it must be and its help, as SCHEMA declares them."""
    def cell(text: str) -> str:                 # a table cell: "|" escaped
        return text.replace("|", "\\|")
    out = ["# Case-file keys", "",
           "Every key of a case file (TOML), as `hybrid/core/case.py` declares it: default, SI unit "
           "(`-`: dimensionless; `d`: grain diameters), what a value must be, and what it means. "
           "A case file names only what it changes; `hybrid keys` prints the same table.", "",
           f"Generated from the declarations: `{KEYS_DOC_COMMAND}` (a test checks that this file "
           f"is current).", ""]
    for section, fields in SCHEMA.items():
        out += [f"## [{section}]", "", "| key | default | unit | must be | meaning |",
                "|---|---|---|---|---|"]
        for key, fld in fields.items():
            must = fld.demand or _type_name(fld.kind)
            out.append(f"| `{key}` | `{toml_value(fld.default)}` | {fld.unit} | {cell(must)} | "
                       f"{cell(fld.help)} |")
        out.append("")
    return "\n".join(out)


def keys_text(section: str | None = None, width: int = 100) -> str:
    """The key table as plain text for the terminal, lines of at most ``width`` characters
    (hybrid keys [SECTION]; "grains" or "[grains]")."""
    if section is not None:
        section = section.strip("[]")
        _known(section)
    lines = []
    for name, fields in SCHEMA.items():
        if section is not None and name != section:
            continue
        lines.append(f"[{name}]")
        for key, fld in fields.items():
            unit = f" {fld.unit}" if fld.unit not in ("", "-") else ""
            head = f"  {key} = {toml_value(fld.default)}{unit}"
            body = fld.help + (f" (must be {fld.demand})" if fld.demand else "")
            lines.append(head)
            lines += textwrap.wrap(body, width, initial_indent=" " * 6,
                                   subsequent_indent=" " * 6)
        lines.append("")
    return "\n".join(lines)


def option_help(section: str, key: str) -> str:
    """The --help text of a command-line option that stands for [section] key: the key's
    declared help and unit (argparse's % escaped)."""
    fld = SCHEMA[section][key]
    return f"{fld.about}, instead of the case's [{section}] {key}".replace("%", "%%")


def check_option(section: str, key: str, value: Any, option: str) -> Any:
    """``value`` of command-line ``option`` checked as the case file's [section] key is
    (OptionError naming the option)."""
    return _coerce(section, key, value, SCHEMA[section][key], option)


def load(path: str | Path) -> Case:
    """Read and validate a case file (UTF-8 TOML)."""
    path = Path(path)
    if path.is_dir():
        raise CaseError(f"case file '{path}' is a folder. Give the path of a TOML case file in "
                        f"it, e.g. cases/paper.toml.")
    if not path.is_file():
        raise CaseError(f"case file '{path}' does not exist. Give the path of a TOML case "
                        f"file, e.g. cases/paper.toml.")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CaseError(f"case file '{path}' is not UTF-8 text (byte {exc.start} is "
                        f"{exc.object[exc.start:exc.start + 1]!r}): is it a case file? Save it "
                        f"as UTF-8 TOML, e.g. a copy of cases/paper.toml.") from None
    except OSError as exc:
        raise CaseError(f"case file '{path}' cannot be read ({exc.strerror or exc}); check its "
                        f"permissions.") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"case file '{path}' is not valid TOML: {exc}. Fix the line it names.")
    return validate(raw)
