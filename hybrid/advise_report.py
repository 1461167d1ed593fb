"""The advice of :mod:`hybrid.advise` as text (stdout) and Markdown (advice.md)."""
from __future__ import annotations


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.2g} %"


def _cost(x) -> str:
    return "-" if x is None else f"{x:.3g}"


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


def text(advice: dict) -> str:
    """The readable report printed by ``hybrid advise``."""
    ch, d = advice["chosen"], advice["diagnostics"]
    out = [f"advice for {advice.get('case', 'the case')} (tolerance {_pct(advice['tolerance'])}):",
           f"  use {ch['label']}",
           f"  case keys: " + ", ".join(f"[force_model] {k} = {v!r}"
                                       for k, v in ch["case_keys"]["force_model"].items()),
           f"  cost {ch['cost']:.3g} s per simulated s (reference {ch['reference_cost']:.3g}: "
           f"{ch['speedup']:.2g}x faster), error against the reference {_pct(ch['error'])}",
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
    out.append(f"\nadvice took {advice['wall_seconds']:.0f} s")
    return "\n".join(out)


def markdown(advice: dict) -> str:
    """advice.md: the same content as tables."""
    ch = advice["chosen"]
    lines = [f"# Advice for {advice.get('case', 'the case')}", "",
             f"Tolerance {_pct(advice['tolerance'])}; reference: {advice['reference']['label']}.", "",
             f"**Use {ch['label']}**: " + ", ".join(f"`[force_model] {k} = \"{v}\"`"
                                                   for k, v in ch["case_keys"]["force_model"].items())
             + f". Cost {ch['cost']:.3g} s per simulated s (reference {ch['reference_cost']:.3g}), "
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
    lines += ["", "## Diagnostics", "", "| quantity | value |", "|---|---|"]
    lines += [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |"
              for k, v in advice["diagnostics"].items()]
    return "\n".join(lines) + "\n"
