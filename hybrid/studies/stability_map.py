"""The measured stability map: where each method fails, beside what the predictors say.

``hybrid stability CASE`` runs it (docs/stability.md).  Three parts:

* **disturbance map**: short runs of a small scene, a hex lattice of MAP_COLUMNS x MAP_ROWS
  grains whose spacing is scaled from touching (lattice solid fraction 0.91) to dilute
  (0.004), for each formulation (lagged / self-consistent) x kernel (Oseen / RPY) x update
  interval, with the case's drag and added mass; plus the case's own bed (the paper's) with
  the self-consistent RPY solve at several intervals and two time steps.  Each cell is
  "stable", "diverged" (at t) or "failed solve", beside the prediction of
  :mod:`hybrid.core.stability` (rho(W), lambda_min(I + W), the hold bound D_max);
* **drag integration**: one grain relaxing under a resistance c with h = c dt / (2 m*) from
  0.1 to 100: measured per-step factor against (1 - h)/(1 + h) and the exact exp(-2h);
* **contacts**: a grain hitting a fixed base grain at 0.1-1.7 m/s with dt from 0.1 to 3 T_R
  (dem called directly, past the 0.3 T_R check): measured restitution against the
  material's, beside the explicit-Verlet Hertz limit.

Library code: progress goes to a callback, logging for the rest.
"""
from __future__ import annotations

import csv
import io
import json
import logging
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from dem import Grains, Simulation
from dem.coupling import ViscousDamper
from hybrid.core import case as casefile
from hybrid.core import results
from hybrid.core.layout import StabilityFolder
from hybrid.core.scene import lattice_bed, material, release
from dem.timestep import RAYLEIGH_FRACTION
from hybrid.forces.update_clock import hold_stability_limit
from hybrid.core.stability import (DRAG_OSCILLATION_LIMIT, LAGGED_RHO_LIMIT, POSITIVE_DEFINITE_LIMIT, effective_mass,
                                   hertz_verlet_limit, rayleigh_time, spectrum,
                                   terminal_resistance, trapezoid_factor)
from hybrid.forces.solid_fraction import SolidFraction
from hybrid.core.runner import SceneRun, continue_run

log = logging.getLogger(__name__)


#: The map's scene: a hex lattice of MAP_COLUMNS x MAP_ROWS grains (a sub-column of the paper's
#: 10-grain-wide bed), its spacing scaled from touching to dilute.  48 grains put both
#: boundaries inside the map: I + W (Oseen) turns indefinite near spacing 1.2 d, rho(W)
#: crosses 1 near 9.6 d.
MAP_COLUMNS, MAP_ROWS = 6, 8
#: Spacings in grain diameters: lattice solid fractions 0.91 (touching) down to 0.004.
MAP_SPACINGS = (1.0, 1.1, 1.3, 1.6, 2.0, 3.0, 5.0, 8.0, 10.0, 12.0, 15.0)
#: Disturbance update intervals (s).
MAP_INTERVALS = (1e-4, 2.5e-4, 5e-4, 1e-3, 2e-3, 4e-3)
#: Simulated time of one map run (s): 10 to 400 intervals, long before the cloud lands.
MAP_DURATION = 0.04
#: Seeded random initial velocities (m/s, standard deviation), ~1 % of a lone grain's
#: terminal velocity: a perfect lattice released at rest would never excite its relative modes.
MAP_NOISE = 1e-3
#: Time between the rows of a map run's series (s): the resolution of "diverged at t".
MAP_OUTPUT_INTERVAL = 1e-3
#: A cell has diverged when some grain is faster than FLUNG_FACTOR x the fastest grain of the
#: same row at its shortest interval (the interval must not change the physics), or faster
#: than free fall (g t) plus its fastest start.
FLUNG_FACTOR = 3.0
#: The paper-bed rows: self-consistent RPY at these intervals (s) and time steps (s), run for
#: PAPER_DURATION (s); the docs measured 0.25 ms stable and 0.5 ms flinging grains.
PAPER_INTERVALS = (1e-4, 2.5e-4, 3.5e-4, 5e-4, 1e-3)
PAPER_DT_FACTORS = (1.0, 0.5)
PAPER_DURATION = 0.03
#: Drag integration: h = c dt / (2 m*) values and the steps measured at each.
DRAG_FACTORS = (0.1, 0.5, 0.9, 1.1, 2.0, 5.0, 20.0, 100.0)
DRAG_STEPS = 20
#: Contacts: dt / T_R values, impact speeds (m/s) of a grain on a fixed base grain, and the
#: tolerance on the restitution beyond which a cell is "inaccurate".
CONTACT_DT_RATIOS = (0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0)
CONTACT_SPEEDS = (0.1, 0.5, 1.7)
RESTITUTION_TOLERANCE = 0.1
OUTCOMES = ("stable", "diverged", "failed solve")
#: Narrowest base of a map run (m): the cloud never reaches it, so only its cost matters.
MAP_BASE_WIDTH = 0.1


@dataclass
class Cell:
    """One measured cell of the disturbance map beside what the predictors say.

    spacing (grain diameters), solid_fraction (lattice area fraction, -), interval (s), dt
    (s); outcome in OUTCOMES, at: simulated time it diverged or failed (s), max_speed (m/s);
    predicted: "stable", "diverges" or "fails" (I + W indefinite: the solve fails, or, where
    it goes through, the held modes grow), with the numbers that decided it.
    """
    scene: str
    solve: str
    kernel: str
    spacing: float
    solid_fraction: float
    interval: float
    dt: float
    outcome: str
    at: float | None
    max_speed: float
    message: str
    predicted: str
    spectral_radius: float
    lambda_min: float
    hold_max: float | None
    tau_min: float

    @property
    def agrees(self) -> bool:
        if self.predicted == "fails":
            return self.outcome != "stable"
        return {"stable": "stable", "diverged": "diverges",
                "failed solve": "fails"}[self.outcome] == self.predicted


def predicted_outcome(solve: str, rho: float, lam: float, hold_max: float | None,
                      interval: float) -> str:
    """What the predictors say of one cell: "stable", "diverges" or "fails"."""
    if solve == "lagged":
        return "diverges" if rho >= LAGGED_RHO_LIMIT else "stable"
    if lam <= POSITIVE_DEFINITE_LIMIT:
        return "fails"
    return "diverges" if hold_max is not None and interval > hold_max else "stable"


def map_case(case, model: int, n: int, solve: str, kernel: str, interval: float, dt: float,
             duration: float, width: float) -> dict:
    """The case of one map run: ``case`` with n grains, the disturbance on, the given solve,
    kernel and fixed update interval (s), time step (s), duration (s); base wide enough for a
    cloud of ``width`` (m)."""
    raw = case.to_dict()
    raw["grains"]["count"] = n
    raw["run"].update(model=model, dt=dt, t_end=duration, output_interval=MAP_OUTPUT_INTERVAL)
    raw["force_model"]["disturbance"] = "stokeslet"
    raw["disturbance"].update(solve=solve, kernel=kernel, interval=interval, clock="fixed")
    raw["scene"]["base_width"] = max(MAP_BASE_WIDTH, 4.0 * width)
    return casefile.validate(raw)


def stored_elastic_energy(case, pos: np.ndarray) -> float:
    """Hertz energy sum 2/5 k_n delta^(5/2) (J) of the overlapping grain pairs at pos (N,2) m:
    what a compressed bed releases at once when it is let go."""
    d = case.grains.diameter
    pairs = cKDTree(pos).query_pairs(d, output_type="ndarray")
    if len(pairs) == 0:
        return 0.0
    delta = d - np.linalg.norm(pos[pairs[:, 0]] - pos[pairs[:, 1]], axis=1)
    k_n = 4.0 / 3.0 * math.sqrt(0.25 * d) * material(case).e_eff
    return float(np.sum(0.4 * k_n * delta ** 2.5))


def measure_cell(case, bed, model: int, noise: float, seed: int = 1) -> dict:
    """One short run: outcome, when, the fastest grain, and the series' speed bound check."""
    n = len(bed)
    run = SceneRun(case, bed, model, check_stability=False)
    if noise > 0.0:
        run.sim.grains.vel[:n] = np.random.default_rng(seed).normal(0.0, noise, (n, 2))
    start = float(np.max(np.linalg.norm(run.sim.grains.vel[:n], axis=1)))
    g = case.grains
    mass = g.density * math.pi / 6.0 * g.diameter ** 3
    start = math.hypot(start, math.sqrt(2.0 * stored_elastic_energy(case, bed) / mass))
    result = continue_run(run, None, show_progress=False, checkpoint_every=None)
    s = result.summary
    series = result.series
    speed = series[:, 7]
    outcome, at = "stable", None
    if s["status"] == "failed":
        outcome = "failed solve" if "did not converge" in s["message"] else "diverged"
        at = s["simulated_time"]
    elif s["status"] == "crashed":
        outcome, at = "diverged", s["simulated_time"]
    else:
        fast = np.flatnonzero(speed > case.scene.gravity * series[:, 0] + start)
        if len(fast):
            outcome, at = "diverged", float(series[fast[0], 0])
    return {"outcome": outcome, "at": at, "max_speed": float(speed.max(initial=0.0)),
            "message": s["message"] if outcome != "stable" else "", "series": series}


def _flung(cells: list[Cell], series: list[np.ndarray]) -> None:
    """Mark as diverged the cells whose fastest grain outruns FLUNG_FACTOR x the fastest grain
    of the same row (scene, solve, kernel, spacing, dt) at its shortest interval."""
    rows: dict = {}
    for cell, ser in zip(cells, series):
        rows.setdefault((cell.scene, cell.solve, cell.kernel, cell.spacing, cell.dt), []).append(
            (cell.interval, cell, ser))
    for members in rows.values():
        members.sort(key=lambda m: m[0])
        ref_cell, ref = members[0][1], members[0][2]
        if ref_cell.outcome != "stable":
            continue
        for _, cell, ser in members[1:]:
            if cell.outcome != "stable":
                continue
            k = min(len(ser), len(ref))
            fast = np.flatnonzero(ser[:k, 7] > FLUNG_FACTOR * ref[:k, 7] + 1e-3)
            if len(fast):
                cell.outcome, cell.at = "diverged", float(ser[fast[0], 0])
                cell.message = (f"a grain at {ser[fast[0], 7]:.3g} m/s against {ref[fast[0], 7]:.3g}"
                                f" m/s at the shortest interval ({ref_cell.interval * 1e3:g} ms)")


@dataclass(frozen=True)
class Plan:
    """Which cells a map measures (see the constants above for the full map's values)."""
    spacings: tuple
    intervals: tuple
    duration: float
    paper_intervals: tuple
    paper_dt_factors: tuple
    paper_duration: float
    drag_factors: tuple
    contact_ratios: tuple
    contact_speeds: tuple


FULL = Plan(MAP_SPACINGS, MAP_INTERVALS, MAP_DURATION, PAPER_INTERVALS, PAPER_DT_FACTORS,
            PAPER_DURATION, DRAG_FACTORS, CONTACT_DT_RATIOS, CONTACT_SPEEDS)
#: --quick (< 1 min): five spacings, three intervals, half the duration, two paper-bed cells.
QUICK = Plan((1.0, 1.3, 3.0, 8.0, 12.0), (2.5e-4, 1e-3, 4e-3), 0.02, (2.5e-4, 5e-4), (1.0,),
             0.015, (0.5, 2.0, 20.0), (0.2, 1.0, 2.0), (0.5,))

SOLVES = ("lagged", "self-consistent")
KERNELS = ("oseen", "rpy")


def lattice_solid_fraction(spacing: float) -> float:
    """Area fraction of a hex lattice of circles of diameter d at spacing * d (-)."""
    return math.pi / (2.0 * math.sqrt(3.0) * spacing ** 2)


def _predictors(case, model, pos) -> dict:
    """rho(W), lambda_min(I + W), D_max (s) per kernel and tau_min (s) for mobile grains at pos."""
    n = len(pos)
    d = np.full(n, case.grains.diameter)
    phi = SolidFraction.from_case(case.force_model).of(pos, d, np.ones(n, np.uint8))
    tau = effective_mass(case, model, phi) / terminal_resistance(case, model, phi)
    out = {"tau_min": float(tau.min()), "phi_max": float(phi.max()),
           "phi_median": float(np.median(phi))}
    for kernel in KERNELS:
        spec = spectrum(pos, d, 0.0, case.disturbance.zones, kernel)
        hold = hold_stability_limit(float(tau.min()), spec.lambda_min)
        out[kernel] = {"spectral_radius": spec.spectral_radius, "lambda_min": spec.lambda_min,
                       "hold_max": None if math.isinf(hold) else hold}
    return out


def _cell(scene, solve, kernel, spacing, fraction, interval, dt, measured, pred) -> Cell:
    p = pred[kernel]
    return Cell(scene, solve, kernel, spacing, fraction, interval, dt, measured["outcome"],
                measured["at"], measured["max_speed"], measured["message"],
                predicted_outcome(solve, p["spectral_radius"], p["lambda_min"], p["hold_max"],
                                  interval),
                p["spectral_radius"], p["lambda_min"], p["hold_max"], pred["tau_min"])


def disturbance_map(case, bed, model: int, plan: Plan,
                    progress: Callable[[str], None]) -> tuple[list[Cell], list[dict]]:
    """The lattice cells and the paper-bed cells, with the predictors of each scene."""
    n = MAP_COLUMNS * MAP_ROWS
    d = case.grains.diameter
    dt = case.run.dt
    cells, series, scenes = [], [], []
    for spacing in plan.spacings:
        lattice = lattice_bed(n, d, MAP_COLUMNS) * spacing
        width = float(np.ptp(lattice[:, 0])) + d
        fraction = lattice_solid_fraction(spacing)
        probe = map_case(case, model, n, "self-consistent", "rpy", plan.intervals[0], dt,
                         plan.duration, width)
        pred = _predictors(probe, model, release(probe, lattice).pos[:n])
        scenes.append({"scene": "lattice", "spacing": spacing, "solid_fraction": fraction} | pred)
        t0 = time.perf_counter()
        for solve in SOLVES:
            for kernel in KERNELS:
                for interval in plan.intervals:
                    c = map_case(case, model, n, solve, kernel, interval, dt, plan.duration, width)
                    m = measure_cell(c, lattice, model, MAP_NOISE)
                    cells.append(_cell("lattice", solve, kernel, spacing, fraction, interval, dt,
                                       m, pred))
                    series.append(m["series"])
        progress(f"spacing {spacing:g} d (solid fraction {fraction:.3f}): rho(W) "
                 f"{pred['rpy']['spectral_radius']:.2f}, lambda_min(I + W) oseen "
                 f"{pred['oseen']['lambda_min']:.3f} / rpy {pred['rpy']['lambda_min']:.3f}; "
                 f"{len(SOLVES) * len(KERNELS) * len(plan.intervals)} runs in "
                 f"{time.perf_counter() - t0:.1f} s")
    # the case's own bed
    t0 = time.perf_counter()
    nb = case.grains.count
    width = float(np.ptp(bed[:, 0])) + d
    probe = map_case(case, model, nb, "self-consistent", "rpy", plan.paper_intervals[0], dt,
                     plan.paper_duration, width)
    pred = _predictors(probe, model, release(probe, bed).pos[:nb])
    scenes.append({"scene": "bed", "spacing": None, "solid_fraction": pred["phi_median"]} | pred)
    runs = [("self-consistent", "rpy", iv, f * dt) for f in plan.paper_dt_factors
            for iv in plan.paper_intervals]
    runs += [(solve, kernel, case.disturbance.interval, dt)
             for solve, kernel in (("lagged", "oseen"), ("lagged", "rpy"),
                                   ("self-consistent", "oseen"))]
    for solve, kernel, interval, step in runs:
        c = map_case(case, model, nb, solve, kernel, interval, step, plan.paper_duration, width)
        c = c.replace({"scene": {"base_width": case.scene.base_width}})
        m = measure_cell(c, bed, model, 0.0)
        cells.append(_cell("bed", solve, kernel, math.nan, pred["phi_median"], interval, step,
                           m, pred))
        series.append(m["series"])
    progress(f"the case's bed ({nb} grains): {len(runs)} runs in {time.perf_counter() - t0:.1f} s")
    _flung(cells, series)
    return cells, scenes


def drag_map(case, factors) -> list[dict]:
    """One grain relaxing from 1 cm/s under resistance c = 2 h m / dt (no gravity, no fluid
    velocity): the measured per-step factor against (1 - h)/(1 + h) and exp(-2h)."""
    g = case.grains
    dt = case.run.dt
    rows = []
    for h in factors:
        grain = Grains.create(np.zeros((1, 2)), 0.5 * g.diameter, g.density)
        sim = Simulation(grain, material(case), dt, gravity=(0.0, 0.0),
                         provider=ViscousDamper(dt / (2.0 * h)), coupling_steps=1)
        v0 = 1e-2
        sim.grains.vel[0] = (v0, 0.0)
        v = [v0]
        for _ in range(DRAG_STEPS):
            sim.run(1)
            v.append(float(sim.grains.vel[0, 0]))
        v = np.array(v)
        first = v[1] / v[0]
        exact = math.exp(-2.0 * h)
        rows.append({
            "h": h, "measured_factor": first, "trapezoid_factor": trapezoid_factor(h),
            "exact_factor": exact,
            "velocity_error": float(abs(v[-1] - v0 * exact ** DRAG_STEPS) / v0),
            "outcome": "monotone" if first > 0 else "oscillating",
            "predicted": "monotone" if h < 1.0 else "oscillating"})
    return rows


def contact_map(case, ratios, speeds) -> list[dict]:
    """A grain hitting a fixed base grain head-on at each speed (m/s) with dt = ratio x T_R:
    restitution measured against the material's, beside the explicit-Verlet Hertz limit."""
    g, s = case.grains, case.scene
    mat = material(case)
    t_r = rayleigh_time(case)
    r, rb = 0.5 * g.diameter, 0.5 * s.base_grain_diameter
    rows = []
    for speed in speeds:
        limit = hertz_verlet_limit(case, speed, fixed_partner=True)
        for ratio in ratios:
            dt = ratio * t_r
            grains = Grains.create(np.array([[0.0, rb + r], [0.0, 0.0]]), np.array([r, rb]),
                                   g.density, fixed=np.array([0, 1]),
                                   vel=np.array([[0.0, -speed], [0.0, 0.0]]))
            # built at an allowed step, then past dem.timestep's check on purpose
            sim = Simulation(grains, mat, min(dt, 0.25 * t_r), gravity=(0.0, 0.0))
            sim.dt = dt
            deepest, touched = 0.0, False
            for _ in range(int(60.0 / ratio)):
                sim.run(1)
                gap = float(np.linalg.norm(sim.grains.pos[0] - sim.grains.pos[1])) - r - rb
                deepest = max(deepest, -gap)
                touched |= gap < 0.0
                if (touched and gap > 0.0) or not np.isfinite(gap):
                    break
            vy = float(sim.grains.vel[0, 1])
            e = vy / speed
            if not np.isfinite(e) or e > 1.0 or deepest > r:
                outcome = "diverged"
            elif abs(e - mat.restitution) > RESTITUTION_TOLERANCE * mat.restitution:
                outcome = "inaccurate"
            else:
                outcome = "stable"
            rows.append({"speed": speed, "dt_over_rayleigh": ratio, "dt": dt,
                         "restitution": e, "target": mat.restitution,
                         "max_overlap_over_radius": deepest / r, "outcome": outcome,
                         "verlet_limit_over_rayleigh": limit / t_r,
                         "predicted": "stable" if dt < limit else "diverges"})
    return rows


def measure_map(case, bed, quick: bool = False,
                progress: Callable[[str], None] = lambda s: None) -> dict:
    """The whole map for ``case`` (validated) and its bed (N,2) m: disturbance cells, the
    case's bed, drag integration and contacts.  The case's [run] model gives the drag and
    added mass; the disturbance is switched on."""
    plan = QUICK if quick else FULL
    model = case.run.model
    t0 = time.perf_counter()
    cells, scenes = disturbance_map(case, bed, model, plan, progress)
    drag = drag_map(case, plan.drag_factors)
    progress(f"drag integration: {len(drag)} cells")
    contacts = contact_map(case, plan.contact_ratios, plan.contact_speeds)
    progress(f"contacts: {len(contacts)} cells")
    return {"model": model, "quick": quick, "plan": asdict(plan), "noise": MAP_NOISE,
            "lattice": [MAP_COLUMNS, MAP_ROWS], "cells": [asdict(c) | {"agrees": c.agrees}
                                                          for c in cells],
            "scenes": scenes, "drag": drag, "contacts": contacts,
            "seconds": time.perf_counter() - t0}


# -- outputs ----------------------------------------------------------------------------------
CSV_COLUMNS = ("scene", "solve", "kernel", "spacing", "solid_fraction", "interval", "dt",
               "outcome", "at", "max_speed", "predicted", "agrees", "spectral_radius",
               "lambda_min", "hold_max", "tau_min", "message")
_MARK = {"stable": ("o", "tab:green"), "diverged": ("x", "tab:red"),
         "failed solve": ("s", "black")}
_SYMBOL = {"stable": "S", "diverged": "D", "failed solve": "F"}


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


def _clean(x):
    """NaN and inf become None (JSON null)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)) and not math.isfinite(x):
        return None
    return x


def _shade(ax, phi, bad, color, label) -> None:
    """Shade the solid fractions where ``bad`` holds, out to the geometric midpoints."""
    phi = np.asarray(phi)
    order = np.argsort(phi)
    p, b = phi[order], np.asarray(bad)[order]
    edges = np.concatenate([[p[0] / 1.5], np.sqrt(p[1:] * p[:-1]), [p[-1] * 1.5]])
    for i in np.flatnonzero(b):
        ax.axvspan(edges[i], edges[i + 1], color=color, alpha=0.15, lw=0,
                   label=label if i == np.flatnonzero(b)[0] else None)


def _case_dt(result: dict) -> float:
    """The case's own time step (s): the largest dt of the bed cells."""
    return max(c["dt"] for c in result["cells"] if c["scene"] == "bed")


def figure(result: dict, path: Path) -> None:
    """stability.png (stability_figure)."""
    stability_figure(result).savefig(path)


def stability_figure(result: dict):
    """The Figure of stability.png: one panel per (solve, kernel) over solid fraction x
    interval, measured cells (marker: outcome; ring: the prediction disagrees) beside the
    predicted boundary; the drag factor against h; the contact restitution against dt / T_R.
    The four maps share one legend, below the panels: the lattice fills each map, so a
    legend inside covered its rows."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # matplotlib: slow to import
    from matplotlib.figure import Figure  # matplotlib: slow to import
    fig = Figure(figsize=(15.0, 9.6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3)
    key = {}                                      # the maps' legend: label -> handle
    lattice = [c for c in result["cells"] if c["scene"] == "lattice"]
    scenes = [s for s in result["scenes"] if s["scene"] == "lattice"]
    phi = np.array([s["solid_fraction"] for s in scenes])
    intervals = sorted({c["interval"] for c in lattice})
    for ax, (solve, kernel) in zip(axes.flat[:4], [(s, k) for s in SOLVES for k in KERNELS]):
        ymin, ymax = 0.7 * intervals[0], 1.4 * intervals[-1]
        if solve == "lagged":
            bad = [s[kernel]["spectral_radius"] >= LAGGED_RHO_LIMIT for s in scenes]
            _shade(ax, phi, bad, "tab:red", "predicted to diverge: rho(W) >= 1")
        else:
            bad = [s[kernel]["lambda_min"] <= POSITIVE_DEFINITE_LIMIT for s in scenes]
            _shade(ax, phi, bad, "grey", "predicted to fail the solve: lambda_min(I + W) <= 0")
            hold = np.array([math.nan if s[kernel]["hold_max"] is None or
                             s[kernel]["lambda_min"] <= 0 else s[kernel]["hold_max"]
                             for s in scenes])
            ax.plot(phi, hold, "-", color="tab:red", label="predicted hold bound D_max")
            ax.fill_between(phi, np.where(np.isfinite(hold), hold, ymax), ymax,
                            where=np.isfinite(hold), color="tab:red", alpha=0.12)
            bed = [c for c in result["cells"] if c["scene"] == "bed" and
                   (c["solve"], c["kernel"], c["dt"]) == (solve, kernel, _case_dt(result))]
            for c in bed:
                marker, color = _MARK[c["outcome"]]
                ax.scatter([c["solid_fraction"]], [c["interval"]], marker="D" if marker == "o"
                           else marker, color=color, s=30, zorder=3,
                           label="the case's bed (diamond: stable)")
            if bed and bed[0]["hold_max"]:
                ax.plot(bed[0]["solid_fraction"] * np.array([0.8, 1.25]),
                        [bed[0]["hold_max"]] * 2, "-", color="tab:red", lw=2.5)
                ax.annotate("case bed", (bed[0]["solid_fraction"], bed[0]["hold_max"]),
                            textcoords="offset points", xytext=(-40, 6), fontsize=7)
        for outcome, (marker, color) in _MARK.items():
            sel = [c for c in lattice if (c["solve"], c["kernel"], c["outcome"]) ==
                   (solve, kernel, outcome)]
            if sel:
                ax.scatter([c["solid_fraction"] for c in sel], [c["interval"] for c in sel],
                           marker=marker, color=color, label=f"measured {outcome}", zorder=3)
        wrong = [c for c in lattice if (c["solve"], c["kernel"]) == (solve, kernel)
                 and not c["agrees"]]
        if wrong:
            ax.scatter([c["solid_fraction"] for c in wrong], [c["interval"] for c in wrong],
                       s=160, facecolors="none", edgecolors="tab:orange", zorder=4,
                       label="prediction disagrees")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(ymin, ymax)
        ax.set_xlabel("lattice solid fraction")
        ax.set_ylabel("update interval D (s)")
        ax.set_title(f"{solve}, {kernel}", fontsize=10)
        for handle, label in zip(*ax.get_legend_handles_labels()):
            key.setdefault(label, handle)
    ax = axes.flat[4]
    drag = result["drag"]
    h = np.array([r["h"] for r in drag])
    hh = np.geomspace(h.min(), h.max(), 200)
    ax.plot(hh, (1 - hh) / (1 + hh), "-", color="tab:blue", label="(1 - h)/(1 + h), trapezoid")
    ax.plot(hh, np.exp(-2 * hh), "--", color="grey", label="exp(-2h), exact")
    ax.plot(h, [r["measured_factor"] for r in drag], "o", color="black", label="measured")
    ax.axvline(DRAG_OSCILLATION_LIMIT, color="tab:red", lw=0.8)
    ax.axhline(0.0, color="grey", lw=0.5)
    ax.set_xscale("log")
    ax.set_xlabel("h = c dt / (2 m*)")
    ax.set_ylabel("per-step factor of v - v_terminal")
    ax.set_title("drag integration (one grain)", fontsize=10)
    ax.legend(fontsize=7)
    ax = axes.flat[5]
    contacts = result["contacts"]
    for speed in sorted({r["speed"] for r in contacts}):
        rows = [r for r in contacts if r["speed"] == speed]
        line, = ax.plot([r["dt_over_rayleigh"] for r in rows], [r["restitution"] for r in rows],
                        "o-", label=f"{speed:g} m/s")
        ax.axvline(rows[0]["verlet_limit_over_rayleigh"], color=line.get_color(), ls=":", lw=1)
    ax.axhline(contacts[0]["target"], color="grey", lw=0.8, label="material restitution")
    ax.axvline(RAYLEIGH_FRACTION, color="black", lw=0.8, ls="--", label="dem.timestep limit 0.3 T_R")
    ax.set_yscale("log")
    ax.set_xlabel("dt / T_R")
    ax.set_ylabel("measured restitution")
    ax.set_title("Hertz impact on a base grain (dotted: Verlet limit)", fontsize=10)
    ax.legend(fontsize=7)
    fig.suptitle(f"stability map, model {result['model']}: {MAP_COLUMNS} x {MAP_ROWS} hex "
                 f"lattice, {result['plan']['duration'] * 1e3:g} ms runs", fontsize=11)
    fig.tight_layout(rect=(0.0, 0.07, 1.0, 1.0))
    fig.legend(list(key.values()), list(key), loc="lower left", bbox_to_anchor=(0.01, 0.0),
               ncol=4, fontsize=8, frameon=False,
               title="the four stability maps (lagged / self-consistent x oseen / rpy)",
               title_fontsize=8, alignment="left")
    return fig


def _fmt(x, scale=1.0, digits=3):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        f"{x * scale:.{digits}g}"


def _hold_line(spacing: float, stable: list[float], bad: list[float], dmax) -> str:
    """What the intervals did at one spacing, beside the predicted hold bound D_max."""
    parts = [f"stable to {_fmt(max(stable), 1e3)} ms" if stable else "stable at no interval",
             f"diverged from {_fmt(min(bad), 1e3)} ms" if bad else "diverged at no interval",
             f"D_max {_fmt(dmax, 1e3)} ms" if dmax is not None else "no D_max predicted"]
    return f"{spacing:g} d: " + ", ".join(parts)


def _boundaries(result: dict) -> list[str]:
    """One line per (solve, kernel): measured boundary beside the predicted one."""
    lines = []
    cells = [c for c in result["cells"] if c["scene"] == "lattice"]
    scenes = {s["spacing"]: s for s in result["scenes"] if s["scene"] == "lattice"}
    for solve in SOLVES:
        for kernel in KERNELS:
            row = [c for c in cells if (c["solve"], c["kernel"]) == (solve, kernel)]
            ok = sum(c["agrees"] for c in row)
            sp = sorted(scenes)
            if solve == "lagged":
                fails = [s for s in sp if any(c["outcome"] != "stable" for c in row
                                              if c["spacing"] == s)]
                pred = [s for s in sp if scenes[s][kernel]["spectral_radius"] >= 1]
                text = ("measured: " + (f"a failure at spacings up to {_fmt(max(fails))} d"
                                        if fails else "no failure at any spacing tried")
                        + ", predicted (rho(W) >= 1) "
                        + (f"up to {_fmt(max(pred))} d (rho there "
                           f"{_fmt(scenes[max(pred)][kernel]['spectral_radius'])})" if pred
                           else "at no spacing tried"))
            else:
                fails = [s for s in sp if all(c["outcome"] != "stable" for c in row
                                              if c["spacing"] == s)]
                pred = [s for s in sp if scenes[s][kernel]["lambda_min"] <= 0]
                holds = []
                for s in sp:
                    stable = [c["interval"] for c in row if c["spacing"] == s and
                              c["outcome"] == "stable"]
                    bad = [c["interval"] for c in row if c["spacing"] == s and
                           c["outcome"] == "diverged"]
                    dmax = scenes[s][kernel]["hold_max"]
                    if bad and stable or (dmax is not None and 0 < dmax < max(
                            result["plan"]["intervals"])):
                        holds.append(_hold_line(s, stable, bad, dmax))
                if fails:
                    measured = f"every interval fails at spacings up to {_fmt(max(fails))} d"
                elif any(c["outcome"] != "stable" for c in row):
                    measured = "no spacing tried fails at every interval"
                else:
                    measured = "no interval failed at any spacing tried"
                text = (f"{measured}, predicted (lambda_min <= 0) "
                        + (f"up to {_fmt(max(pred))} d" if pred else "at no spacing tried")
                        + "; hold: "
                        + ("; ".join(holds) if holds else
                           "no bound inside the intervals mapped, no failure seen"))
            lines.append(f"- **{solve}, {kernel}** ({ok}/{len(row)} cells as predicted): {text}")
    return lines


def report(result: dict, case_name: str) -> str:
    """report.md: the boundaries in words, the map as a grid, the case's bed, drag, contacts."""
    cells = result["cells"]
    agree = sum(c["agrees"] for c in cells)
    out = [f"# Stability map: {case_name}, model {result['model']}"
           f"{' (--quick)' if result['quick'] else ''}", "",
           f"{len(cells)} runs ({result['lattice'][0]} x {result['lattice'][1]} hex lattice at "
           f"{len(result['plan']['spacings'])} spacings, {result['plan']['duration'] * 1e3:g} ms "
           f"each, initial velocities N(0, {result['noise'] * 1e3:g} mm/s); plus the case's bed), "
           f"{result['seconds']:.0f} s. {agree} of {len(cells)} cells as predicted.", "",
           "## Boundaries, measured beside predicted", ""]
    out += _boundaries(result)
    out += ["", "## The lattice map", "",
            "S stable, D diverged, F failed solve; lower case: the prediction disagrees. "
            "Columns: update interval (ms).", ""]
    intervals = result["plan"]["intervals"]
    head = "| spacing (d) | solid fraction | rho(W) | lambda_min oseen / rpy | D_max oseen / rpy (ms) | " + \
        " | ".join(f"{s} {k}" for s in ("lag", "s-c") for k in KERNELS) + " |"
    out += [head, "|" + "---|" * (5 + 2 * len(KERNELS))]
    for sc in (s for s in result["scenes"] if s["scene"] == "lattice"):
        groups = []
        for solve in SOLVES:
            for kernel in KERNELS:
                sym = []
                for iv in intervals:
                    c = next(c for c in cells if c["scene"] == "lattice" and c["spacing"] ==
                             sc["spacing"] and (c["solve"], c["kernel"], c["interval"]) ==
                             (solve, kernel, iv))
                    s = _SYMBOL[c["outcome"]]
                    sym.append(s if c["agrees"] else s.lower())
                groups.append("".join(sym))
        out.append(f"| {sc['spacing']:g} | {sc['solid_fraction']:.3f} | "
                   f"{sc['rpy']['spectral_radius']:.2f} | {sc['oseen']['lambda_min']:.3f} / "
                   f"{sc['rpy']['lambda_min']:.3f} | {_fmt(sc['oseen']['hold_max'], 1e3)} / "
                   f"{_fmt(sc['rpy']['hold_max'], 1e3)} | " + " | ".join(groups) + " |")
    out.append("")
    out.append("Intervals, in column order: " + ", ".join(f"{iv * 1e3:g}" for iv in intervals)
               + " ms.")
    bed = [c for c in cells if c["scene"] == "bed"]
    sc = next(s for s in result["scenes"] if s["scene"] == "bed")
    out += ["", "## The case's own bed", "",
            f"Median local solid fraction {sc['phi_median']:.2f} (max {sc['phi_max']:.2f}); "
            f"rho(W) {sc['rpy']['spectral_radius']:.1f}; lambda_min(I + W) oseen "
            f"{sc['oseen']['lambda_min']:.3f}, rpy {sc['rpy']['lambda_min']:.3f}; "
            f"tau_min {sc['tau_min'] * 1e3:.2f} ms; D_max (rpy) {_fmt(sc['rpy']['hold_max'], 1e3)} ms.",
            "", "| solve | kernel | interval (ms) | dt (us) | measured | at (s) | max speed (m/s) | "
            "predicted | agrees |", "|---|---|---|---|---|---|---|---|---|"]
    for c in bed:
        out.append(f"| {c['solve']} | {c['kernel']} | {c['interval'] * 1e3:g} | "
                   f"{c['dt'] * 1e6:g} | {c['outcome']} | {_fmt(c['at'], 1.0, 4)} | "
                   f"{c['max_speed']:.3g} | {c['predicted']} | {'yes' if c['agrees'] else 'no'} |")
    out += ["", "## Drag integration (trapezoidal rule, one grain)", "",
            "| h = c dt/(2 m*) | measured factor | (1-h)/(1+h) | exp(-2h) | "
            f"error after {DRAG_STEPS} steps (of v0) | measured | predicted |",
            "|---|---|---|---|---|---|---|"]
    for r in result["drag"]:
        out.append(f"| {r['h']:g} | {r['measured_factor']:.4f} | {r['trapezoid_factor']:.4f} | "
                   f"{r['exact_factor']:.3g} | {r['velocity_error']:.2g} | {r['outcome']} | "
                   f"{r['predicted']} |")
    out += ["", "## Contacts (a grain on a fixed base grain, head-on)", "",
            "| speed (m/s) | dt/T_R | restitution (target) | max overlap / r | measured | "
            "Verlet limit dt/T_R | predicted |", "|---|---|---|---|---|---|---|"]
    for r in result["contacts"]:
        out.append(f"| {r['speed']:g} | {r['dt_over_rayleigh']:g} | {r['restitution']:.3g} "
                   f"({r['target']:g}) | {r['max_overlap_over_radius']:.3g} | {r['outcome']} | "
                   f"{r['verlet_limit_over_rayleigh']:.2f} | {r['predicted']} |")
    return "\n".join(out) + "\n"


def write_map(result: dict, out_dir: Path, case_name: str) -> list[Path]:
    """stability.png, stability.csv, stability.json and report.md in out_dir."""
    folder = StabilityFolder(out_dir)
    folder.path.mkdir(parents=True, exist_ok=True)
    paths = folder.files()
    figure(result, paths[0])
    table = io.StringIO(newline="")
    w = csv.writer(table)
    w.writerow(CSV_COLUMNS)
    for c in result["cells"]:
        w.writerow(["" if c[k] is None else c[k] for k in CSV_COLUMNS])
    results.write_text(paths[1], table.getvalue())
    results.write_text(paths[2], json.dumps(_clean(result), indent=1, default=_json_default))
    results.write_text(paths[3], report(result, case_name))
    return paths
