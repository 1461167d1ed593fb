"""Cloud-level integral models: the whole particle cloud as one body (docs/cloud_model.md).

The zeroth fidelity of ``hybrid advise`` and the model of ``hybrid cloud``: T1 and the cloud's
radius at the base in milliseconds, from the released bed's size, the grains' total buoyancy
and the case's drag law (for the grains' settling speed), with no grain-level simulation.

The models are registered by their case-file name ([cloud_model] model) in
:data:`CLOUD_MODELS`, as the drag laws are in hybrid.forces.drag.DRAG_LAWS; a new one is a class
decorated ``@CLOUD_MODELS.register("name")`` with ``from_case(case, bed)`` (classmethod) and
``solve() -> CloudResult``, checking its own coefficients where it is constructed.

``"thermal"``: the entraining thermal of Morton, Taylor & Turner 1956 (Proc. R. Soc. A 234,
1-23, sect. 3) as applied to particle clouds by Bush, Thurber & Blanchette 2003 (J. Fluid Mech.
489, 29-54, sect. 2): a sphere (3D) or a cylinder (the 2D scene: a line thermal) of radius r
holding the grains and the fluid it has entrained, with

    dr/dt = alpha w                      entrainment, r = r0 + alpha s   (MTT 1956 eq. 3.1)
    d/dt [(m + k rho_f V) w] = B         momentum, the entrained fluid joining at rest
    ds/dt = w                            s: distance fallen by the centre

m = (rho_p - rho_f) V_g + rho_f V the cloud's mass (the grains' volume V_g, V = 4/3 pi r^3 or
pi r^2 per unit depth; not Boussinesq: the column starts at solid fraction ~0.54), k the added
mass coefficient, B = (rho_p - rho_f) g V_g the grains' buoyant weight (N; N/m in 2D),
constant.  From rest (s = 0, w = 0, r = r0) the integral of the momentum is exact,
P = (m + k rho_f V) w = B t, and so is the radius's implicit law (used by the tests):

    (rho_p - rho_f) V_g (r - r0) + (1 + k) rho_f c (r^(D+1) - r0^(D+1)) / (D + 1) = alpha B t^2 / 2

with V = c r^D (D = 3: c = 4 pi / 3; D = 2: c = pi).  The cloud decelerates once it has
entrained its own mass; when w falls to the grains' settling speed w_s the grains rain out
as individuals (Bush et al. 2003, sect. 1 and 4: "until its speed is exceeded by that of the
individual particles ... the particles rain out"), and the front then descends at w_s, the
cloud's lateral size frozen.  w_s is the case's drag law's terminal speed at the cloud's mean
solid fraction V_g / V (hybrid.forces.drag.terminal_resistance, as hybrid advise and the
discharge's exit speed compute it).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from dem.registry import Registry, check_choice
from hybrid.core import discharge, paper
from hybrid.forces.drag import terminal_resistance
from hybrid.forces.from_case import force_model

#: cloud-level models by their case-file name ([cloud_model] model)
CLOUD_MODELS: Registry = Registry("cloud model")
#: the added mass of the thermal: "potential" (a sphere's k = 1/2, a cylinder's k = 1 per unit
#: length, potential flow: Lamb 1932, Hydrodynamics, sects. 92 and 68), or "none" (k = 0)
ADDED_MASS_CHOICES = ("potential", "none")
POTENTIAL_ADDED_MASS = {3: 0.5, 2: 1.0}
#: where the equivalent body starts: its centre at the bed's centroid ("centroid", the centre
#: of mass the momentum moves) or its front at the bed's lowest grain ("front")
PLACEMENTS = ("centroid", "front")
#: the entrainment coefficient alpha = dr/dz of particle clouds: Bush, Thurber & Blanchette
#: 2003 measured r = alpha z with alpha ~ 0.25 for their clouds (as Scorer 1957's fluid
#: thermals, J. Fluid Mech. 2, 583); the spread of the measurements, 0.2-0.3 (Rahimipour &
#: Wilkinson 1992, Bush et al. 2003) is ENTRAINMENT_RANGE (docs/cloud_model.md, "Coefficients")
ENTRAINMENT = 0.25
ENTRAINMENT_RANGE = (0.2, 0.3)
#: the fallout height of Bush et al. 2003 (abstract, 0.1 < Re_p < 300): Z_f / a =
#: (11 +- 2) (Q^(1/2) / (w_s a))^0.83, a the grain radius, Q = g' N_p V_p (m^4/s^2)
FALLOUT_PREFACTOR = (11.0, 2.0)
FALLOUT_EXPONENT = 0.83
#: a thermal's entrainment is turbulent: below this cloud Reynolds number w 2r / nu the
#: model is outside its basis (laminar clouds entrain little; Bush et al.'s clouds: 1e3-1e4)
TURBULENT_CLOUD_RE = 1.0e3
#: points of the table of the settling speed against the cloud's solid fraction
SETTLING_TABLE_POINTS = 129
#: the integration's horizon: this multiple of the exact arrival time without rain-out (the
#: front arrives by then: rain-out only ends the thermal's phase earlier)
HORIZON_FACTOR = 1.5
#: relative tolerance of the integration (the tests hold it to 1e-6 of the exact laws)
RTOL = 1e-9


@dataclass(frozen=True)
class CloudResult:
    """What a cloud model predicts, SI units: T1 (s) when the cloud's front (centre minus
    radius, its lowest point) reaches the base's top; radius (m) of the cloud there (the proxy
    of the pile's radius_all), radius_90 (m) the radius of the top-view disc holding 90 % of
    a uniform cloud's grains (a ball's projection: 0.886 r; a disc's on the line: 0.80 r);
    regime: "thermal" (the cloud reached the base entraining), "rain-out" (it slowed to the
    grains' settling speed first, at fallout_time, fallout_depth below the start of its
    centre), "never-thermal" (it never outran its grains: they fall singly) or "at-base" (the
    equivalent body of a bed wider than high reaches the base at once: T1 = 0); settling_speed
    (m/s) the grains' at fallout (or at the base); peak_speed (m/s) and cloud_reynolds (the
    largest w 2r / nu); cost_ms the wall time of the solve."""
    t1: float
    radius: float
    radius_90: float
    regime: str
    fallout_time: float | None
    fallout_depth: float | None
    settling_speed: float
    peak_speed: float
    cloud_reynolds: float
    cost_ms: float
    trajectory: dict = field(repr=False, default_factory=dict)

    def as_dict(self, trajectory: bool = False) -> dict:
        out = asdict(self)
        if not trajectory:
            del out["trajectory"]
        return out


def shape_constant(dimension: int) -> float:
    """c of V = c r^D: 4 pi / 3 (a sphere, 3D) or pi (a cylinder per unit depth, 2D)."""
    return 4.0 * math.pi / 3.0 if dimension == 3 else math.pi


def radius_90_fraction(dimension: int) -> float:
    """rho/r holding 90 % of a uniform ball's grains in top view (3D: 1 - (1 - x^2)^(3/2) =
    0.9, x = sqrt(1 - 0.1^(2/3))) or of a uniform disc's projected on its diameter (2D:
    (2/pi)(asin x + x sqrt(1 - x^2)) = 0.9, by bisection)."""
    if dimension == 3:
        return math.sqrt(1.0 - 0.1 ** (2.0 / 3.0))
    lo, hi = 0.0, 1.0
    for _ in range(60):
        x = 0.5 * (lo + hi)
        inside = 2.0 / math.pi * (math.asin(x) + x * math.sqrt(1.0 - x * x))
        lo, hi = (x, hi) if inside < 0.9 else (lo, x)
    return 0.5 * (lo + hi)


@CLOUD_MODELS.register("thermal")
@dataclass(frozen=True)
class EntrainingThermal:
    """The entraining thermal (module docstring), SI units.

    dimension: 3 (a sphere) or 2 (a cylinder, all extensive quantities per metre of depth);
    grain_volume V_g (m^3, m^2 in 2D), grain_density rho_p, fluid_density rho_f (kg/m^3),
    gravity g (m/s^2); radius0 r0 (m) with V(r0) >= V_g; height0 (m): the centre's start above
    the base; entrainment alpha = dr/ds in [0, 1); added_mass_coefficient k >= 0; viscosity mu
    (Pa s, for the cloud's Reynolds number); settling: (phi table, speed table) the grains'
    settling speed (m/s) against the solid fraction (increasing phi; None: the grains never
    rain out).
    """
    dimension: int
    grain_volume: float
    grain_density: float
    fluid_density: float
    gravity: float
    radius0: float
    height0: float
    entrainment: float
    added_mass_coefficient: float
    viscosity: float
    settling: tuple | None = None
    name = "thermal"

    def __post_init__(self):
        if self.dimension not in (2, 3):
            raise ValueError(f"thermal: dimension = {self.dimension!r} must be 2 or 3")
        if not 0.0 <= self.entrainment < 1.0:
            raise ValueError(f"thermal: entrainment alpha = {self.entrainment!r} must be in "
                             f"[0, 1) (dr/dz; particle clouds: {ENTRAINMENT_RANGE[0]}-"
                             f"{ENTRAINMENT_RANGE[1]}, Bush et al. 2003)")
        if not self.added_mass_coefficient >= 0.0:
            raise ValueError(f"thermal: added_mass_coefficient = "
                             f"{self.added_mass_coefficient!r} must be zero or positive")
        for key in ("grain_volume", "fluid_density", "gravity", "radius0", "height0",
                    "viscosity"):
            if not getattr(self, key) > 0.0:
                raise ValueError(f"thermal: {key} = {getattr(self, key)!r} must be positive")
        if not self.grain_density > self.fluid_density:
            raise ValueError(f"thermal: grain_density = {self.grain_density!r} must exceed "
                             f"fluid_density = {self.fluid_density!r} (a sinking cloud)")
        if self.volume(self.radius0) < self.grain_volume * (1.0 - 1e-12):
            raise ValueError(f"thermal: radius0 = {self.radius0!r} m holds less than the "
                             f"grains' own volume {self.grain_volume!r}")

    # -- geometry and the laws ------------------------------------------------------------------
    def volume(self, r):
        """V = c r^D (m^3; m^2 per unit depth in 2D)."""
        return shape_constant(self.dimension) * r ** self.dimension

    @property
    def buoyancy(self) -> float:
        """B = (rho_p - rho_f) g V_g (N; N/m in 2D)."""
        return (self.grain_density - self.fluid_density) * self.gravity * self.grain_volume

    def inertia(self, r):
        """m + k rho_f V = (rho_p - rho_f) V_g + (1 + k) rho_f V (kg; kg/m in 2D)."""
        return ((self.grain_density - self.fluid_density) * self.grain_volume
                + (1.0 + self.added_mass_coefficient) * self.fluid_density * self.volume(r))

    def solid_fraction(self, r):
        return self.grain_volume / self.volume(r)

    def settling_speed(self, r) -> float:
        """The grains' settling speed (m/s) in a cloud of radius r (the table at V_g / V)."""
        phi, speed = self.settling
        return float(np.interp(self.solid_fraction(r), phi, speed))

    def arrival_time(self) -> float:
        """When the front would reach the base with no rain-out (s), from the exact law (module
        docstring): r1 = r0 + alpha s1 with s1 = (h0 - r0) / (1 + alpha); the integration's
        horizon."""
        alpha, front0 = self.entrainment, self.height0 - self.radius0
        if alpha == 0.0 or front0 <= 0.0:                  # uniform acceleration
            return math.sqrt(2.0 * front0 * self.inertia(self.radius0) / self.buoyancy)
        r1 = self.radius0 + alpha * front0 / (1.0 + alpha)
        d, r0 = self.dimension, self.radius0
        law = ((self.grain_density - self.fluid_density) * self.grain_volume * (r1 - r0)
               + (1.0 + self.added_mass_coefficient) * self.fluid_density
               * shape_constant(d) * (r1 ** (d + 1) - r0 ** (d + 1)) / (d + 1))
        return math.sqrt(2.0 * law / (alpha * self.buoyancy))

    def _rhs(self, t, y):
        s, r, p = y
        w = p / self.inertia(r)
        return (w, self.entrainment * w, self.buoyancy)

    # -- the solve ---------------------------------------------------------------------------------
    def solve(self, trajectory: bool = False) -> CloudResult:
        """T1, the radius at the base and the regime (CloudResult), from rest."""
        t0 = time.perf_counter()
        front0 = self.height0 - self.radius0
        if front0 <= 0.0:                      # a flat bed's sphere reaches below its bottom
            return CloudResult(0.0, self.radius0, radius_90_fraction(self.dimension)
                               * self.radius0, "at-base", None, None, math.nan, 0.0, 0.0,
                               1e3 * (time.perf_counter() - t0))

        def front(t, y):                       # the lowest point reaches the base
            return self.height0 - y[0] - y[1]
        front.terminal, front.direction = True, -1

        def fallout(t, y):                     # w falls through the settling speed
            return y[2] / self.inertia(y[1]) - self.settling_speed(y[1])
        fallout.terminal, fallout.direction = True, -1

        events = [front] + ([fallout] if self.settling is not None else [])
        horizon = HORIZON_FACTOR * self.arrival_time()
        sol = solve_ivp(self._rhs, (0.0, horizon), [0.0, self.radius0, 0.0], method="LSODA",
                        events=events, rtol=RTOL, atol=[1e-12, 1e-12, 1e-12 * self.buoyancy],
                        dense_output=trajectory)
        if sol.status != 1:
            raise RuntimeError(f"thermal: the front did not reach the base in {horizon:.3g} s "
                               f"({sol.message})")
        w_path = sol.y[2] / self.inertia(sol.y[1])
        peak = float(w_path.max())
        re = float(np.max(w_path * 2.0 * sol.y[1])) * self.fluid_density / self.viscosity
        hit_fallout = len(sol.t_events) > 1 and len(sol.t_events[1]) > 0
        if hit_fallout:
            tf = float(sol.t_events[1][0])
            sf, rf, _ = sol.y_events[1][0]
            ws = self.settling_speed(rf)
            t1 = tf + (front0 - sf - rf) / ws
            regime, radius, f_time, f_depth = "rain-out", float(rf), tf, float(sf)
        else:
            t1 = float(sol.t_events[0][0])
            radius = float(sol.y_events[0][0][1])
            ws = self.settling_speed(radius) if self.settling is not None else math.nan
            regime, f_time, f_depth = "thermal", None, None
            if self.settling is not None and peak < ws:
                # it never outran its grains: they fall singly from the start (no thermal)
                regime, t1, radius = "never-thermal", front0 / ws, self.radius0
        path = {}
        if trajectory:
            path = {"t": sol.t.tolist(), "s": sol.y[0].tolist(), "r": sol.y[1].tolist(),
                    "w": w_path.tolist()}
        return CloudResult(float(t1), radius, radius_90_fraction(self.dimension) * radius, regime,
                           f_time, f_depth, float(ws), peak, re,
                           1e3 * (time.perf_counter() - t0), path)

    # -- from a case -------------------------------------------------------------------------------
    @classmethod
    def from_case(cls, case, bed: np.ndarray, entrainment: float | None = None
                  ) -> "EntrainingThermal":
        """The thermal of a validated case released from ``bed`` ((N, D) m, the container
        frame): the bed's bulk (its extent in x (and z) times its height, grain edge to edge)
        as a sphere or a cylinder of that volume, placed by [cloud_model] placement; the
        grains' settling speed from the case's drag law; ``entrainment`` overrides
        [cloud_model] entrainment (the literature's range)."""
        cm, g, f, s = case.cloud_model, case.grains, case.fluid, case.scene
        check_cloud(case)
        check_choice("[cloud_model] added_mass", cm.added_mass, ADDED_MASS_CHOICES)
        check_choice("[cloud_model] placement", cm.placement, PLACEMENTS)
        dim, d = s.dimension, g.diameter
        bed = np.asarray(bed, dtype=np.float64)
        depth = 1.0 if dim == 3 else case.reference.grain_depth
        grain_volume = len(bed) * math.pi / 6.0 * d ** 3 / depth
        extent = np.ptp(bed, axis=0) + d                  # edge to edge in each direction
        bulk = float(np.prod(extent))                     # m^3, or m^2 per depth in 2D
        shape = shape_constant(dim)
        radius0 = max((bulk / shape) ** (1.0 / dim), (grain_volume / shape) ** (1.0 / dim))
        bottom = bed[:, 1].min() - 0.5 * d
        centroid = s.release_height + float(bed[:, 1].mean()) - bottom
        height0 = centroid if cm.placement == "centroid" else s.release_height + radius0
        k = POTENTIAL_ADDED_MASS[dim] if cm.added_mass == "potential" else 0.0
        table = settling_table(*_drag_of(case), grain_volume / (shape * radius0 ** dim),
                               *_grain_fluid(case))
        return cls(dim, grain_volume, g.density, f.density, s.gravity, radius0, height0,
                   cm.entrainment if entrainment is None else entrainment, k, f.viscosity,
                   table)


class NoCloud(ValueError):
    """A case whose grains do not form a released cloud (a discharge, a single grain)."""


def check_cloud(case) -> None:
    """Raise NoCloud, saying why, for a case that has no cloud to model."""
    if discharge.active(case):
        raise NoCloud("a case with a [source] (a discharge) releases no cloud: its grains "
                      "enter one by one")
    if case.grains.count < 2:
        raise NoCloud("a single grain is no cloud: its fall is the drag law's terminal speed "
                      "(hybrid run, hybrid advise)")


def settling_table(drag, drag_weight: float, phi_max: float, diameter: float, density: float,
                   rho_f: float, mu: float, gravity: float) -> tuple:
    """(phi, w_s): a grain's terminal speed (m/s) under ``drag`` at solid fractions 0 ..
    phi_max (SETTLING_TABLE_POINTS), one vectorised root of drag = buoyant weight
    (hybrid.forces.drag.terminal_resistance)."""
    phi = np.linspace(0.0, max(phi_max, 1e-6), SETTLING_TABLE_POINTS)
    n = len(phi)
    weight = np.full(n, (density - rho_f) * math.pi / 6.0 * diameter ** 3 * gravity)
    c = terminal_resistance(drag, phi, np.full(n, diameter), weight, rho_f, mu, drag_weight)
    return phi, weight / c


def fallout_height(case, settling_speed: float) -> tuple[float, float]:
    """Bush et al. 2003's measured fallout height (m) of the case's cloud and its spread (m):
    Z_f = a (11 +- 2) (Q^(1/2) / (w_s a))^0.83 (3D: the grains' total reduced weight Q =
    g' N V_p, a the grain radius)."""
    g, f = case.grains, case.fluid
    a = 0.5 * g.diameter
    q = (case.scene.gravity * (g.density - f.density) / f.density
         * g.count * 4.0 / 3.0 * math.pi * a ** 3)
    scale = a * (math.sqrt(q) / (settling_speed * a)) ** FALLOUT_EXPONENT
    return FALLOUT_PREFACTOR[0] * scale, FALLOUT_PREFACTOR[1] * scale


def cloud_model(case, bed: np.ndarray, entrainment: float | None = None):
    """The [cloud_model] model of a validated case, built from the case and its bed."""
    return CLOUD_MODELS[case.cloud_model.model].from_case(case, bed, entrainment)


def predict(case, bed: np.ndarray) -> dict:
    """The cloud model's prediction at the case's entrainment and at both ends of
    ENTRAINMENT_RANGE, with Bush et al.'s fallout height beside it (3D), as a JSON-able dict:
    ``result`` (CloudResult.as_dict), ``T1``, ``radius_all``, ``radius_90`` (its numbers),
    ``range`` (alpha -> T1, radii, regime), ``cost_ms`` (the solves), ``setup_ms`` (building
    the models: the settling tables, whose first call loads the drag law's compiled kernel),
    ``fallout_height`` and ``fallout_spread`` (m, 3D; else None)."""
    t0 = time.perf_counter()
    models = [cloud_model(case, bed)] + [cloud_model(case, bed, a) for a in ENTRAINMENT_RANGE]
    lone = lone_settling_speed(case)
    setup = 1e3 * (time.perf_counter() - t0)
    result, *others = [m.solve() for m in models]
    model = models[0]
    out = {"model": case.cloud_model.model, "entrainment": model.entrainment,
           "added_mass_coefficient": model.added_mass_coefficient,
           "placement": case.cloud_model.placement, "dimension": model.dimension,
           "radius0": model.radius0, "height0": model.height0, "buoyancy": model.buoyancy,
           "T1": result.t1, "radius_all": result.radius, "radius_90": result.radius_90,
           "result": result.as_dict(),
           "range": {f"{m.entrainment:g}": {"T1": r.t1, "radius": r.radius,
                                            "radius_90": r.radius_90, "regime": r.regime}
                     for m, r in zip(models[1:], others)},
           "lone_settling_speed": lone, "fallout_height": None, "fallout_spread": None,
           "cost_ms": result.cost_ms + sum(r.cost_ms for r in others), "setup_ms": setup}
    if model.dimension == 3:
        out["fallout_height"], out["fallout_spread"] = fallout_height(case, lone)
    return out


def lone_settling_speed(case) -> float:
    """A lone grain's terminal speed (m/s) under the case's drag law (solid fraction 0)."""
    return float(settling_table(*_drag_of(case), 0.0, *_grain_fluid(case))[1][0])


def _drag_of(case) -> tuple:
    model = force_model(case)
    return model.drag, model.drag_weight


def _grain_fluid(case) -> tuple:
    g, f = case.grains, case.fluid
    return g.diameter, g.density, f.density, f.viscosity, case.scene.gravity


def _mm(x) -> str:
    return "-" if x is None else f"{1e3 * x:.1f} mm"


def _range_mm(v) -> str:
    return f"{1e3 * v[0]:.0f}-{1e3 * v[1]:.0f} mm" if isinstance(v, tuple) else _mm(v)


def report_text(pred: dict, case, case_name: str) -> str:
    """What ``hybrid cloud`` prints: T1 and the radii beside the experiment's and the paper's
    (the case's [run] model, Tables 3 and 5), the literature's alpha range, the regime."""
    r = pred["result"]
    exp, model = paper.values("experiment"), case.run.model
    pap = paper.values(model)
    shape = "sphere" if pred["dimension"] == 3 else "cylinder (a line thermal, 2D)"
    lines = [f"cloud model of {case_name}: {pred['model']} ({shape}), alpha "
             f"{pred['entrainment']:g}, k {pred['added_mass_coefficient']:g}, start r0 "
             f"{_mm(pred['radius0'])}, centre {_mm(pred['height0'])} above the base "
             f"({pred['placement']})",
             f"  regime: {r['regime']}" + (
                 f" (fallout at {r['fallout_time']:.3f} s, {_mm(r['fallout_depth'])} below the "
                 f"start, the grains then at {r['settling_speed']:.3g} m/s)"
                 if r["regime"] == "rain-out" else "")
             + f"; peak speed {r['peak_speed']:.3g} m/s, cloud Re {r['cloud_reynolds']:.3g}",
             "",
             f"  {'':<34} {'T1':>8} {'radius (all)':>13} {'radius 90 %':>13}",
             f"  {'thermal, alpha ' + format(pred['entrainment'], 'g'):<34} "
             f"{r['t1']:>6.3f} s {_mm(r['radius']):>13} {_mm(r['radius_90']):>13}"]
    for alpha, v in pred["range"].items():
        lines.append(f"  {'thermal, alpha ' + alpha + ' (literature)':<34} {v['T1']:>6.3f} s "
                     f"{_mm(v['radius']):>13} {_mm(v['radius_90']):>13}")
    lines += [f"  {'experiment (paper sect. 4)':<34} {exp['T1']:>6.3f} s "
              f"{_range_mm(exp['radius_all']):>13} {_range_mm(exp['radius_90']):>13}",
              f"  {f'paper, model {model} (2D; Tables 3, 5)':<34} {pap['T1']:>6.3f} s "
              f"{_mm(pap['radius_all']):>13} {_mm(pap['radius_90']):>13}",
              "",
              f"  T1: the front (centre minus radius) at the base; radius: the cloud's there "
              f"(radius 90 %: {radius_90_fraction(pred['dimension']):.3f} r, a uniform "
              f"{'ball' if pred['dimension'] == 3 else 'disc'} in top view)"]
    if pred["fallout_height"] is not None:
        lines.append(f"  Bush et al. 2003's measured fallout height for this cloud: "
                     f"{_mm(pred['fallout_height'])} +- {_mm(pred['fallout_spread'])} below the "
                     f"release (the base is {_mm(case.scene.release_height)} below it)")
    if r["cloud_reynolds"] < TURBULENT_CLOUD_RE:
        lines.append(f"  outside validity: cloud Re {r['cloud_reynolds']:.3g} < "
                     f"{TURBULENT_CLOUD_RE:g}: the thermal's entrainment is turbulent")
    lines.append(f"  computed in {pred['cost_ms']:.3g} ms ({1 + len(pred['range'])} solves; "
                 f"{pred['setup_ms']:.3g} ms to build them, the drag law's settling tables)")
    return "\n".join(lines)
