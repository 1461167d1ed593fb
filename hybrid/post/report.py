"""Plain-text summary table of one run, beside the paper's values.

The paper's simulated values are of its 2D scene; the experiment's are of a 3D release
(radii: top-view circles, paper Fig. 3).  The table says which quantity this run's radii
are (summary key radii_measure, hybrid.core.metrics): a 2D run's x half-widths sit beside the
paper's Table 5, a 3D run's top-view circles beside the experiment's 38-42 / 32-36 mm.
"""
from __future__ import annotations


def _fmt(v, unit="", scale=1.0, digits=3):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, tuple):
        return "-".join(_fmt(x, "", scale, digits) for x in v) + unit
    return f"{v * scale:.{digits}g}{unit}"


def run_label(case) -> str:
    """How figures and reports name a run of ``case`` (hybrid.forces.run_name of its parts:
    its [run] model's preset with its [force_model] overrides)."""
    from hybrid.forces import parts_of, run_name  # fmm3dpy: slow to import
    return run_name(parts_of(case.run.model, case.force_model))


def summary_table(s: dict, label: str | None = None) -> str:
    """The summary of a run (as hybrid.core.runner builds it) as an aligned text table; ``label``:
    the run's name (run_label), default "model N" of its [run] model."""
    p, e = s["paper"], s["experiment"]
    f = s["features"]
    rows = [
        ("T1 (s)", _fmt(s["T1"]), _fmt(p["T1"]), _fmt(e["T1"])),
        ("T2 (s)", _fmt(s["T2"]), _fmt(p["T2"]), _fmt(e["T2"])),
        ("T2 - T1 (s)", _fmt(s["T2-T1"]), _fmt(p["T2-T1"]), _fmt(e["T2-T1"])),
        ("radius, all grains (mm)", _fmt(s["radius_all"], scale=1e3), _fmt(p["radius_all"], scale=1e3),
         _fmt(tuple(e["radius_all"]), scale=1e3)),
        ("radius, 90 % (mm)", _fmt(s["radius_90"], scale=1e3), _fmt(p["radius_90"], scale=1e3),
         _fmt(tuple(e["radius_90"]), scale=1e3)),
    ]
    for key, quantity in (("bouncing", "bouncing"), ("concentration_faster", "higher conc. faster"),
                          ("wall_effect", "wall effect")):
        val = f[key]["value"]
        rows.append((quantity, f"{_fmt(f[key]['yes'])} ({_fmt(val, digits=2)})", _fmt(p[key]), _fmt(e[key])))
    head = ("quantity", "this run", f"paper scene, model {s['model']}", "experiment")
    w = [max(len(r[i]) for r in rows + [head]) for i in range(4)]
    line = lambda r: "  ".join(c.ljust(w[i]) for i, c in enumerate(r))
    out = [f"{label or 'model %s' % s['model']}: {s['force_model']}",
           f"status: {s['status']} - {s['message']}",
           "", line(head), line(tuple("-" * x for x in w))] + [line(r) for r in rows]
    if not s["radii_final"]:
        out.append("(radii are of the last state, not of a settled pile)")
    if s.get("radii_measure"):
        out.append(f"radii: {s['radii_measure']}")
    if s.get("pile_centre"):
        cx, cz = s["pile_centre"]
        out.append(f"pile centre (x, z) = ({cx * 1e3:.3g}, {cz * 1e3:.3g}) mm from the release "
                   f"axis; the paper's simulated values are of its 2D scene, the experiment's "
                   f"are this 3D run's comparison")
    r = s.get("release_state")
    if r:
        how = " ".join(filter(None, (r.get("stored"), r["preparation"])))
        out.append(f"{how} bed at release ({r['release']}): {r['contacts']} contacts storing "
                   f"{r['elastic_energy']:.3g} J of elastic energy, the largest contact force "
                   f"{r['max_contact_force']:.3g} N ({r['max_contact_force_weights']:.3g} grain "
                   f"weights)")
    out.append("")
    out.append(f"wall time {s['wall_seconds']:.1f} s for {s['simulated_time']:.3f} s simulated "
               f"({s['steps']} steps, {s['particle_steps_per_second'] or 0:.3g} particle-steps/s)")
    d = s.get("disturbance")
    if d and d.get("hold_error_median") is not None:
        out.append(disturbance_line(d))
    v = s.get("validity")
    if v:
        out.append(f"validity: grain Re up to {v['grain_reynolds_max']:.3g}, cloud Re "
                   f"{v['cloud_reynolds']:.3g} - Stokes-flow models assume Re << 1")
    if d and d.get("validity"):
        out.append(oseen_validity_line(d["validity"]))
    return "\n".join(out)


def oseen_validity_line(v: dict) -> str:
    """The Oseenlet's validity numbers (OseenletDisturbance.report) in one sentence."""
    return (f"validity (oseenlet): Oseen length nu/|U| {v['oseen_length'] * 1e6:.3g} um (median "
            f"slip {v['slip_median']:.3g} m/s, grain Re {v['grain_reynolds_median']:.3g}) against "
            f"grain spacing {v['grain_spacing'] * 1e3:.3g} mm ({v['spacing_over_oseen_length']:.3g} "
            f"x) and cloud size {v['cloud_size'] * 1e3:.3g} mm ({v['cloud_over_oseen_length']:.3g} "
            f"x): Oseen's far field holds beyond a few d and nu/|U|; nearer neighbours sit in "
            f"the nonlinear near wake")


def disturbance_line(d: dict) -> str:
    """The fluid-velocity source's cost and the error budget it kept, in one sentence."""
    products = f"{d['matvecs'] / max(d['updates'], 1):.1f} products each, " if d.get("matvecs") else ""
    clock = (f"adaptive clock (hold tolerance {100 * d['hold_tolerance']:g} %): intervals "
             f"{d['interval_min'] * 1e3:.2g}-{d['interval_max'] * 1e3:.2g} ms (median "
             f"{d['interval_median'] * 1e3:.2g}), {d['rejected']} redone"
             if d["clock"] == "adaptive" else f"every {d['interval_median'] * 1e3:.3g} ms")
    solve = (f"; solve residual up to {d['solve_residual_max']:.1g} (tolerance {d['solve_tolerance']:.1g})"
             if d.get("solve_residual_max") is not None else "")
    return (f"{d['source']}: {d['updates']} updates, {clock}, {products}{d['seconds']:.1f} s; "
            f"holding u between updates errs by {100 * d['hold_error_median']:.2g} % (median; "
            f"95th percentile {100 * d['hold_error_p95']:.2g} %, max {100 * d['hold_error_max']:.2g} %)"
            f"{solve}")
