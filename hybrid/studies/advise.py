"""``hybrid advise``: the cheapest force-model configuration within a tolerance (docs/advise.md).

The *reference physics* of a scene is the fullest composition: hydrodynamic drag (eqs. 6-9),
added mass C_m = 0.5 and the Stokeslet disturbance (self-consistent RPY solve, the adaptive
clock: the case's [disturbance] settings), i.e. paper model 4.  A *configuration* drops or
swaps parts of it: no disturbance, no added mass, Stokes drag (eq. 16) instead of the
hydrodynamic law; the eight combinations hold presets 1, 2, 4, 5, 6 and three free
compositions.  A configuration is *within the tolerance* when the outcomes that matter differ
from the reference's by less than the tolerance (relative): T1, T2, radius_all, radius_90 of a
cloud; the terminal speed of a single grain.

The advice is found in three steps, after a zeroth rung:

0. **The cloud model** (hybrid.core.cloud_model, milliseconds): the cloud as one entraining
   thermal, its T1 and radius at the base, the cheapest prediction there is
   (:func:`zeroth_fidelity`; docs/cloud_model.md); it is reported, and decides nothing.
1. **Diagnostics** (no runs, < 1 s): terminal speeds and grain Reynolds numbers of both drag
   laws, the cloud's speed and Reynolds number, the impact Stokes number, the bed's solid
   fraction, rho(W) and lambda_min(I + W) (hybrid.core.stability.predict), the release height.
2. **Screens**: one number per part estimating how much dropping it changes the outcome.
   Exact screens (a single grain's terminal speed) decide against the tolerance itself; the
   approximate ones decide only when the number is :data:`SCREEN_MARGIN` away from it, else
   the part is left to the pilot.
3. **Pilot runs** of the reference and of the configurations the screens leave open, from the
   same bed: a cloud to the reference's T1 (at most :data:`PILOT_FALL_CAP` times the
   estimated fall), comparing the fall of the mean height, xrange and T1; a single grain for
   :data:`SINGLE_PILOT_TIME`, for its cost only.  Their wall time per simulated second is the
   cost.  The advice is the cheapest configuration within the tolerance (pilot errors against
   tolerance / :data:`PILOT_MARGIN`); costs within :data:`COST_TIE` of each other are a tie,
   broken by fewer parts.
Beside the advice, where the Stokeslet superposition is outside its validity at finite
Reynolds number (grain Re, the Oseen lengths against the spacing and the cloud) and the
finite-Re alternatives with their costs on the scene (hybrid.studies.finite_re; 2D advice only).

4. **The dimension** (hybrid.studies.dimension): whether the outcomes need 3D at the tolerance and
   what 3D costs against 2D, for the chosen configuration (docs/advise.md, "Dimension"); a 3D
   case gets this step alone (:func:`advise_3d`).

Library code: it logs, never prints (hybrid.cli prints :func:`report_text`).
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from hybrid.core import case as casefile
from hybrid.core import cloud_model, results
from hybrid.studies import dimension, finite_re
from hybrid.forces import (HydrodynamicDrag, Preset, StokesDrag, composition, models_text,
                           parts_of, preset_number, presets_with)
from hybrid.forces.drag import STOKES_RE_LIMIT, terminal_resistance
from hybrid.forces.solid_fraction import SolidFraction
from hybrid.core.layout import AdviceFolder, RunFolder, default_out
from hybrid.core.runner import SceneRun, _jsonable
from hybrid.core.scene import make_bed
from hybrid.core.stability import disturbance_matrix, impact_speed_bound, predict
from hybrid.core.status import FINISHED
from hybrid.studies.advise_report import markdown

log = logging.getLogger(__name__)

#: Default tolerance of `hybrid advise` (relative difference of the outcomes).
DEFAULT_TOLERANCE = 0.05
#: An approximate screen decides a part only when its estimate is below tolerance / margin
#: (drop) or above tolerance * margin (keep): the estimates are order-of-magnitude physics
#: (a collective-mode speed-up, an acceleration delay), so within a factor 3 a pilot decides.
SCREEN_MARGIN = 3.0
#: A pilot sees only the fall, and errors grow over a run (the viscous scene: a 1 % change of
#: T1 became 5 % of T2, docs/advise.md), so a pilot error must be below tolerance / 2.
PILOT_MARGIN = 2.0
#: Measured costs within this fraction of each other are a tie (a shared 2-core machine
#: varies by ~10-20 % from run to run); the tie goes to the configuration with fewer parts.
COST_TIE = 0.2
#: A cloud's pilot stops at the reference's T1, at the latest at this multiple of the
#: estimated fall time (release height / cloud speed + acceleration time): the estimate is
#: rough (the collective speed-up), the bound only stops a cloud that does not land.  An end
#: before T1 would weigh the acceleration, where added mass acts, far above its share of a run.
PILOT_FALL_CAP = 2.0
#: Simulated time of a single grain's pilot (s): enough steps for a cost (~10^4), the error
#: is analytic.
SINGLE_PILOT_TIME = 0.05
#: A single grain's pilot takes ~0.1 s of wall time, where a shared machine's noise is tens of
#: per cent: it is run this many times and the least disturbed (fastest) cost is kept.
SINGLE_PILOT_REPEATS = 3
#: 3D's cost is piloted, not modelled, up to this many grains in 3D on a lattice bed: such
#: pilots take seconds, and the cost model, calibrated at 450 / 4620 grains, is far off for
#: tens of grains, whose fixed costs per step dominate (40 grains in 2D against 250 in 3D,
#: model 4: 3.0x measured, 26x modelled; docs/advise.md, "Dimension").
DIMENSION_PILOT_MAX_GRAINS = 500
#: Interleaved pilots per dimension; the fastest of each is kept.
DIMENSION_PILOT_REPEATS = 2
#: Below this Re the printed eq. 6 (0.63 + 4.8/sqrt(Re)) is far from the 24/Re Stokes limit
#: (a factor 5 at Re = 1): only Dallavalle's squared form has the right limit.
PAPER_CD_RE_LIMIT = 1.0
#: Di Felice's (1994) voidage exponent (eq. 9) was fitted for 1e-2 < Re < 1e4.
DI_FELICE_RE_RANGE = (1e-2, 1e4)
#: Wet restitution: below St ~ 10 a grain does not rebound (Gondret et al. 2002, Joseph et
#: al. 2001); above ~ 1000 it nears the dry value ~0.9.  The case's restitution holds between.
WET_STOKES_RANGE = (10.0, 1000.0)
#: A potential-flow added mass C_m = 0.5 is for a lone sphere; above this local solid fraction
#: the neighbours raise it several-fold (Zuber 1964).
ADDED_MASS_PHI_LIMIT = 0.2


# -- configurations ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Configuration:
    """One composition: drag law ("hydrodynamic" | "stokes"), added-mass law ("none" |
    "constant" | "paper") and whether the Stokeslet disturbance is on."""
    drag: str
    added_mass: str
    disturbance: bool

    @property
    def preset(self) -> int | None:
        """The paper's model number (Table 2) of this composition, None for a free one."""
        return preset_number(Preset(**self.case_keys()["force_model"]))

    @property
    def parts(self) -> int:
        """How many of the three parts of the reference it keeps (hydrodynamic drag, added
        mass, disturbance)."""
        return (self.drag == "hydrodynamic") + (self.added_mass != "none") + self.disturbance

    @property
    def label(self) -> str:
        body = composition(Preset(**self.case_keys()["force_model"]))
        return f"model {self.preset} ({body})" if self.preset else body

    def case_keys(self) -> dict:
        """The case keys that select it (the [force_model] section)."""
        return {"force_model": {"drag": self.drag, "added_mass": self.added_mass,
                                "disturbance": "stokeslet" if self.disturbance else "none"}}

    def apply(self, case: casefile.Case) -> casefile.Case:
        """``case`` with this composition ([run] model: the preset, else 4)."""
        return case.replace(self.case_keys() | {"run": {"model": self.preset or REFERENCE.preset}})

    @classmethod
    def of_case(cls, case) -> "Configuration":
        """The composition ``case`` runs: its [run] model's parts with its [force_model]
        overrides."""
        parts = parts_of(case.run.model, case.force_model)
        return cls(parts.drag, parts.added_mass, parts.disturbance != "none")

    def as_dict(self) -> dict:
        return asdict(self) | {"preset": self.preset, "label": self.label,
                               "case_keys": self.case_keys()}


REFERENCE = Configuration("hydrodynamic", "constant", True)
#: Every composition of the reference's parts, dropped or swapped (2 x 2 x 2).
CANDIDATES = tuple(Configuration(dr, am, di) for dr in ("hydrodynamic", "stokes")
                   for am in ("constant", "none") for di in (True, False))
#: Model 3 has model 2's parts with C_m from phi: never cheaper than 2 and not closer to the
#: reference's C_m = 0.5; it is listed, and run by benchmarks/advise_check.py, not piloted.
MODEL_3 = Configuration("hydrodynamic", "paper", False)
PARTS = ("disturbance", "added_mass", "drag")


def _has(config: Configuration, part: str) -> bool:
    return {"disturbance": config.disturbance, "added_mass": config.added_mass != "none",
            "drag": config.drag == "hydrodynamic"}[part]


# -- diagnostics ---------------------------------------------------------------------------------
def _terminal_speed(drag, phi: float, case) -> float:
    """Terminal relative speed (m/s) of a grain at solid fraction phi (-) under ``drag``."""
    g, f = case.grains, case.fluid
    d = g.diameter
    weight = (g.density - f.density) * math.pi / 6.0 * d ** 3 * case.scene.gravity
    c = terminal_resistance(drag, np.array([phi]), np.array([d]), np.array([weight]),
                            f.density, f.viscosity, case.force_model.drag_weight)
    return float(weight / c[0])


def diagnostics(case, bed: np.ndarray) -> dict:
    """The cheap numbers of a scene (no runs; units in the keys' names or docs/advise.md)."""
    g, f, s = case.grains, case.fluid, case.scene
    n, d, rho, rho_f, mu = g.count, g.diameter, g.density, f.density, f.viscosity
    hydro = HydrodynamicDrag.from_case(case)
    rule = SolidFraction.from_case(case.force_model)
    phi = rule.of(np.ascontiguousarray(bed, dtype=np.float64), np.full(n, d), np.ones(n, np.uint8))
    phi_lone = float(rule.of(np.zeros((1, 2)), np.full(1, d), np.ones(1, np.uint8))[0])
    phi_median = float(np.median(phi))
    v_h = _terminal_speed(hydro, phi_median, case)
    v_h_lone = _terminal_speed(hydro, phi_lone, case)
    v_s = _terminal_speed(StokesDrag(), phi_median, case)
    pred = predict(REFERENCE.apply(case), bed)
    rho_w = pred.spectral_radius
    # the released grains' own W: for a lone grain its mirror image (yy entry: vertical fall)
    # a lone grain's W is its mirror image's yy entry (vertical fall), taken at mid-fall
    mid_fall = np.array([[0.0, 0.5 * s.release_height + 0.5 * d]])
    self_image = (float(disturbance_matrix(mid_fall, np.array([d]), 0.0,
                                           case.disturbance.zones,
                                           case.disturbance.kernel)[1, 1])
                  if n == 1 else None)
    v_cloud = v_h * (1.0 + rho_w)                 # the collective mode's speed-up (screens)
    v_bound = impact_speed_bound(case, bed)
    v_impact = min(v_cloud, v_bound)
    width = float(np.ptp(bed[:, 0])) + d
    c_m = case.force_model.added_mass_coefficient
    accel = s.gravity * (rho - rho_f) / (rho + c_m * rho_f)     # initial, m/s^2
    fall = s.release_height / v_impact + v_impact / accel
    spacing = (float(np.median(_nearest_distance(bed))) / d) if n > 1 else None
    return {
        "grains": n, "diameter": d, "release_height_diameters": s.release_height / d,
        "solid_fraction_median": phi_median, "solid_fraction_max": float(phi.max()),
        "solid_fraction_lone": phi_lone, "nearest_spacing_diameters": spacing,
        "terminal_speed_hydrodynamic": v_h, "terminal_speed_hydrodynamic_lone": v_h_lone,
        "terminal_speed_stokes": v_s,
        "reynolds_hydrodynamic": rho_f * d * v_h / mu, "reynolds_stokes": rho_f * d * v_s / mu,
        "spectral_radius": rho_w, "lambda_min": pred.lambda_min, "self_image": self_image,
        "cloud_speed": v_cloud, "cloud_width": width,
        "cloud_reynolds": rho_f * v_cloud * width / mu,
        "impact_speed": v_impact, "impact_speed_bound": v_bound,
        "impact_stokes": rho * v_impact * d / (9.0 * mu),
        "acceleration": accel, "fall_time_estimate": fall,
        "drag_relaxation_min": pred.tau_min,
    }


def _nearest_distance(pos: np.ndarray) -> np.ndarray:
    """Each grain's distance to its nearest neighbour (m)."""
    diff = pos[:, None, :] - pos[None, :, :]
    r = np.sqrt(np.sum(diff ** 2, axis=2))
    np.fill_diagonal(r, np.inf)
    return r.min(axis=1)


# -- the zeroth fidelity: the cloud as one body ----------------------------------------------------
def zeroth_fidelity(case, bed: np.ndarray) -> dict:
    """The cloud model's prediction (hybrid.core.cloud_model.predict), the cheapest rung: model,
    cost_ms, T1 (s), radius_all and radius_90 (m) at the case's entrainment, ``range`` over
    the literature's, regime, cloud and grain Reynolds numbers, ``valid`` (a turbulent cloud:
    cloud_model.TURBULENT_CLOUD_RE) and ``note``: where the grain Re is above STOKES_RE_LIMIT
    what it has that the Stokeslet superposition lacks, and where it is not valid, why;
    ``available`` False with ``why`` for a case with no cloud (a discharge, one grain)."""
    try:
        pred = cloud_model.predict(case, bed)
    except cloud_model.NoCloud as exc:
        return {"available": False, "why": str(exc)}
    r = pred["result"]
    f, d = case.fluid, case.grains.diameter
    re_grain = f.density * d * pred["lone_settling_speed"] / f.viscosity
    finite_re = re_grain > STOKES_RE_LIMIT
    valid = r["cloud_reynolds"] >= cloud_model.TURBULENT_CLOUD_RE
    notes = []
    if finite_re:
        notes.append(f"at grain Re {re_grain:.3g} and cloud Re {r['cloud_reynolds']:.3g} it "
                     f"includes the finite-Re collective entrainment (the cloud growing as it "
                     f"sweeps up fluid, alpha = {pred['entrainment']:g}) that the Stokeslet "
                     f"superposition ({models_text(presets_with(disturbance='stokeslet'))}) lacks")
    if not valid:
        notes.append(f"outside its validity: cloud Re {r['cloud_reynolds']:.3g} < "
                     f"{cloud_model.TURBULENT_CLOUD_RE:g} (the thermal's entrainment is "
                     f"turbulent, and it has no viscous drag)")
    return {"available": True, "model": pred["model"], "cost_ms": pred["cost_ms"],
            "setup_ms": pred["setup_ms"], "T1": pred["T1"], "radius_all": pred["radius_all"],
            "radius_90": pred["radius_90"], "regime": r["regime"],
            "entrainment": pred["entrainment"], "range": pred["range"],
            "cloud_reynolds": r["cloud_reynolds"], "grain_reynolds": re_grain,
            "finite_reynolds": finite_re, "valid": valid, "note": "; ".join(notes)}


# -- screens -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Screen:
    """What dropping one part (``part``: one of PARTS) does, estimated without running.

    estimate: relative change of the outcome (-); exact: the estimate is the outcome's change
    itself (a single grain's terminal speed), else an order-of-magnitude one; decision: "drop",
    "keep" or "pilot"; why: the reasoning with its numbers.
    """
    part: str
    estimate: float
    exact: bool
    decision: str
    why: str


def _decide(estimate: float, exact: bool, tol: float) -> str:
    if exact:
        return "drop" if estimate < tol else "keep"
    if estimate < tol / SCREEN_MARGIN:
        return "drop"
    return "keep" if estimate > tol * SCREEN_MARGIN else "pilot"


def screens(diag: dict, case, tol: float) -> list[Screen]:
    """One screen per part (disturbance, added mass, drag), from the diagnostics."""
    single = diag["grains"] == 1
    out = []
    if single:
        est = abs(diag["self_image"])
        why = (f"a single grain has no neighbour; its mirror image (zones "
               f"{case.disturbance.zones!r}) changes its terminal speed by the factor "
               f"1 + W_yy = {1 + diag['self_image']:.4f} at mid-fall "
               f"({0.5 * diag['release_height_diameters']:.0f} d above the base)")
    else:
        est = diag["spectral_radius"]
        why = (f"the collective mode of u = W (v - u) speeds the cloud up by ~rho(W) = "
               f"{est:.3g} (nearest spacing {diag['nearest_spacing_diameters']:.3g} d, median "
               f"solid fraction {diag['solid_fraction_median']:.3g}; the 1/r Stokeslet sum grows "
               f"as sqrt(N) / spacing)")
    out.append(Screen("disturbance", est, single, _decide(est, single, tol), why))
    g, f = case.grains, case.fluid
    c_m = case.force_model.added_mass_coefficient
    if single:
        out.append(Screen("added_mass", 0.0, True, "drop",
                          "added mass changes only the acceleration, not the terminal speed"))
    else:
        v = diag["impact_speed"]
        delay = v * c_m * f.density / (case.scene.gravity * (g.density - f.density))
        est = delay / diag["fall_time_estimate"]
        out.append(Screen("added_mass", est, False, _decide(est, False, tol),
                          f"inertia (m + C_m m_f)/m = {1 + c_m * f.density / g.density:.3f} "
                          f"delays reaching the cloud speed {v:.3g} m/s by {delay * 1e3:.3g} ms, "
                          f"of an estimated fall of {diag['fall_time_estimate']:.3g} s"))
    ratio = diag["terminal_speed_stokes"] / diag["terminal_speed_hydrodynamic"]
    est = abs(ratio - 1.0)
    out.append(Screen("drag", est, single, _decide(est, single, tol),
                      f"Stokes drag's terminal speed is {ratio:.4g} x the hydrodynamic law's "
                      f"({diag['terminal_speed_stokes']:.3g} against "
                      f"{diag['terminal_speed_hydrodynamic']:.3g} m/s at grain Re "
                      f"{diag['reynolds_hydrodynamic']:.3g}, solid fraction "
                      f"{diag['solid_fraction_median']:.3g})"))
    return out


def single_terminal_speed(config: Configuration, diag: dict) -> float:
    """A single grain's terminal speed (m/s) at mid-fall under ``config``: the drag law's root,
    times 1 + W_yy of its mirror image there with the disturbance."""
    v = diag["terminal_speed_hydrodynamic" if config.drag == "hydrodynamic"
              else "terminal_speed_stokes"]
    return v * (1.0 + diag["self_image"]) if config.disturbance else v


# -- validity --------------------------------------------------------------------------------------
def validity(diag: dict, case) -> list[dict]:
    """Where each part (and so each model) is outside its validity, in numbers."""
    notes = []
    re_h, re_s = diag["reynolds_hydrodynamic"], diag["reynolds_stokes"]

    def note(part, value, limit, outside, text):
        notes.append({"part": part, "value": value, "limit": limit, "outside": bool(outside),
                      "note": text})

    note(f"stokes drag ({models_text(presets_with(drag='stokes'))})", re_s, STOKES_RE_LIMIT, re_s > STOKES_RE_LIMIT,
         f"Stokes drag needs Re << 1: grain Re {re_s:.3g} at its own terminal speed, "
         f"{re_h:.3g} at the hydrodynamic one (Oseen's correction 3/16 Re = "
         f"{3 / 16 * re_h:.2g})")
    note(f"stokeslet disturbance ({models_text(presets_with(disturbance='stokeslet'))})",
         diag["cloud_reynolds"], STOKES_RE_LIMIT,
         max(re_h, diag["cloud_reynolds"]) > STOKES_RE_LIMIT,
         f"Stokeslets are a Stokes-flow construction: grain Re {re_h:.3g}, cloud Re "
         f"{diag['cloud_reynolds']:.3g} (speed {diag['cloud_speed']:.3g} m/s over "
         f"{diag['cloud_width'] * 1e3:.3g} mm); the Oseen length mu/(rho_f v) = "
         f"{case.fluid.viscosity / (case.fluid.density * diag['terminal_speed_hydrodynamic']) / case.grains.diameter:.3g} d "
         f"bounds where the 1/r decay holds")
    note("lagged disturbance update (the paper's eq. 13)", diag["spectral_radius"], 1.0,
         diag["spectral_radius"] >= 1.0,
         f"rho(W) = {diag['spectral_radius']:.3g}: the literal lagged update "
         + ("diverges; the preset self-consistent solve is needed" if diag["spectral_radius"] >= 1
            else "converges"))
    note("self-consistent disturbance solve", diag["lambda_min"], 0.0, diag["lambda_min"] <= 0,
         f"lambda_min(I + W) = {diag['lambda_min']:.3g} with kernel "
         f"{case.disturbance.kernel!r} (must be > 0)")
    dr = case.drag
    if dr.cd_form == "paper":
        cd_paper = 0.63 + 4.8 / math.sqrt(re_h)
        note(f"hydrodynamic drag, cd_form 'paper' "
             f"({models_text(presets_with(drag='hydrodynamic'))})", re_h, PAPER_CD_RE_LIMIT,
             re_h < PAPER_CD_RE_LIMIT,
             f"eq. 6 as printed gives C_d = {cd_paper:.3g} at Re {re_h:.3g}, against "
             f"{24 / re_h:.3g} of Stokes' law; below Re ~ 1 use cd_form = \"dallavalle\"")
    lo, hi = DI_FELICE_RE_RANGE
    note("hydrodynamic drag, voidage exponent (eq. 9)", re_h, lo, not lo <= re_h <= hi,
         f"Di Felice fitted beta for {lo:g} < Re < {hi:g}; here Re = {re_h:.3g}")
    if dr.reynolds_velocity == "particle":
        note(f"hydrodynamic drag with the disturbance "
             f"({models_text(presets_with(drag='hydrodynamic', disturbed=True))})", re_h, PAPER_CD_RE_LIMIT,
             re_h < PAPER_CD_RE_LIMIT,
             "eq. 7's Re from |v_i|: at Re << 1 the drag becomes proportional to |v - u|/|v|, so "
             "the disturbance is counted twice; reynolds_velocity = \"relative\" avoids it")
    st = diag["impact_stokes"]
    lo, hi = WET_STOKES_RANGE
    note("contacts: restitution", st, lo, not lo <= st <= hi,
         f"impact Stokes number St = rho v d / (9 mu) = {st:.3g} at {diag['impact_speed']:.3g} "
         f"m/s: [grains] restitution = {case.grains.restitution} is a wet-collision value "
         f"for {lo:g} < St < {hi:g}"
         + ("; below it real grains do not rebound" if st < lo else
            "; above it collisions are nearly dry (e ~ 0.9)" if st > hi else ""))
    phi = diag["solid_fraction_max"]
    note("added mass C_m = 0.5 (models 2, 4, 6)", phi, ADDED_MASS_PHI_LIMIT,
         phi > ADDED_MASS_PHI_LIMIT,
         f"a lone sphere's potential-flow value; the bed's solid fraction reaches {phi:.3g} "
         f"(model 3's (1 + 2 phi)/(1 - phi) = {(1 + 2 * phi) / (1 - phi):.3g} there)")
    return notes


# -- pilots ------------------------------------------------------------------------------------------
@dataclass
class Pilot:
    """A short run of one configuration: status, simulated and wall time (s), cost (wall s per
    simulated s), T1 if reached (s), mean-height fall and xrange at its end (m)."""
    status: str
    message: str
    simulated: float
    wall: float
    cost: float
    t1: float | None
    fall: float
    xrange: float


def pilot(case, bed, config: Configuration, t_end: float, stop_at_t1: bool) -> Pilot:
    """Run ``config`` from ``bed`` to t_end (or to its T1 with stop_at_t1)."""
    run = SceneRun(config.apply(case), bed, t_end=t_end, check_stability=False)
    while not run.done and not (stop_at_t1 and run.recorder.t1 is not None):
        run.advance(until_step=run.sim.step + run.per_output)
    series = run.recorder.series()
    sim = run.sim
    return Pilot(run.status, run.message, sim.time, run.wall,
                 run.wall / sim.time if sim.time > 0 else math.inf, run.recorder.t1,
                 float(series[0, 2] - series[-1, 2]), float(series[-1, 1]))


def pilot_error(p: Pilot, ref: Pilot) -> float:
    """Largest relative difference of fall, xrange and T1 (when both reached it) (-)."""
    if p.status not in FINISHED:
        return math.inf
    errs = [abs(p.fall / ref.fall - 1.0), abs(p.xrange / ref.xrange - 1.0)]
    if ref.t1 is not None:
        errs.append(abs(p.t1 / ref.t1 - 1.0) if p.t1 is not None else
                    abs(p.simulated / ref.t1 - 1.0))
    return max(errs)


# -- the advice ----------------------------------------------------------------------------------------
def advise(case, bed: np.ndarray, tolerance: float = DEFAULT_TOLERANCE,
           progress: Callable[[str], None] = lambda msg: None) -> dict:
    """The advice for ``case`` (validated dict) released from ``bed`` (N,2) m: diagnostics,
    screens, pilots, candidates and the chosen configuration, as a JSON-able dict."""
    _check_tolerance(tolerance)
    t0 = time.perf_counter()
    cloud = zeroth_fidelity(case, bed)
    diag = diagnostics(case, bed)
    scr = {s.part: s for s in screens(diag, case, tolerance)}
    progress("screens: " + ", ".join(f"{s.part} {s.decision} ({s.estimate:.3g})"
                                     for s in scr.values()))
    single = diag["grains"] == 1
    rows = {}
    for config in CANDIDATES:
        lacking = [p for p in PARTS if scr[p].decision == "keep" and not _has(config, p)]
        extra = [p for p in PARTS if scr[p].decision == "drop" and _has(config, p)]
        if config != REFERENCE and lacking:
            rows[config] = {"verdict": "screened out", "why": f"needs {', '.join(lacking)}: "
                            + "; ".join(scr[p].why for p in lacking)}
        elif config != REFERENCE and extra:
            rows[config] = {"verdict": "not needed", "why": f"keeps {', '.join(extra)}, which "
                            f"the screens drop: a configuration without it is cheaper and within"}
        else:
            rows[config] = {"verdict": "piloted"}
    rows[MODEL_3] = {"verdict": "not piloted", "why": "model 2's parts with C_m from phi: never "
                     "cheaper than model 2 and departs from the reference's C_m = 0.5"}
    if single:
        t_pilot = min(SINGLE_PILOT_TIME, case.run.t_end)
    else:
        t_pilot = min(case.run.t_end, PILOT_FALL_CAP * diag["fall_time_estimate"])
    progress(f"pilot of the reference ({REFERENCE.label}) to {t_pilot:.3g} s"
             + ("" if single else " or its T1"))
    ref = pilot(case, bed, REFERENCE, t_pilot, stop_at_t1=not single)
    if ref.status not in FINISHED:
        raise casefile.CaseError(f"the reference configuration ({REFERENCE.label}) failed in its "
                                 f"pilot run: {ref.message}. Fix the case (hybrid stability CASE "
                                 f"maps where each method fails) before asking for advice.")
    v_ref = single_terminal_speed(REFERENCE, diag) if single else None
    for config, row in rows.items():
        if row["verdict"] != "piloted":
            continue
        if config == REFERENCE:
            p = ref
        else:
            progress(f"pilot of {config.label} to {ref.simulated:.3g} s")
            p = pilot(case, bed, config, ref.simulated, stop_at_t1=False)
        if single:
            p = min([p] + [pilot(case, bed, config, ref.simulated, stop_at_t1=False)
                           for _ in range(SINGLE_PILOT_REPEATS - 1)], key=lambda q: q.cost)
        row["pilot"] = asdict(p)
        row["cost"] = p.cost
        if single:
            row["terminal_speed"] = single_terminal_speed(config, diag)
            row["error"] = abs(row["terminal_speed"] / v_ref - 1.0)
            row["within"] = row["error"] < tolerance
        else:
            row["error"] = 0.0 if config == REFERENCE else pilot_error(p, ref)
            row["within"] = row["error"] < tolerance / PILOT_MARGIN
    chosen = _choose(rows)
    dim = dimension.advice(case, bed, chosen, tolerance, cost_2d=rows[chosen]["cost"],
                           terminal_speed=rows[chosen].get("terminal_speed"))
    if _pilots_dimension(dim):
        other = dim["counterpart_case"]
        progress(f"pilots of {chosen.label} in 2D and 3D ({other.grains.count} grains) "
                 f"to {ref.simulated:.3g} s")
        dim["cost"] = _dimension_pilots(case, bed, other, make_bed(other), chosen,
                                        ref.simulated, False, dim["cost"])
    piloted = [row["cost"] for row in rows.values() if "cost" in row]
    finite = finite_re.finite_reynolds(case, bed, diag, cloud, rows[REFERENCE].get("cost"),
                                       min(piloted) if piloted else None)
    wall = time.perf_counter() - t0
    log.info("advice: %s (%.1f s)", chosen.label, wall)
    return _assemble(case, tolerance, diag, scr, rows, chosen, ref, v_ref, wall) | {
        "dimension": dim, "cloud_model": cloud, "finite_reynolds": finite}


def advise_3d(case, bed: np.ndarray, tolerance: float = DEFAULT_TOLERANCE) -> dict:
    """The advice for a 3D ``case``: the dimension only (what its 2D counterpart would save
    and change, for the case's own configuration); the force-model screens and pilots are
    made on a 2D scene (docs/advise.md, "Dimension")."""
    _check_tolerance(tolerance)
    t0 = time.perf_counter()
    config = Configuration.of_case(case)
    dim = dimension.advice(case, bed, config, tolerance)
    if _pilots_dimension(dim):
        other = dim["counterpart_case"]
        dim["cost"] = _dimension_pilots(other, make_bed(other), case, bed, config,
                                        case.run.t_end, True, dim["cost"])
    return {"tolerance": tolerance, "configuration": config.as_dict(), "dimension": dim,
            "cloud_model": zeroth_fidelity(case, bed), "wall_seconds": time.perf_counter() - t0}


def _pilots_dimension(dim: dict) -> bool:
    """Whether 3D's cost is measured by pilots rather than the cost model: when the scene is
    small (DIMENSION_PILOT_MAX_GRAINS in 3D) and the counterpart's bed a lattice (built at
    once; a pour would be prepared for minutes)."""
    return (dim.get("available", False) and dim["grains_3d"] <= DIMENSION_PILOT_MAX_GRAINS
            and dim["counterpart_case"].preparation.method == "lattice")


def _dimension_pilots(case_2d, bed_2d, case_3d, bed_3d, config: Configuration, t_end: float,
                      stop_at_t1: bool, model: dict) -> dict:
    """3D's cost against 2D's measured: ``config`` piloted in both from their beds, the 2D
    pilot to t_end (or its T1 with stop_at_t1), the 3D one to the same time, interleaved
    DIMENSION_PILOT_REPEATS times, the fastest of each kept (the least disturbed by the
    machine's other jobs); the cost ``model`` (hybrid.studies.dimension.cost_ratio) beside it, or
    alone, said why, if a pilot fails."""
    p2, p3 = [], []
    for _ in range(DIMENSION_PILOT_REPEATS):
        p2.append(pilot(case_2d, bed_2d, config, t_end, stop_at_t1))
        t_end, stop_at_t1 = p2[-1].simulated, False
        p3.append(pilot(case_3d, bed_3d, config, t_end, False))
    failed = [p for p in p2 + p3 if p.status not in FINISHED]
    if failed:
        return model | {"source": f"{model['source']} (the pilots of {config.label} failed: "
                                  f"{failed[0].message})"}
    cost_2d, cost_3d = min(p.cost for p in p2), min(p.cost for p in p3)
    return {"ratio": cost_3d / cost_2d, "cost_2d": cost_2d, "cost_3d": cost_3d, "model": model,
            "source": f"measured by pilots of {config.label} in both dimensions to "
                      f"{t_end:.3g} s (wall s per simulated s, the fastest of "
                      f"{DIMENSION_PILOT_REPEATS})"}


def _check_tolerance(tolerance: float) -> None:
    if not 0.0 < tolerance < 1.0:
        raise casefile.CaseError(f"--tolerance {tolerance:g} must be a fraction in (0, 1), "
                                 f"e.g. --tolerance 5% or --tolerance 0.05")


def _choose(rows: dict) -> Configuration:
    """The cheapest configuration within the tolerance; a cost tie (COST_TIE) goes to fewer
    parts, then to the lower cost."""
    within = [c for c, r in rows.items() if r.get("within")]
    cheapest = min(rows[c]["cost"] for c in within)
    tied = [c for c in within if rows[c]["cost"] <= cheapest * (1.0 + COST_TIE)]
    return min(tied, key=lambda c: (c.parts, rows[c]["cost"]))


def _assemble(case, tol, diag, scr, rows, chosen, ref, v_ref, wall) -> dict:
    not_needed = [{"part": s.part, "estimate": s.estimate, "why": s.why,
                   "decided_by": "screen" if s.decision == "drop" else "pilot"}
                  for s in scr.values() if not _has(chosen, s.part)]
    row = rows[chosen]
    return {
        "tolerance": tol,
        "reference": REFERENCE.as_dict(),
        "chosen": chosen.as_dict() | {"cost": row["cost"], "error": row["error"],
                                      "reference_cost": ref.cost,
                                      "speedup": ref.cost / row["cost"]},
        "outcome": ("terminal speed (analytic), the pilots measure the cost" if v_ref is not None
                    else "pilot: fall of the mean height, xrange and T1 at the reference's T1 "
                         f"(or {ref.simulated:.3g} s); within when below tolerance / {PILOT_MARGIN:g}"),
        "reference_terminal_speed": v_ref,
        "not_needed": not_needed,
        "diagnostics": diag,
        "screens": [asdict(s) for s in scr.values()],
        "candidates": [c.as_dict() | r for c, r in rows.items()],
        "validity": validity(diag, case),
        "wall_seconds": wall,
    }


# -- cache, outputs --------------------------------------------------------------------------------------
def advice_key(case, tolerance: float) -> str:
    """Hash of the resolved case (without [run] model, which the advice ignores) and the
    tolerance: a cached advice.json is reused only for the same key."""
    resolved = case.to_dict()
    del resolved["run"]["model"]
    text = json.dumps({"case": resolved, "tolerance": tolerance}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def cached(out_dir: Path, case, tolerance: float) -> dict | None:
    """The advice in out_dir/advice.json if it was made for this case and tolerance."""
    path = AdviceFolder(out_dir).advice
    if not path.is_file():
        return None
    try:
        advice = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return advice if advice.get("key") == advice_key(case, tolerance) else None


def chosen_configuration(advice: dict) -> Configuration:
    c = advice["chosen"]
    return Configuration(c["drag"], c["added_mass"], c["disturbance"])


def write(advice: dict, out_dir: Path, case, case_name: str) -> list[Path]:
    """advice.json (with its cache key), advice.md and the counterpart's case file
    (counterpart3d.toml, or counterpart2d.toml for a 3D case) in out_dir."""
    folder = AdviceFolder(out_dir)
    folder.path.mkdir(parents=True, exist_ok=True)
    advice = advice | {"case": case_name, "key": advice_key(case, advice["tolerance"])}
    paths = [folder.advice, folder.report]
    dim = advice.get("dimension", {})
    if "counterpart_case" in dim:
        other = dim["counterpart_case"]
        toml = folder.counterpart(other.scene.dimension)
        results.write_text(toml, f"# {case_name}'s counterpart in {other.scene.dimension}D, "
                                 f"written by hybrid advise (docs/advise.md, \"Dimension\")"
                                 f"\n\n" + dimension.case_toml(other))
        dim = {k: v for k, v in dim.items() if k != "counterpart_case"} | {
            "counterpart_file": toml.name}
        advice = advice | {"dimension": dim}
        paths.append(toml)
    results.write_text(paths[0], json.dumps(_jsonable(advice), indent=2))
    results.write_text(paths[1], markdown(advice))
    return paths


def parse_tolerance(text: str) -> float:
    """'5%' or '0.05' -> 0.05; anything else, or outside (0, 1), is a CaseError."""
    raw = text.strip()
    try:
        value = float(raw[:-1]) / 100.0 if raw.endswith("%") else float(raw)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0.0 < value < 1.0):
        raise casefile.CaseError(f"--tolerance {text!r} must be a relative tolerance between 0 "
                                 f"and 1, as a fraction or a percentage: e.g. --tolerance 5% or "
                                 f"--tolerance 0.05")
    return value


def default_dir(case_path: Path) -> Path:
    """Where `hybrid advise` writes, and `hybrid run --model auto` looks for, the advice."""
    return default_out(case_path, "advice")


def advised_case(case, bed: np.ndarray, case_path: Path, tolerance: float,
                 progress: Callable[[str], None] = lambda msg: None) -> tuple[dict, dict, bool]:
    """For ``hybrid run --model auto``: the case with the advised configuration applied, the
    advice, and whether it came from the cache (default_dir's advice.json for the same
    resolved case and tolerance); a fresh advice is written there."""
    out = default_dir(case_path)
    advice = cached(out, case, tolerance)
    reused = advice is not None
    if not reused:
        advice = advise(case, bed, tolerance, progress)
        write(advice, out, case, Path(case_path).stem)
    return chosen_configuration(advice).apply(case), advice, reused


def record_choice(out_dir: Path, advice: dict, reused: bool) -> None:
    """Add the advised configuration to the run's summary.json under "advice"."""
    path = RunFolder(out_dir).summary
    summary = json.loads(path.read_text())
    ch = advice["chosen"]
    summary["advice"] = {"chosen": ch["label"], "preset": ch["preset"],
                         "case_keys": ch["case_keys"], "tolerance": advice["tolerance"],
                         "error": ch["error"], "pilot_cost": ch["cost"],
                         "source": f"cached {AdviceFolder.ADVICE}" if reused else
                                   "computed for this run"}
    results.write_text(path, json.dumps(_jsonable(summary), indent=2))
