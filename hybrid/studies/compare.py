"""``hybrid compare --reference``: the cheap models against the two-way coupled resolved fluid.

Runs the reference (the case's drag law and added mass, the resolved fluid in place of the
disturbance: the Stokes/Brinkman or the Navier-Stokes fluid, as [reference] physics chooses,
hybrid.core.ns_reference.choose_physics; the report says which and why), evaluates at its
snapshots what each cheap model says the fluid velocity at every grain is
(hybrid.studies.fluid_errors), runs each cheap model from the same bed for its cost and its outcome,
and writes report.md, report.json and accuracy_vs_cost.png, with the paper's experiment
(hybrid.core.paper) beside the reference and the models.

The reference's fluid velocity at a grain is the kernel-interpolated grid velocity minus the
grain's own one-step contribution, s F / depth, with s measured on the reference's own fluid
(hybrid.studies.fluid_errors.reference_mobility): for the Navier-Stokes fluid its kernel transfer and
the step it last took, not the Stokes solver's.  2D only: a 3D comparison would need the 3D
Navier-Stokes reference to settling (505 CPU s on the experiment,
docs/navier_stokes_reference.md) beside models 4 and 6 in 3D (minutes each) and a 3D version
of the per-grain superpositions; ``hybrid run CASE --fluid reference`` runs that reference
alone (hybrid.cli refuses compare in 3D and says so; docs/physics.md).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hybrid.core import paper, results
from hybrid.studies.fluid_errors import GROUPS, STILL_FLUID, STOKESLET, SnapshotComparer, reference_mobility
from hybrid.forces import PRESETS
from hybrid.core.layout import CompareFolder
from hybrid.core.observers.progress import PROGRESS
from hybrid.core.runner import _jsonable, run_scene

OUTCOMES = ("T1", "T2", "radius_all", "radius_90")


def _final_xrange(summary_series: np.ndarray) -> float | None:
    return float(summary_series[-1, 1]) if len(summary_series) else None


def run_compare(case, bed, models, out_dir: Path, snapshot_interval: float = 0.02,
                cell_size: float | None = None, show_progress: bool = True,
                case_name: str = "case") -> dict:
    """Run the comparison and write report.md, report.json and accuracy_vs_cost.png into
    out_dir, which becomes a results folder (hybrid.core.layout.CompareFolder.open: a non-empty
    folder that is not one is refused, DataFileError); ``hybrid compare`` claims it first."""
    folder = CompareFolder(out_dir).open()
    g = case.grains
    ref_model = case.run.model
    mobility = reference_mobility(case, cell_size, ref_model)
    comparer = SnapshotComparer(case.fluid.viscosity, case.reference.grain_depth,
                                g.diameter, mobility.value, case_disturbance=case.disturbance)
    next_snap = [snapshot_interval]

    def on_sample(sim, forces):
        if sim.time + 1e-12 < next_snap[0] or forces.state is None:
            return
        next_snap[0] += snapshot_interval
        n = g.count
        st = forces.state
        comparer.mobility = mobility.at(forces.model.disturbance)
        phi = st.solid_fraction if np.any(st.solid_fraction) else forces.solid_fraction(sim)
        comparer(sim.time, sim.grains.pos[:n].copy(), sim.grains.vel[:n].copy(),
                 st.fluid_velocity.copy(), forces.drag_force(sim), phi)
        comparer.snapshots[-1]["self_mobility"] = comparer.mobility

    if show_progress:
        PROGRESS.info("[compare] reference run (model %s's drag and added mass, resolved "
                      "fluid: %s, because %s)", ref_model, mobility.physics, mobility.why)
    ref = run_scene(case, bed, model=ref_model, fluid="reference", on_sample=on_sample,
                    show_progress=show_progress, case_name=case_name, cell_size=cell_size)
    runs = {"reference": ref.summary}
    series = {"reference": ref.series}
    for m in models:
        if show_progress:
            PROGRESS.info("[compare] model %s", m)
        r = run_scene(case, bed, model=m, show_progress=show_progress, case_name=case_name)
        runs[f"model {m}"] = r.summary
        series[f"model {m}"] = r.series
    report = _build_report(case_name, runs, series, comparer, mobility.value, models)
    report["physics"] = {"reference": mobility.physics, "why": mobility.why,
                         "self_mobility": ("m/s per N/m per second of fluid step"
                                           if mobility.physics == "navier-stokes" else "m/s per N/m")}
    report["experiment"] = {k: paper.values("experiment")[k] for k in OUTCOMES}
    nu = case.fluid.viscosity / case.fluid.density
    t_fall = ref.summary["T1"] or ref.summary["simulated_time"]
    width = float(ref.series[0, 1]) if len(ref.series) else g.diameter
    report["viscous_diffusion"] = {"length_over_fall": float(np.sqrt(nu * t_fall)),
                                   "fall_time": t_fall, "grain_diameter": g.diameter,
                                   "cloud_width": width,
                                   "cloud_diffusion_time": width ** 2 / nu}
    results.write_text(folder.report_data, json.dumps(_jsonable(report), indent=2))
    results.write_text(folder.report, _markdown(report))
    _chart(report, folder.chart)
    return report


def _model_prediction_key(model: int) -> str:
    """The fluid-velocity prediction of preset ``model`` among the comparer's."""
    return STILL_FLUID if PRESETS[model].disturbance == "none" else STOKESLET


def _build_report(case_name, runs, series, comparer, mobility, models) -> dict:
    ref = runs["reference"]
    snaps = comparer.snapshots
    preds = list(snaps[0]["errors"]) if snaps else []
    mean_err = {}
    for p in preds:
        vals = [s["errors"][p]["core"]["rel_l2"] for s in snaps if s["errors"][p]["core"]["rel_l2"] is not None]
        vals += [s["errors"][p]["edge"]["rel_l2"] for s in snaps if s["errors"][p]["edge"]["rel_l2"] is not None]
        mean_err[p] = float(np.median(vals)) if vals else None
    outcome = {}
    for name, s in runs.items():
        row = {k: s[k] for k in OUTCOMES}
        row["xrange_final"] = _final_xrange(series[name])
        row["seconds_per_simulated_second"] = s["seconds_per_simulated_second"]
        row["status"] = s["status"]
        if name != "reference":
            row["difference"] = {k: (None if row[k] is None or ref.get(k) is None else row[k] - ref[k])
                                 for k in OUTCOMES}
            row["difference"]["xrange_final"] = (None if row["xrange_final"] is None else
                                                 row["xrange_final"] - _final_xrange(series["reference"]))
            row["fluid_velocity_error"] = mean_err.get(_model_prediction_key(int(name.split()[1])))
        outcome[name] = row
    return {"case": case_name, "reference": ref["force_model"], "self_mobility": mobility,
            "mean_vy_end": float(series["reference"][-1, 3]) if len(series["reference"]) else None,
            "snapshots": snaps, "median_rel_l2_error": mean_err, "outcomes": outcome,
            "validity": ref.get("validity"), "models": models,
            "disturbance_hold": ref.get("disturbance")}


def _fmt(v, scale=1.0, digits=3):
    return "-" if v is None else f"{v * scale:.{digits}g}"


def _range_mm(v) -> str:
    """An experiment's value (m) or range (lo, hi) in mm."""
    if isinstance(v, (tuple, list)):
        return f"{v[0] * 1e3:g}-{v[1] * 1e3:g}"
    return _fmt(v, 1e3)


def _markdown(r: dict) -> str:
    ph = r.get("physics") or {}
    lines = [f"# Cheap fluid models against the resolved reference: {r['case']}", "",
             f"Reference: {r['reference']}.", ""]
    if ph:
        name = {"stokes": "Stokes/Brinkman (zero Reynolds number)",
                "navier-stokes": "Navier-Stokes (volume-averaged, finite Reynolds number)"}
        lines += [f"Reference physics: {name[ph['reference']]}, because {ph['why']}.", ""]
    lines += ["## Fluid velocity at the grains", "",
              "Relative L2 error of each model's fluid velocity at the grains against the "
              "reference's (grid velocity minus each grain's own contribution), at each "
              "snapshot; core / edge / near base.", ""]
    snaps = r["snapshots"]
    if snaps:
        preds = list(snaps[0]["errors"])
        lines.append("| t (s) | " + " | ".join(preds) + " |")
        lines.append("|---" * (len(preds) + 1) + "|")
        for s in snaps:
            cells = ["/".join(_fmt(s["errors"][p][g]["rel_l2"], digits=2) for g in GROUPS) for p in preds]
            lines.append(f"| {s['time']:.3f} | " + " | ".join(cells) + " |")
    lines += ["", "## What the error does to the outcome", "",
              "| run | T1 (s) | T2 (s) | R_all (mm) | R_90 (mm) | final xrange (mm) | "
              "s per simulated s | fluid-velocity error |", "|---|---|---|---|---|---|---|---|"]
    for name, o in r["outcomes"].items():
        lines.append(f"| {name} | {_fmt(o['T1'])} | {_fmt(o['T2'])} | {_fmt(o['radius_all'], 1e3)} | "
                     f"{_fmt(o['radius_90'], 1e3)} | {_fmt(o['xrange_final'], 1e3)} | "
                     f"{_fmt(o['seconds_per_simulated_second'])} | {_fmt(o.get('fluid_velocity_error'), digits=2)} |")
    e = r.get("experiment")
    if e:
        lines.append(f"| experiment (paper, 3D release) | {_fmt(e['T1'])} | {_fmt(e['T2'])} | "
                     f"{_range_mm(e['radius_all'])} | {_range_mm(e['radius_90'])} | - | - | - |")
    v = r.get("validity") or {}
    lines += ["", "## Where Stokes flow stops holding", "",
              f"Grain Reynolds number up to {_fmt(v.get('grain_reynolds_max'))}, cloud Reynolds "
              f"number {_fmt(v.get('cloud_reynolds'))}. Stokeslets and Stokes drag assume "
              "Re << 1; above Re ~ 1 inertia, absent from them, matters."]
    if ph.get("reference") == "navier-stokes":
        lines[-1] += (" The reference here is the Navier-Stokes fluid, which carries that "
                      "inertia (advection, wakes, the cloud's entrainment; not the flow around "
                      "each grain, which its drag law stands for): these errors include what "
                      "the Stokes superposition leaves out at this Reynolds number.")
    else:
        lines[-1] += (" The reference here is the Stokes/Brinkman fluid, itself without "
                      "inertia, so these errors measure the approximation *within* Stokes flow, "
                      "not the distance to real water; [reference] physics = \"navier-stokes\" "
                      "(or \"auto\" at Re > 1) measures against a finite-Re fluid.")
    vd = r.get("viscous_diffusion")
    if vd:
        lines += ["", f"Steady Stokes superposition also assumes the flow has had time to diffuse "
                  f"over the cloud: in the fall time ({_fmt(vd['fall_time'])} s) viscosity carries "
                  f"momentum only {_fmt(vd['length_over_fall'], 1e3)} mm (grain diameter "
                  f"{_fmt(vd['grain_diameter'], 1e3)} mm, cloud width {_fmt(vd['cloud_width'], 1e3)} mm; "
                  f"the cloud's viscous time is {_fmt(vd['cloud_diffusion_time'])} s)."]
        if vd["length_over_fall"] < vd["cloud_width"]:
            lines[-1] += (" Here it is shorter than the cloud, so a steady Stokeslet sum of the "
                          "grains' actual drag forces (3D or 2D rows above) must overshoot the "
                          "unsteady flow; the paper's superposition of Stokes strengths, weaker by "
                          "the ratio of Stokes to actual drag, is not bound to.")
    lines.append("")
    return "\n".join(lines)


def _chart(r: dict, path: Path) -> None:
    import matplotlib  # matplotlib: ~1.6 s to import, only figures need it
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib: ~1.6 s to import, only figures need it
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, o in r["outcomes"].items():
        x = o["seconds_per_simulated_second"]
        y = 0.0 if name == "reference" else o.get("fluid_velocity_error")
        if x is None or y is None:
            continue
        ax.scatter([x], [y], s=50)
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(6, 4))
    ax.set_xscale("log")
    ax.set_xlabel("wall time per simulated second (s)")
    ax.set_ylabel("fluid-velocity error at the grains\n(median relative L2; reference = 0)")
    ax.set_title(f"Accuracy against cost: {r['case']}")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    results.write_atomic(path, lambda fh: fig.savefig(fh, dpi=120, format="png"))
    plt.close(fig)
