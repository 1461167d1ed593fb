"""Where the Stokeslet superposition is outside its validity, and what to use instead, in numbers.

``hybrid advise``'s finite-Reynolds-number section (issue 17, item 4; docs/physics.md).  The
Stokeslet superposition of models 4 and 6 is a Stokes-flow construction: it holds where
inertia is negligible over the distances the grains interact across.  Oseen (1910): a body
moving at U disturbs the fluid as a Stokeslet only within the Oseen length l = nu / U; beyond
it the disturbance is a wake along the motion and a source-like 1/r^2 field across it
(Batchelor 1967, sect. 4.10), so a 1/r sum over grains farther apart than l overstates their
coupling.  Three numbers, each against its limit:

* the grain Reynolds number rho_f d w / mu at the lone grain's terminal speed w (limit 1,
  hybrid.forces.drag.STOKES_RE_LIMIT: Oseen's 3/16 Re drag correction is 19 % there);
* the Oseen length of a grain, nu / w, against the grains' median nearest spacing: outside
  where it is shorter (the neighbours sit in each other's wakes, not in a Stokeslet);
* the Oseen length of the cloud, nu / U_cloud, against the cloud's width (equivalently the
  cloud Reynolds number U_cloud width / nu against 1).

The finite-Re alternatives, each with its cost on this scene:

* the Navier-Stokes reference (hybrid.core.ns_reference; ``--fluid reference``): its cost per
  simulated second is a **pilot-calibrated model**, not a run: a few fluid steps of the
  scene's own grid with the bed's fluid fraction and drag resistance are timed (the Poisson
  solve's variable coefficients included), times the fluid steps per simulated second at the
  cloud's speed (the CFL rule of NavierStokesFluid, capped by [reference] dt), plus the DEM's
  own share, the cheapest piloted configuration's measured cost (every configuration carries
  the same DEM).  Wall time, like the pilots' costs (the CPU time of the timed steps is kept
  beside it: on a loaded machine the two differ by the load).  The steps use the bed's
  packed fraction and the speed of the whole cloud on every axis, so the estimate is of the
  fall, and on the high side;
* the cloud model (hybrid.core.cloud_model), its measured milliseconds;
* the finite-Re disturbance law ``disturbance = "oseenlet"``, named only where it is
  registered (``"oseenlet" in FLUID_VELOCITY_SOURCES``); its cost is estimated as the
  Stokeslet configuration's (the reference pilot's) times OSEENLET_COST_RATIO.
"""
from __future__ import annotations

import math
import time

import numpy as np

from hybrid.forces import FLUID_VELOCITY_SOURCES, models_text, presets_with
from hybrid.forces.drag import STOKES_RE_LIMIT
from hybrid.errors import CaseError

#: the finite-Re disturbance law's registry name (issue 17, item 3; branch oseenlet)
OSEENLET = "oseenlet"
#: the oseenlet law's cost over the Stokeslet's, measured on the paper bed (seed 1, model 4,
#: loaded machine): 114.5 s wall to settling at ~2.5 s simulated (branch oseenlet,
#: docs/oseenlet.md), ~46 s per simulated s, against model 4's 11.3 (docs/pareto.md): ~4
OSEENLET_COST_RATIO = 4.0
#: fluid steps timed by the Navier-Stokes pilot, after one untimed (numba's cache load)
PILOT_STEPS = 3


def oseen_lengths(case, diag: dict) -> dict:
    """The validity numbers from advise's diagnostics (m, -): grain Re and Oseen length at the
    lone grain's hydrodynamic terminal speed, spacing (median nearest distance), cloud Re and
    Oseen length at the cloud speed, cloud width; each ``*_outside`` against its limit."""
    f, d = case.fluid, case.grains.diameter
    nu = f.viscosity / f.density
    w = diag["terminal_speed_hydrodynamic_lone"]
    u_cloud = diag["cloud_speed"]
    spacing = (diag["nearest_spacing_diameters"] * d
               if diag["nearest_spacing_diameters"] is not None else None)
    out = {"grain_reynolds": d * w / nu, "grain_oseen_length": nu / w,
           "spacing": spacing, "cloud_reynolds": diag["cloud_width"] * u_cloud / nu,
           "cloud_oseen_length": nu / u_cloud, "cloud_width": diag["cloud_width"]}
    out["grain_reynolds_outside"] = out["grain_reynolds"] > STOKES_RE_LIMIT
    out["spacing_outside"] = spacing is not None and out["grain_oseen_length"] < spacing
    out["cloud_outside"] = out["cloud_oseen_length"] < out["cloud_width"]
    out["outside"] = bool(out["grain_reynolds_outside"] or out["spacing_outside"]
                          or out["cloud_outside"])
    return out


def navier_stokes_cost(case, bed: np.ndarray, diag: dict, dem_cost: float | None) -> dict:
    """The Navier-Stokes reference's estimated cost on this scene (s per simulated s): a
    pilot of PILOT_STEPS fluid steps on the scene's grid (see the module text); ``available``
    False with ``why`` where the case cannot run it (hybrid.core.ns_reference.check_case)."""
    from hybrid.core import ns_reference  # py-pde: slow to import
    try:
        src = ns_reference.source_of(case, "advise's pilot")
    except CaseError as exc:
        return {"available": False, "why": str(exc)}
    g, r = case.grains, case.reference
    s, t = src.ns, src.transfer
    dim = s.grid.dim
    d = g.diameter
    pos = np.ascontiguousarray(bed[:, :dim], dtype=np.float64)
    lower, upper = np.asarray(s.grid.lower), np.asarray(s.grid.upper)
    st = t.stencils(np.clip(pos, lower, upper))
    volume = np.full(len(pos), math.pi / 6.0 * d ** 3) / src.depth
    eps = np.maximum(1.0 - t.solid_fraction(st, volume), ns_reference.FRACTION_FLOOR)
    # each grain's drag coefficient at its terminal speed: c = buoyant weight / w (N s/m)
    weight = (g.density - case.fluid.density) * math.pi / 6.0 * d ** 3 * case.scene.gravity
    beta = t.spread(st, np.full(len(pos), weight / diag["terminal_speed_hydrodynamic"]) / src.depth)
    u = diag["impact_speed"]
    h = s.grid.spacing
    nu = case.fluid.viscosity / case.fluid.density
    # NavierStokesFluid's step at the cloud's speed: cfl x min(advective, viscous), <= dt
    step = min(src.cfl * min(1.0 / (u * sum(1.0 / x for x in h)),
                             1.0 / (4.0 * nu * sum(x ** -2 for x in h))), r.dt)
    s.step(step, fraction=eps, resistance=beta)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(PILOT_STEPS):
        s.step(step, fraction=eps, resistance=beta)
    per_step = (time.perf_counter() - t0) / PILOT_STEPS
    cpu_per_step = (time.process_time() - c0) / PILOT_STEPS
    fluid = per_step / step
    return {"available": True, "cells": int(np.prod(s.grid.shape)), "shape": list(s.grid.shape),
            "cell_size": min(h), "fluid_step": step, "seconds_per_fluid_step": per_step,
            "cpu_seconds_per_fluid_step": cpu_per_step,
            "fluid_seconds_per_simulated_second": fluid, "dem_seconds_per_simulated_second": dem_cost,
            "seconds_per_simulated_second": fluid + (dem_cost or 0.0),
            "how": f"pilot-calibrated estimate: {PILOT_STEPS} timed fluid steps of the scene's "
                   f"grid with the bed's fraction and resistance, x {1.0 / step:.0f} steps per "
                   f"simulated s (CFL {src.cfl:g} at {u:.3g} m/s, at most [reference] dt "
                   f"{r.dt:g} s), "
                   + ("+ the DEM's share (the cheapest piloted configuration)" if dem_cost is not None
                      else "the fluid alone (no DEM pilot here: add the DEM's own cost)")}


def finite_reynolds(case, bed: np.ndarray, diag: dict, cloud: dict | None,
                    disturbance_cost: float | None, dem_cost: float | None) -> dict:
    """advise's finite-Re section: ``validity`` (oseen_lengths) and ``alternatives``, a list of
    {name, what, cost, cost_unit, how, valid}: the Navier-Stokes reference, the cloud model
    (from advise's zeroth rung ``cloud``), and the oseenlet law where it is registered;
    disturbance_cost / dem_cost: the measured s per simulated s of the Stokeslet reference
    pilot and of the cheapest piloted configuration (None where not piloted)."""
    val = oseen_lengths(case, diag)
    alts = []
    ns = navier_stokes_cost(case, bed, diag, dem_cost)
    alts.append({"name": "Navier-Stokes reference (hybrid run CASE --fluid reference)",
                 "what": "volume-averaged Navier-Stokes two-way coupled to the DEM: inertia, "
                         "wakes on the grid's scale, the cloud's entrainment, the fluid fraction",
                 "cost": ns.get("seconds_per_simulated_second"), "cost_unit": "s per simulated s",
                 "how": ns.get("how") or f"not available: {ns['why']}",
                 "valid": "any Re the grid resolves (cells 1.5 d or more; no turbulence model)",
                 "detail": ns})
    if cloud and cloud.get("available"):
        alts.append({"name": "cloud model (zeroth rung above)",
                     "what": "the cloud as one entraining thermal: T1 and radius, no grains",
                     "cost": cloud["cost_ms"] * 1e-3, "cost_unit": "s per prediction",
                     "how": "measured", "valid": "cloud Re >= 1e3 (a turbulent thermal)"})
    if OSEENLET in FLUID_VELOCITY_SOURCES:
        alts.append({"name": f'[force_model] disturbance = "{OSEENLET}"',
                     "what": "each grain's Oseen far field (the wake along its slip, the "
                             "source-like lateral decay), the Stokeslet as Re -> 0",
                     "cost": None if disturbance_cost is None else OSEENLET_COST_RATIO * disturbance_cost,
                     "cost_unit": "s per simulated s",
                     "how": f"estimate: the Stokeslet reference pilot's measured cost x "
                            f"{OSEENLET_COST_RATIO:g}, their ratio on the paper bed",
                     "valid": "grains farther apart than a few d and than nu/U; steady wakes"})
    return {"validity": val, "alternatives": alts,
            "stokeslet_models": models_text(presets_with(disturbance="stokeslet"))}


def summary_lines(fr: dict) -> list[str]:
    """The section in sentences (advise_report prints them)."""
    v = fr["validity"]
    mm = lambda x: f"{1e3 * x:.3g} mm"
    spacing = "-" if v["spacing"] is None else mm(v["spacing"])
    verdict = "outside its validity" if v["outside"] else "within its validity"
    lines = [f"the Stokeslet superposition ({fr['stokeslet_models']}) is {verdict} here: grain Re "
             f"{v['grain_reynolds']:.3g} (limit {STOKES_RE_LIMIT:g}); the grain's Oseen length nu/w "
             f"{mm(v['grain_oseen_length'])} against a spacing of {spacing}; the cloud's nu/U "
             f"{mm(v['cloud_oseen_length'])} against its width {mm(v['cloud_width'])} (cloud Re "
             f"{v['cloud_reynolds']:.3g})"]
    for a in fr["alternatives"]:
        cost = "-" if a["cost"] is None else f"{a['cost']:.3g} {a['cost_unit']}"
        lines.append(f"{a['name']}: {a['what']}; cost {cost} ({a['how']}); valid: {a['valid']}")
    return lines
