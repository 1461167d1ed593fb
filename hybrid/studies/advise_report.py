"""The advice of :mod:`hybrid.studies.advise` as text (stdout) and Markdown (advice.md)."""
from __future__ import annotations
from hybrid.studies.finite_re import summary_lines

from hybrid.core.layout import AdviceFolder


def time_ratio(cost: float, other_cost: float, other: str) -> str:
    """One cost (wall s per simulated s) against another's, in words whose number is the
    ratio above 1: "1.3x faster than OTHER" when it takes less time, "1.12x slower than
    OTHER" when more, "as fast as OTHER" when the two agree to the 3 digits shown.  Every
    speed ratio the advice prints goes through here (a speed-up of 0.89 printed as "0.89x
    faster" meant slower)."""
    if f"{cost / other_cost:.3g}" == "1":
        return f"as fast as {other}"
    if cost < other_cost:
        return f"{other_cost / cost:.3g}x faster than {other}"
    return f"{cost / other_cost:.3g}x slower than {other}"


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.2g} %"


def _cost(x) -> str:
    return "-" if x is None else f"{x:.3g}"


def _value(row: dict, key: str) -> str:
    v = row[key]
    return "-" if v is None else f"{v:.4g} {row['unit']}"


def _dimension_summary(dim: dict, tolerance: float) -> list[str]:
    """The dimension advice in sentences (shared by the text and advice.md)."""
    if not dim.get("available"):
        return [f"not compared: {dim['why']}"]
    c, cost = dim["counterpart"], dim["cost"]
    here, other = dim["case_dimension"], c["dimension"]
    needs = dim["needs_3d"]
    within = [r["outcome"] for r in dim["outcomes"] if r["within"]]
    if needs is None:
        verdict = f"whether 3D is needed is not known: {dim['measured_on']}"
    elif needs:
        verdict = (f"3D is needed for {', '.join(needs)} at {_pct(tolerance)} (2D suffices for "
                   f"{', '.join(within) or 'none'})")
    else:
        verdict = f"2D suffices: every outcome within {_pct(tolerance)}"
    lines = [verdict, f"the counterpart in {other}D: {c['count']} grains against the case's "
                      f"{dim['grains_2d'] if here == 2 else dim['grains_3d']} ({c['rule']})"]
    if "cost_3d" in cost:
        model = cost["model"]
        est = (f": {cost['cost_3d']:.3g} against {cost['cost_2d']:.3g} wall s per simulated s "
               f"({cost['source']}; " + (model["source"] if model["ratio"] is None else
                                         f"the cost model from the paper-scale runs would say "
                                         f"{time_ratio(model['ratio'], 1.0, '2D')}") + ")")
    elif "cost_3d_estimate" in cost:
        est = (f": ~{cost['cost_3d_estimate']:.3g} wall s per simulated s against the advised "
               f"configuration's pilot, {cost['cost_2d']:.3g} ({cost['source']})")
    else:
        est = f" ({cost['source']})"
    if cost["ratio"] is None:
        lines.append(f"what 3D costs against 2D is not known ({cost['source']})")
    elif here == 2:
        lines.append(f"3D: ~{time_ratio(cost['ratio'], 1.0, '2D')}{est}")
    else:
        saves = (f"2D would save ~{1 - 1 / cost['ratio']:.0%} of the cost" if cost["ratio"] > 1
                 else "2D would save nothing measurable")
        lines.append(f"{saves}: 3D ~{time_ratio(cost['ratio'], 1.0, 'its 2D counterpart')}{est}")
    if dim["outcomes"]:
        lines.append(f"outcomes measured on {dim['measured_on']}: " + "; ".join(
            f"{r['outcome']} {_value(r, 'value_2d')} (2D, sd {r['sd_2d']:.2g}) against "
            f"{_value(r, 'value_3d')} (3D): {100 * r['difference']:+.2g} %"
            for r in dim["outcomes"]))
    if dim["radii_caveat"]:
        lines.append(f"radii: {dim['radii_caveat']}")
    return lines


def _dimension_text(advice: dict) -> list[str]:
    dim = advice["dimension"]
    out = ["", "dimension (2D against 3D):"]
    out += [f"  {line}" for line in _dimension_summary(dim, advice["tolerance"])]
    if dim.get("counterpart_file"):
        out.append(f"  the counterpart's case file: {dim['counterpart_file']} (beside {AdviceFolder.ADVICE})")
    return out


def _dimension_markdown(advice: dict) -> list[str]:
    dim = advice["dimension"]
    lines = ["", "## Dimension", ""]
    lines += [f"- {line}" for line in _dimension_summary(dim, advice["tolerance"])]
    if not dim.get("available"):
        return lines
    if dim.get("counterpart_file"):
        lines.append(f"- the counterpart's case file: `{dim['counterpart_file']}` "
                     f"(`hybrid run {dim['counterpart_file']} --model N`)")
    if not dim["outcomes"]:
        return lines
    lines += ["", f"| outcome | 2D (mean, sd over beds 1-4) | 3D | 3D against 2D | within "
                  f"{_pct(advice['tolerance'])} | beyond the 2D spread |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['outcome']} | {_value(r, 'value_2d')} +- {r['sd_2d']:.2g} | "
              f"{_value(r, 'value_3d')} | {100 * r['difference']:+.2g} % | "
              f"{'yes' if r['within'] else '**no**'} | {'yes' if r['beyond_2d_spread'] else 'no'} |"
              for r in dim["outcomes"]]
    return lines


def _cloud_summary(advice: dict) -> list[str]:
    """The zeroth fidelity (hybrid.core.cloud_model) in sentences; none for an advice without it."""
    cm = advice.get("cloud_model")
    if cm is None:
        return []
    if not cm["available"]:
        return [f"not available: {cm['why']}"]
    spread = "; ".join(f"alpha {a}: T1 {v['T1']:.3f} s, radius {1e3 * v['radius']:.1f} mm"
                       for a, v in cm["range"].items())
    lines = [f"{cm['model']}, alpha {cm['entrainment']:g}: T1 {cm['T1']:.3f} s, radius at the "
             f"base {1e3 * cm['radius_all']:.1f} mm (90 %: {1e3 * cm['radius_90']:.1f} mm), "
             f"regime {cm['regime']}, in {cm['cost_ms']:.3g} ms",
             f"over the literature's alpha: {spread}"]
    if cm["note"]:
        lines.append(cm["note"])
    return lines


def _cloud_text(advice: dict) -> list[str]:
    lines = _cloud_summary(advice)
    if not lines:
        return []
    return ["", "zeroth fidelity (the cloud as one entraining thermal; docs/cloud_model.md):"] + [
        f"  {line}" for line in lines]


def _cloud_markdown(advice: dict) -> list[str]:
    lines = _cloud_summary(advice)
    if not lines:
        return []
    return ["", "## Zeroth fidelity: the cloud model", ""] + [f"- {line}" for line in lines]


def text_3d(advice: dict) -> str:
    """The report of ``hybrid advise`` on a 3D case: the dimension advice only."""
    cfg = advice["configuration"]
    out = [f"advice for {advice.get('case', 'the case')} (3D, tolerance {_pct(advice['tolerance'])}):",
           f"  configuration: {cfg['label']} (the case's own; the force-model screens and pilots "
           f"are made on a 2D scene: hybrid advise on its 2D counterpart)"]
    out += _dimension_text(advice)
    out += _cloud_text(advice)
    return "\n".join(out)


def markdown_3d(advice: dict) -> str:
    """advice.md of a 3D case."""
    lines = [f"# Advice for {advice.get('case', 'the case')} (3D)", "",
             f"Tolerance {_pct(advice['tolerance'])}; configuration: "
             f"{advice['configuration']['label']} (the case's own). The force-model screens "
             f"and pilots are made on a 2D scene: `hybrid advise` on the 2D counterpart."]
    return "\n".join(lines + _dimension_markdown(advice) + _cloud_markdown(advice)) + "\n"


def _candidate_rows(advice: dict) -> list[tuple[str, ...]]:
    rows = []
    chosen = advice["chosen"]["label"]
    for c in advice["candidates"]:
        verdict = c["verdict"]
        if verdict == "piloted":
            verdict = ("chosen" if c["label"] == chosen else
                       "within" if c.get("within") else "outside")
        rows.append((c["label"], verdict, _pct(c.get("error")), _cost(c.get("cost")),
                     c.get("why", "")))
    return rows


def _finite_text(advice: dict) -> list[str]:
    fr = advice.get("finite_reynolds")
    if fr is None:
        return []
    return ["", "finite Reynolds number (docs/physics.md):"] + [f"  {x}" for x in summary_lines(fr)]


def _finite_markdown(advice: dict) -> list[str]:
    fr = advice.get("finite_reynolds")
    if fr is None:
        return []
    return ["", "## Finite Reynolds number", "",
            "What each method lacks: docs/physics.md.", ""] + [f"- {x}" for x in summary_lines(fr)]


def text(advice: dict) -> str:
    """The readable report printed by ``hybrid advise``."""
    if "chosen" not in advice:
        return text_3d(advice)
    ch, d = advice["chosen"], advice["diagnostics"]
    out = [f"advice for {advice.get('case', 'the case')} (tolerance {_pct(advice['tolerance'])}):",
           f"  use {ch['label']}",
           "  case keys: " + ", ".join(f"[force_model] {k} = {v!r}"
                                       for k, v in ch["case_keys"]["force_model"].items()),
           f"  cost {ch['cost']:.3g} s per simulated s (reference {ch['reference_cost']:.3g}: "
           f"{time_ratio(ch['cost'], ch['reference_cost'], 'the reference')}), error against the "
           f"reference {_pct(ch['error'])}",
           f"  outcome compared: {advice['outcome']}", "",
           "diagnostics:",
           f"  {d['grains']} grains, release {d['release_height_diameters']:.0f} d above the base, "
           f"solid fraction median {d['solid_fraction_median']:.3g} (max {d['solid_fraction_max']:.3g})",
           f"  terminal speed {d['terminal_speed_hydrodynamic']:.3g} m/s hydrodynamic (grain Re "
           f"{d['reynolds_hydrodynamic']:.3g}), {d['terminal_speed_stokes']:.3g} m/s Stokes",
           f"  rho(W) {d['spectral_radius']:.3g}, lambda_min(I + W) {d['lambda_min']:.3g}, cloud "
           f"speed ~{d['cloud_speed']:.3g} m/s, cloud Re {d['cloud_reynolds']:.3g}, impact St "
           f"{d['impact_stokes']:.3g}", "",
           "not needed:"]
    out += [f"  {n['part']}: {n['why']} ({n['decided_by']})" for n in advice["not_needed"]] or ["  -"]
    out += ["", "screens (estimated change of the outcome when the part is dropped):"]
    out += [f"  {s['part']}: {s['decision']} ({_pct(s['estimate'])}{', exact' if s['exact'] else ''})"
            for s in advice["screens"]]
    out += ["", "candidates (error against the reference, cost in s per simulated s):"]
    for label, verdict, err, cost, why in _candidate_rows(advice):
        out.append(f"  {label:<70} {verdict:<13} {err:>8} {cost:>7}")
    out += ["", "outside validity:"]
    out += [f"  {v['part']}: {v['note']}" for v in advice["validity"] if v["outside"]] or ["  -"]
    if "dimension" in advice:
        out += _dimension_text(advice)
    out += _cloud_text(advice)
    out += _finite_text(advice)
    out.append(f"\nadvice took {advice['wall_seconds']:.0f} s")
    return "\n".join(out)


def markdown(advice: dict) -> str:
    """advice.md: the same content as tables."""
    if "chosen" not in advice:
        return markdown_3d(advice)
    ch = advice["chosen"]
    lines = [f"# Advice for {advice.get('case', 'the case')}", "",
             f"Tolerance {_pct(advice['tolerance'])}; reference: {advice['reference']['label']}.", "",
             f"**Use {ch['label']}**: " + ", ".join(f"`[force_model] {k} = \"{v}\"`"
                                                   for k, v in ch["case_keys"]["force_model"].items())
             + f". Cost {ch['cost']:.3g} s per simulated s (reference {ch['reference_cost']:.3g}: "
             f"{time_ratio(ch['cost'], ch['reference_cost'], 'the reference')}), "
             f"error {_pct(ch['error'])} ({advice['outcome']}).", "",
             "## Not needed", ""]
    lines += [f"- **{n['part']}**: {n['why']} (decided by the {n['decided_by']})"
              for n in advice["not_needed"]] or ["- nothing"]
    lines += ["", "## Screens", "", "| part | estimate | exact | decision | why |", "|---|---|---|---|---|"]
    lines += [f"| {s['part']} | {_pct(s['estimate'])} | {'yes' if s['exact'] else 'no'} | "
              f"{s['decision']} | {s['why']} |" for s in advice["screens"]]
    lines += ["", "## Candidates", "", "| configuration | verdict | error | cost (s/s) | why |",
              "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in _candidate_rows(advice)]
    lines += ["", "## Validity", "", "| part | outside | note |", "|---|---|---|"]
    lines += [f"| {v['part']} | {'**yes**' if v['outside'] else 'no'} | {v['note']} |"
              for v in advice["validity"]]
    if "dimension" in advice:
        lines += _dimension_markdown(advice)
    lines += _cloud_markdown(advice)
    lines += _finite_markdown(advice)
    lines += ["", "## Diagnostics", "", "| quantity | value |", "|---|---|"]
    lines += [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |"
              for k, v in advice["diagnostics"].items()]
    return "\n".join(lines) + "\n"
