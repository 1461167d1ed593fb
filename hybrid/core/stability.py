"""Where a run's time integration is stable: the predictors and the pre-run check.

Five parts of a run can go unstable.  Each has a predictor computed from the case and the
released bed before anything runs (derivations in docs/stability.md):

* **Lagged Stokeslet update** u <- W (v - u_old) (the paper's eq. 13 read literally; W the
  2N x 2N Stokeslet matrix of the positions).  Its error is multiplied by -W every update:
  stable iff the spectral radius rho(W) < 1.  (Holding u long enough for the grains to follow
  it would damp the iteration, D > tau ln(2 rho - 1), but its first update is then u = W v,
  rho times the grains' speed: no rescue.)
* **Self-consistent solve** (I + W) u = W v: well posed iff I + W is positive definite,
  lambda_min(I + W) > 0.  The Oseen kernel (eq. 14) loses it at touching distances; RPY
  keeps it.
* **Hold of the disturbance** for an interval D between updates: the drag relaxes v towards
  the held u with tau = m*/c (m* = m + added mass, c the drag law's resistance); the
  self-consistent response u = G v has per-mode gain g = 1 - 1/lambda(I + W); one interval
  multiplies the mode by A = g + (1 - g) exp(-D/tau).  For lambda < 1/2 (g < -1) that stays
  above -1 iff D < tau ln((|g| + 1)/(|g| - 1)) = -tau ln(1 - 2 lambda); for lambda <= 0,
  A > 1 for every D.  The bound uses lambda_min and the shortest tau of the grains (the
  measured boundary on the paper's bed sits there, docs/stability.md).
* **Drag integration**: the trapezoidal rule of dem.integrate multiplies the deviation from
  the terminal velocity by R = (1 - h)/(1 + h) per step, h = c dt / (2 m*): A-stable, but
  for h > 1 it oscillates, and |R| -> 1 (no decay) as h grows, where the true factor is
  exp(-2h).
* **Hertz contacts**: dem.timestep refuses dt > 0.3 T_R (Rayleigh time).  Explicit Verlet on
  a Hertz spring of stiffness 3/2 k_n delta^(1/2) is stable while dt < 2/omega at the
  largest overlap delta_max = (5 m_eff v^2 / (4 k_n))^(2/5) of an impact at speed v.

The relaxation time tau is estimated for each grain at its hindered terminal relative
velocity (drag = net weight at its local solid fraction), with Re from that relative
velocity.  It is an estimate: with the paper's Re from |v_i| a grain nearly at rest in a
moving fluid has a much larger resistance (Re at its floor), so tau can be shorter.

:func:`predict` gives the numbers, :func:`preflight` the findings a run is warned or refused
with, :func:`check` both for summary.json.  The measured map beside them is
:mod:`hybrid.studies.stability_map`.  Library code: it logs, never prints.
"""
from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass

import numpy as np
from threadpoolctl import ThreadpoolController

from hybrid.errors import StabilityRefused
from hybrid.forces.disturbance import SourceSet, StokesletDisturbance
from hybrid.forces.drag import terminal_resistance as drag_terminal_resistance
from hybrid.forces.from_case import force_model
from hybrid.forces.update_clock import hold_stability_limit
from hybrid.forces.solid_fraction import SolidFraction
from hybrid.core.scene import material, release

log = logging.getLogger(__name__)
#: One BLAS thread for the dense eigenvalues: on a busy 2-core machine a multi-threaded
#: eigvalsh of 900 x 900 took 0.2-30 s against 0.08 s single-threaded (measured).
_BLAS = ThreadpoolController()

#: Above this many grains the spectrum of W is that of a window, the grains nearest the
#: bed's centre: eigvalsh of the full 2N x 2N W costs O(N^3) time and O(N^2) memory (10^4
#: grains: 3.2 GB, about an hour).  The window's W is a principal submatrix of the full one
#: (an entry depends only on its two grains), so by Cauchy's interlacing theorem its rho is a
#: lower bound and its lambda_min an upper bound of the full bed's: a warning or refusal from
#: the window holds for the bed; the hold bound D_max from it can be optimistic.
SPECTRUM_MAX_GRAINS = 1000
#: The lagged update is stable (without the hold) iff rho(W) is below this.
LAGGED_RHO_LIMIT = 1.0
#: I + W is positive definite iff its smallest eigenvalue is above this.
POSITIVE_DEFINITE_LIMIT = 0.0
#: The trapezoidal drag factor (1 - h)/(1 + h) changes sign at h = c dt / (2 m*) = 1.
DRAG_OSCILLATION_LIMIT = 1.0

SEVERITIES = ("warn", "refuse")


@dataclass(frozen=True)
class Finding:
    """One predicted instability of a case, before it runs.

    what: the part that fails; key: the case key that controls it ("[section] key");
    value: the predictor's number; limit: where the predictor says it fails; unit: of both;
    severity: "warn" or "refuse"; fix: what to change, in words.
    """
    what: str
    key: str
    value: float
    limit: float
    unit: str
    severity: str
    fix: str

    def __post_init__(self):
        if self.severity not in SEVERITIES:
            raise ValueError(f"severity {self.severity!r} is not one of {SEVERITIES}")

    def message(self) -> str:
        """One paragraph: what fails, the predictor's number against its limit, the fix."""
        unit = f" {self.unit}" if self.unit else ""
        return (f"{self.key}: {self.what} ({self.value:.3g}{unit} against the limit "
                f"{self.limit:.3g}{unit}). {self.fix}")

    def as_dict(self) -> dict:
        return asdict(self) | {"message": self.message()}


# -- the disturbance matrix ---------------------------------------------------------------
def disturbance_matrix(pos, diameter, wall_y: float, zones: str, kernel: str) -> np.ndarray:
    """Dense W (2N x 2N, -) of u = W (v - u): row/column 2i + k is component k of grain i."""
    return SourceSet(np.ascontiguousarray(pos, dtype=np.float64), np.asarray(diameter, float),
                     wall_y, zones, kernel == "rpy", dense=True).matrix


@dataclass(frozen=True)
class Spectrum:
    """Eigenvalues (ascending, -) of the symmetric part of W.

    W is symmetric but for its mirror terms (their asymmetry is ~2e-4 of its largest entry on
    the paper bed), so these are its eigenvalues to that accuracy.
    """
    values: np.ndarray

    @property
    def spectral_radius(self) -> float:
        """rho(W) (-)."""
        return float(np.max(np.abs(self.values)))

    @property
    def lambda_min(self) -> float:
        """Smallest eigenvalue of I + W (-)."""
        return 1.0 + float(self.values[0])


def spectrum_window(pos, diameter) -> np.ndarray:
    """Indices of the grains whose W the spectrum is computed on: all of them up to
    SPECTRUM_MAX_GRAINS, else that many nearest the bed's centre (median position)."""
    if len(pos) <= SPECTRUM_MAX_GRAINS:
        return np.arange(len(pos))
    dist = np.linalg.norm(pos - np.median(pos, axis=0), axis=1)
    return np.sort(np.argpartition(dist, SPECTRUM_MAX_GRAINS - 1)[:SPECTRUM_MAX_GRAINS])


def spectrum(pos, diameter, wall_y: float, zones: str, kernel: str) -> Spectrum:
    """The spectrum of W for grains at pos (N,2) m with diameters (N,) m; above
    SPECTRUM_MAX_GRAINS grains that of the window spectrum_window (bounds, see there)."""
    keep = spectrum_window(pos, diameter)
    w = disturbance_matrix(pos[keep], diameter[keep], wall_y, zones, kernel)
    with _BLAS.limit(limits=1, user_api="blas"):
        return Spectrum(np.linalg.eigvalsh(0.5 * (w + w.T)))


def hold_amplification(lam: float, interval: float, tau: float) -> float:
    """A = g + (1 - g) exp(-D/tau), g = 1 - 1/lambda: what one held interval D (s) does to a
    mode of I + W with eigenvalue lambda and relaxation time tau (s) (-)."""
    g = 1.0 - 1.0 / lam
    return g + (1.0 - g) * math.exp(-interval / tau)


def trapezoid_factor(h: float) -> float:
    """Per-step factor (1 - h)/(1 + h) of the drag deviation, h = c dt / (2 m*) (-)."""
    return (1.0 - h) / (1.0 + h)


# -- the drag relaxation time --------------------------------------------------------------
def terminal_resistance(case, model: int | None, phi: np.ndarray) -> np.ndarray:
    """Drag resistance c (kg/s) of each grain at its hindered terminal relative velocity
    (drag = net weight at its solid fraction phi (-)), drag weight included."""
    fm = force_model(case, model)
    g, f = case.grains, case.fluid
    d = np.full(len(phi), g.diameter)
    weight = (g.density - f.density) * math.pi / 6.0 * d ** 3 * case.scene.gravity
    return drag_terminal_resistance(fm.drag, phi, d, weight, f.density, f.viscosity,
                                    fm.drag_weight)


def effective_mass(case, model: int | None, phi: np.ndarray) -> np.ndarray:
    """m* = m + C_m(phi) m_f of each grain (kg)."""
    fm = force_model(case, model)
    g = case.grains
    volume = math.pi / 6.0 * g.diameter ** 3
    return volume * (g.density + fm.added_mass.coefficient_of(phi) * case.fluid.density)


# -- contacts ----------------------------------------------------------------------------------
def hertz_verlet_limit(case, speed: float, fixed_partner: bool = False) -> float:
    """Largest stable explicit-Verlet dt (s) for an undamped Hertz impact of two grains (or a
    grain on a fixed grain of [scene] base_grain_diameter) at relative speed (m/s): 2/omega at
    the largest overlap, omega^2 = 3/2 k_n delta_max^(1/2) / m_eff.  inf (no limit checked)
    for a normal contact model that is not Hertz's ([contact] normal): the impact limit is
    Hertz's; the time-step check of dem.timestep, from the law's time scale, still holds."""
    law = material(case)
    if law.normal != "hertz":
        return math.inf
    e_eff = law.e_eff
    g = case.grains
    r = 0.5 * g.diameter
    m = g.density * 4.0 / 3.0 * math.pi * r ** 3
    if fixed_partner:
        rb = 0.5 * case.scene.base_grain_diameter
        r_eff, m_eff = r * rb / (r + rb), m
    else:
        r_eff, m_eff = 0.5 * r, 0.5 * m
    k_n = 4.0 / 3.0 * math.sqrt(r_eff) * e_eff
    delta = (5.0 * m_eff * speed ** 2 / (4.0 * k_n)) ** 0.4
    return 2.0 / math.sqrt(1.5 * k_n * math.sqrt(delta) / m_eff)


def rayleigh_time(case) -> float:
    """T_R of the grains (s)."""
    g = case.grains
    return material(case).rayleigh_time(0.5 * g.diameter, g.density)


def impact_speed_bound(case, bed_pos: np.ndarray) -> float:
    """Free fall in vacuum from the top of the released bed to the base (m/s): no grain of the
    scene hits anything faster."""
    drop = case.scene.release_height + float(np.ptp(bed_pos[:, 1])) + case.grains.diameter
    return math.sqrt(2.0 * case.scene.gravity * drop)


# -- the numbers of one case ---------------------------------------------------------------
@dataclass(frozen=True)
class Prediction:
    """The predictors of one case and bed (units in the names' docs, None where not relevant).

    spectral_radius: rho(W) (-); lambda_min: smallest eigenvalue of I + W (-), both for the
    case's kernel; lambda_min_other: the same for the other kernel (None unless asked);
    tau_min / tau_median: drag relaxation time m*/c over the grains (s); hold_max: D_max of
    the self-consistent hold (s); drag_factor: the largest c dt / (2 m*) (-); dt_over_rayleigh: dt / T_R (-);
    hertz_dt_limit: explicit-Verlet limit of a grain-on-base impact at impact_speed (s);
    spectrum_grains: the grains whose W gave rho and lambda_min (fewer than grains above
    SPECTRUM_MAX_GRAINS: then bounds, see there).
    """
    grains: int
    disturbance: bool
    solve: str
    kernel: str
    clock: str
    interval: float
    spectral_radius: float | None
    lambda_min: float | None
    lambda_min_other: float | None
    tau_min: float
    tau_median: float
    hold_max: float | None
    drag_factor: float
    dt: float
    dt_over_rayleigh: float
    impact_speed: float
    hertz_dt_limit: float
    spectrum_grains: int | None = None

    def as_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and math.isinf(v) else v)
                for k, v in asdict(self).items()}


def _disturbed(case, model: int | None) -> bool:
    """Whether the force model's disturbance is the Stokeslet superposition, whose W the
    predictors analyse (the Oseenlet's lagged sum has its own spectrum: docs/oseenlet.md)."""
    return isinstance(force_model(case, model).disturbance, StokesletDisturbance)


def predict(case, bed_pos: np.ndarray, model: int | None = None,
            other_kernel: bool = False) -> Prediction:
    """Every predictor for ``case`` (validated dict) released from ``bed_pos`` (N,2) m with
    force model ``model`` (default [run] model).  < 1 s for 450 grains with a disturbance."""
    n = case.grains.count
    grains = release(case, bed_pos)
    pos = grains.pos[:n]
    d = np.full(n, case.grains.diameter)
    phi = SolidFraction.from_case(case.force_model).of(pos, d, np.ones(n, np.uint8))
    tau_i = effective_mass(case, model, phi) / terminal_resistance(case, model, phi)
    ds, dt = case.disturbance, case.run.dt
    clock = ds.clock
    rho = lam = lam_other = hold = None
    disturbed = _disturbed(case, model)
    if disturbed:
        spec = spectrum(pos, d, 0.0, ds.zones, ds.kernel)
        rho, lam = spec.spectral_radius, spec.lambda_min
        hold = hold_stability_limit(float(tau_i.min()), lam)
        if other_kernel:
            other = "oseen" if ds.kernel == "rpy" else "rpy"
            lam_other = spectrum(pos, d, 0.0, ds.zones, other).lambda_min
    speed = impact_speed_bound(case, bed_pos)
    return Prediction(
        grains=n, disturbance=disturbed, solve=ds.solve, kernel=ds.kernel, clock=clock,
        interval=ds.interval, spectral_radius=rho, lambda_min=lam, lambda_min_other=lam_other,
        tau_min=float(tau_i.min()), tau_median=float(np.median(tau_i)), hold_max=hold,
        drag_factor=float(np.max(0.5 * dt / tau_i)), dt=dt,
        dt_over_rayleigh=dt / rayleigh_time(case), impact_speed=speed,
        hertz_dt_limit=hertz_verlet_limit(case, speed, fixed_partner=True),
        spectrum_grains=min(n, SPECTRUM_MAX_GRAINS) if disturbed else None)


# -- the pre-run check -----------------------------------------------------------------------
def findings(pred: Prediction) -> list[Finding]:
    """What the predictors say against a case before it runs.

    Policy (docs/stability.md): a refusal only where failure is certain and a better choice
    exists: the self-consistent solve with I + W indefinite (GMRES stagnates; even solved,
    every held mode grows).  The paper's literal lagged update is warned, never refused: it is
    the paper's method, and it stops itself within its first updates with the same number.
    The hold bound rests on an estimated tau and on modes that contacts can block, so it warns.
    """
    out = []
    if pred.disturbance and pred.solve == "lagged" and pred.spectral_radius >= LAGGED_RHO_LIMIT:
        out.append(Finding(
            "the paper's lagged update u <- W (v - u_old) multiplies its error by -W every "
            "update, so it will diverge within its first updates", "[disturbance] solve",
            pred.spectral_radius, LAGGED_RHO_LIMIT, "", "warn",
            "The run stops with a message when it does; for a run that goes through use solve = "
            "\"self-consistent\" with kernel = \"rpy\" (the preset)."))
    if pred.disturbance and pred.solve == "self-consistent":
        if pred.lambda_min <= POSITIVE_DEFINITE_LIMIT:
            other = "" if pred.lambda_min_other is None else (
                f" (smallest eigenvalue of I + W {pred.lambda_min_other:.3g} on this bed)")
            better = "rpy" if pred.kernel == "oseen" else "oseen"
            out.append(Finding(
                f"with the {pred.kernel!r} kernel I + W is not positive definite on this bed "
                f"(its smallest eigenvalue), so the self-consistent solve stagnates, and even "
                f"solved every held mode with a negative eigenvalue grows", "[disturbance] kernel",
                pred.lambda_min, POSITIVE_DEFINITE_LIMIT, "", "refuse",
                f"Set kernel = \"{better}\", positive definite at contact{other}."))
        elif pred.clock == "fixed" and pred.interval > pred.hold_max:
            out.append(Finding(
                f"holding u for interval D lets the drag (relaxation time tau = "
                f"{pred.tau_min * 1e3:.3g} ms) overshoot the self-consistent response (gain "
                f"{1.0 - 1.0 / pred.lambda_min:.3g} at lambda_min(I + W) = "
                f"{pred.lambda_min:.3g}): grains are flung out, D_max = -tau ln(1 - 2 lambda_min)",
                "[disturbance] interval", pred.interval, pred.hold_max, "s", "warn",
                f"Set interval below {pred.hold_max:.2g} s, or clock = \"adaptive\"."))
    if pred.drag_factor > DRAG_OSCILLATION_LIMIT:
        out.append(Finding(
            "the trapezoidal drag integration oscillates instead of decaying: factor "
            "(1 - h)/(1 + h) < 0 per step at the largest h = c dt / (2 m*)", "[run] dt",
            pred.drag_factor, DRAG_OSCILLATION_LIMIT, "", "warn",
            f"Set dt below {pred.dt / pred.drag_factor:.2g} s."))
    if pred.dt >= pred.hertz_dt_limit:
        out.append(Finding(
            f"explicit Verlet on a Hertz impact at {pred.impact_speed:.3g} m/s (free fall from "
            f"the release height) is unstable", "[run] dt", pred.dt, pred.hertz_dt_limit, "s",
            "refuse", f"Set dt below {pred.hertz_dt_limit:.2g} s."))
    return out


def _prediction(case, bed_pos, model) -> Prediction:
    pred = predict(case, bed_pos, model)
    if pred.disturbance and pred.solve == "self-consistent" and \
            pred.lambda_min <= POSITIVE_DEFINITE_LIMIT:
        pred = predict(case, bed_pos, model, other_kernel=True)     # for the fix's number
    return pred


def preflight(case, bed_pos: np.ndarray, model: int | None = None) -> list[Finding]:
    """The findings for ``case`` released from ``bed_pos`` (N,2) m with force model ``model``
    (default [run] model); empty when every predictor is inside its limit."""
    return findings(_prediction(case, bed_pos, model))


def check(case, bed_pos: np.ndarray, model: int | None = None) -> dict:
    """The predictors and findings as a dict (summary.json "preflight"); logs each finding."""
    pred = _prediction(case, bed_pos, model)
    found = findings(pred)
    for f in found:
        log.info("stability %s: %s", f.severity, f.message())
    return {"predictors": pred.as_dict(), "findings": [f.as_dict() for f in found]}
