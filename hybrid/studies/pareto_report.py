"""Figures and report.md of ``hybrid pareto``, drawn from the pareto.json dict alone.

The dict describes itself (hybrid.studies.pareto._assemble): "panels" {letter: reference},
"quantities" (the last is the outcome error), "fluid" (the fluid-velocity key),
"good_enough" (the "within" threshold), "points", "fronts", "cheapest_within".
"""
from __future__ import annotations

from pathlib import Path

from hybrid.core import results
from hybrid.forces import presets_with
from hybrid.core.layout import ParetoFolder

#: Errors of exactly 0 are drawn at this value on the logarithmic error axes.
ERROR_FLOOR = 1e-4
#: Failed configurations are drawn at this error, above every real point.
FAILED_Y = 3.0
#: Keys of the outcome error (largest over T1, T2 and the radii) and of the fluid velocity.
OUTCOME = "outcome"
FLUID = "fluid_velocity"
LABELS = {"T1": "T1", "T2": "T2", "radius_all": "radius, all grains",
          "radius_90": "radius, 90 % of the grains", FLUID: "fluid velocity at the grains",
          OUTCOME: "outcome (largest of T1, T2, both radii)"}
#: Matplotlib colours: one per force model, grey for the resolved reference.
COLOURS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green", 4: "tab:red", 5: "tab:purple",
           6: "tab:brown", None: "0.35"}


def _quantities(report) -> list[str]:
    """The single quantities (T1, T2, radii, fluid velocity), without the outcome error."""
    return [q for q in report["quantities"] if q != OUTCOME]


def _marker(pt) -> str:
    return "s" if pt["tight"] else "^" if pt["fluid"] == "reference" else "o"


def _colour(pt) -> str:
    return COLOURS.get(pt["model"] if pt["fluid"] != "reference" else None)


def key_numbers(report: dict) -> dict[str, int]:
    """The number that stands for each configuration on the charts (1, 2, ... in the
    order of report["points"]), listed with its name in the key below them and in
    report.md's table: a name beside every point overprinted its neighbours'."""
    return {name: k for k, name in enumerate(report["points"], start=1)}


#: Offsets (points) tried for a point's number, nearest first: rings of eight directions.
LABEL_OFFSETS = tuple((r * dx, r * dy) for r in (6, 11, 17, 24, 32)
                      for dx, dy in ((1, 1), (1, -1), (-1, 1), (-1, -1), (1, 0), (-1, 0),
                                     (0, 1), (0, -1)))
#: Font size (pt) of the numbers at the points.
NUMBER_SIZE = 7


def _overlap(a, b) -> float:
    """Area (pixels^2) common to two matplotlib Bboxes."""
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return max(w, 0.0) * max(h, 0.0)


def place_numbers(ax, marks: list[tuple[float, float, str, str]], renderer) -> None:
    """Write each (x, y, text, colour) of ``marks`` beside its point at the first of
    LABEL_OFFSETS where it covers no number placed before and no point's marker and stays
    inside ``ax`` (else where it covers least); a thin leader line joins a number set off
    beyond the nearest ring to its point.  The axes' limits and position must be final."""
    from matplotlib.transforms import Bbox  # matplotlib: slow to import
    inside = ax.get_window_extent(renderer)
    px = ax.figure.dpi / 72.0                              # pixels per point
    half = 3.5 * px                                        # a marker's half width
    avoid = [Bbox.from_extents(u - half, v - half, u + half, v + half)
             for u, v in ax.transData.transform([(x, y) for x, y, *_ in marks])]
    for x, y, text, colour in marks:
        best = None
        for n, (dx, dy) in enumerate(LABEL_OFFSETS):
            t = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points",
                            fontsize=NUMBER_SIZE, color=colour, ha="left" if dx > 0 else
                            "right" if dx < 0 else "center", va="bottom" if dy > 0 else
                            "top" if dy < 0 else "center")
            box = t.get_window_extent(renderer).expanded(1.0, 1.0).padded(1.5 * px)
            t.remove()
            cost = sum(_overlap(box, b) for b in avoid) + box.width * box.height - _overlap(
                box, inside)
            if best is None or cost < best[0]:
                best = (cost, n, box)
            if cost == 0:
                break
        _, n, box = best
        dx, dy = LABEL_OFFSETS[n]
        ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points",
                    fontsize=NUMBER_SIZE, color=colour,
                    ha="left" if dx > 0 else "right" if dx < 0 else "center",
                    va="bottom" if dy > 0 else "top" if dy < 0 else "center",
                    arrowprops=None if n < 8 else {"arrowstyle": "-", "lw": 0.4,
                                                    "color": colour, "shrinkA": 0,
                                                    "shrinkB": 3})
        avoid.append(box)


def _panel(ax, report, panel, q, labels: str) -> list[tuple[float, float, str, str]]:
    """One subplot: every configuration at (mean cost, mean error) with seed min-max bars;
    the Pareto front; failed configurations at FAILED_Y.  Returns the marks for
    place_numbers, once the layout is final: the key number of every point (labels "all")
    or of the front's points ("front")."""
    from matplotlib.ticker import NullFormatter  # matplotlib: slow to import
    pts = report["points"]
    front = report["fronts"][panel][q]
    number = key_numbers(report)
    marks = []
    for name, pt in pts.items():
        c = pt["cost"]
        if c["mean"] is None:
            continue
        xerr = [[c["mean"] - c["min"]], [c["max"] - c["mean"]]]
        if pt["status"] == "failed":
            ax.scatter([c["mean"]], [FAILED_Y], marker="x", s=60, color="crimson", zorder=4)
            marks.append((c["mean"], FAILED_Y, str(number[name]), "crimson"))
            continue
        e = pt["errors"].get(panel, {}).get(q)
        if e is None or e["mean"] is None:
            continue
        y = max(e["mean"], ERROR_FLOOR)
        yerr = [[y - max(e["min"], ERROR_FLOOR)], [max(e["max"], ERROR_FLOOR) - y]]
        ax.errorbar([c["mean"]], [y], xerr=xerr, yerr=yerr, fmt=_marker(pt), ms=6,
                    color=_colour(pt), mfc="white" if name not in front else None, capsize=2,
                    lw=0.8, zorder=3)
        if labels == "all" or name in front:
            marks.append((c["mean"], y, str(number[name]), "black"))
    xy = [(pts[n]["cost"]["mean"], max(pts[n]["errors"][panel][q]["mean"], ERROR_FLOOR))
          for n in front]
    if xy:
        xs, ys = zip(*xy)
        ax.step(xs, ys, where="post", color="k", lw=1.2, alpha=0.6, zorder=2)
    ax.axhline(report["good_enough"], color="0.5", ls="--", lw=0.8)
    ax.axhline(FAILED_Y / 1.6, color="crimson", lw=0.5, alpha=0.4)
    exp = experiment_line(report, panel, q)
    if exp is not None:
        ax.axhline(max(exp, ERROR_FLOOR), color="tab:olive", ls="-.", lw=1.2)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())  # over a narrow range they overprint
    ax.grid(True, which="both", alpha=0.25)
    return marks


def experiment_line(report: dict, panel: str, q: str) -> float | None:
    """The error (-) at which panel (b) draws the experiment: the reference's own mean error
    against it in quantity q (hybrid.studies.pareto.reference_vs_experiment); None elsewhere."""
    return report.get("reference_vs_experiment", {}).get(q) if panel == "b" else None


def _keys(fig, report, bottom: float) -> None:
    """Below the panels: the numbered key (each configuration's number, marker and colour)
    and the marker and line key."""
    from matplotlib.lines import Line2D  # matplotlib: slow to import, only figures need it
    number = key_numbers(report)
    handles = []
    for name, pt in report["points"].items():
        failed = pt["status"] == "failed"
        handles.append(Line2D([], [], ls="none", marker="x" if failed else _marker(pt), ms=6,
                              color="crimson" if failed else _colour(pt), mfc="white",
                              label=f"{number[name]}  {name}" + (" (failed)" if failed else "")))
    grey = {"ls": "none", "color": "0.3", "ms": 6}
    what = [Line2D([], [], marker="o", mfc="white", label="a model run (open: off the front)", **grey),
            Line2D([], [], marker="o", label="filled: on the Pareto front", **grey),
            Line2D([], [], marker="s", mfc="white", label="tight run", **grey),
            Line2D([], [], marker="^", mfc="white", label="resolved reference", **grey),
            Line2D([], [], ls="none", marker="x", color="crimson", ms=6,
                   label="failed (drawn on top)"),
            Line2D([], [], color="k", lw=1.2, alpha=0.6, label="Pareto front"),
            Line2D([], [], color="0.5", ls="--", lw=0.8, label=f"{report['good_enough']:.0%} error"),
            Line2D([], [], color="tab:olive", ls="-.", lw=1.2,
                   label="(b): the reference's own error against the experiment")]
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.04, bottom), ncol=5,
               fontsize=8, frameon=False, handletextpad=0.3, columnspacing=1.2,
               title="configurations (the numbers at the points)", title_fontsize=8,
               alignment="left")
    fig.legend(handles=what, loc="upper right", bbox_to_anchor=(0.995, bottom), ncol=1,
               fontsize=8, frameon=False, handletextpad=0.3)


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # matplotlib: slow to import
    from matplotlib.figure import Figure  # matplotlib: slow to import
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    return fig


def chart_figure(report: dict):
    """The Figure of pareto.png: outcome error against cost, one panel per reference
    (a)-(c), each point numbered (key_numbers), the keys below."""
    fig = _figure(19, 8.6)
    axes = fig.subplots(1, 3)
    fig.subplots_adjust(left=0.05, right=0.99, top=0.91, bottom=0.33, wspace=0.17)
    marks = []
    for ax, (panel, what) in zip(axes, report["panels"].items()):
        marks.append(_panel(ax, report, panel, OUTCOME, "all"))
        ax.set_title(f"({panel}) against the {what}", fontsize=10)
        ax.set_xlabel("cost: wall seconds per simulated second (one core)")
        ax.set_ylabel(f"{LABELS[OUTCOME]}: relative error")
    renderer = fig.canvas.get_renderer()
    for ax, m in zip(axes, marks):
        place_numbers(ax, m, renderer)
    _keys(fig, report, 0.25)
    fig.suptitle(f"Speed against accuracy: {report['case']}, {report['grains']} grains, "
                 f"seeds {report['seeds'][0]}-{report['seeds'][-1]}; errors: mean of the seeds, "
                 f"bars min-max, 0 drawn at {ERROR_FLOOR:g}", fontsize=11)
    return fig


def chart(report: dict, path: Path) -> Path:
    """pareto.png (chart_figure)."""
    chart_figure(report).savefig(path, dpi=120)
    return path


def quantities_figure(report: dict):
    """The Figure of pareto_quantities.png: rows (a)-(c), a column per quantity; the front's
    points numbered (key_numbers), the keys below."""
    quantities = _quantities(report)
    rows = len(report["panels"])
    fig = _figure(24, 15.5)
    axes = fig.subplots(rows, len(quantities), squeeze=False)
    fig.subplots_adjust(left=0.05, right=0.99, top=0.97, bottom=0.18, wspace=0.22, hspace=0.3)
    marks = []
    for row, (panel, what) in zip(axes, report["panels"].items()):
        for ax, q in zip(row, quantities):
            if panel == "c" and q == FLUID:
                ax.text(0.5, 0.5, "the experiment did not\nmeasure the fluid velocity",
                        ha="center", va="center", transform=ax.transAxes)
                ax.set_axis_off()
                continue
            marks.append((ax, _panel(ax, report, panel, q, "front")))
            ax.set_title(f"({panel}) {LABELS[q]}", fontsize=9)
            ax.set_ylabel(f"relative error against the\n{what}", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("wall s per simulated s")
    renderer = fig.canvas.get_renderer()
    for ax, m in marks:
        place_numbers(ax, m, renderer)
    _keys(fig, report, 0.13)
    return fig


def quantities_chart(report: dict, path: Path) -> Path:
    """pareto_quantities.png (quantities_figure)."""
    quantities_figure(report).savefig(path, dpi=100)
    return path


# -- report.md ----------------------------------------------------------------------------
def _pc(v) -> str:
    return "-" if v is None else f"{100 * v:.3g} %"


def _g(v, digits=3) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def _err(pt, panel, q) -> str:
    e = pt["errors"].get(panel, {}).get(q)
    if e is None or e["mean"] is None:
        return "-"
    return f"{_pc(e['mean'])} ({_pc(e['min'])}-{_pc(e['max'])})"


def _front_sentence(report, panel) -> str:
    pts = report["points"]
    good = report["good_enough"]
    front = report["fronts"][panel][OUTCOME]
    if not front:
        return "No configuration has an outcome error here."
    items = [f"{n} ({_g(pts[n]['cost']['mean'])} s/s, {_pc(pts[n]['errors'][panel][OUTCOME]['mean'])})"
             for n in front]
    s = "The Pareto front, cheapest first: " + "; ".join(items) + "."
    best = report["cheapest_within"][panel][OUTCOME]
    if best is None:
        closest = min(front, key=lambda n: pts[n]["errors"][panel][OUTCOME]["mean"])
        s += (f" No configuration is within {good:.0%} (mean outcome error); the closest "
              f"is {closest}.")
    else:
        s += (f" The cheapest configuration within {good:.0%} is {best} "
              f"({_g(pts[best]['cost']['mean'])} s per simulated s, outcome error "
              f"{_pc(pts[best]['errors'][panel][OUTCOME]['mean'])}).")
    return s


def _experiment_sentence(r: dict, panel: str) -> str:
    """Panel (b)'s reference itself against the experiment, the line drawn on its chart."""
    e = experiment_line(r, panel, OUTCOME)
    if e is None:
        return ""
    why = (r.get("reference_physics") or {}).get("why")
    return (f" The reference itself ({why}) is {_pc(e)} from the experiment (outcome; the "
            f"dash-dotted line): a configuration below the line is closer to the reference "
            f"than the reference is to the laboratory.")


def markdown(r: dict) -> str:
    """report.md: what the chart shows, in words, then the numbers."""
    pts = r["points"]
    quantities = _quantities(r)
    failed = [p for p in pts.values() if p["status"] == "failed"]
    seeds = f"{r['seeds'][0]}-{r['seeds'][-1]}" if len(r["seeds"]) > 1 else str(r["seeds"][0])
    L = [f"# Speed against accuracy: {r['case']}", "",
         f"{len(pts)} configurations on {len(r['seeds'])} prepared beds (seeds {seeds}), "
         f"{r['grains']} grains; {len(r['runs'])} runs. This invocation took "
         f"{r['wall_seconds']:.0f} s of wall time ({r['run_wall_seconds']:.0f} s of runs done "
         f"this time, the others reused); all runs together took {r['all_runs_wall_seconds']:.0f} "
         f"s in the workers. Cost: wall seconds per simulated second of a run on one core (workers run "
         f"side by side). Error: relative, mean over the seeds (bars: smallest and largest "
         f"seed); the outcome error is the largest of the errors in T1, T2 and both radii.", "",
         f"![chart]({ParetoFolder.CHART})", "",
         f"Every quantity on its own: [{ParetoFolder.QUANTITIES}]({ParetoFolder.QUANTITIES}).", ""]
    if r["preparation_method"] != "pour":
        L += [f"The case prepares its bed by '{r['preparation_method']}', which ignores the seed: "
              f"all seeds give the same bed, so the bars show no seed spread.", ""]
    L += ["## What the chart shows", ""]
    for panel, what in r["panels"].items():
        L += [f"**({panel}) Against the {what}.** " + _front_sentence(r, panel)
              + _experiment_sentence(r, panel), ""]
    fl = {n: p["errors"]["b"][FLUID]["mean"] for n, p in pts.items()
          if p["errors"].get("b", {}).get(FLUID, {}).get("mean") is not None and p["model"] in presets_with(disturbed=True)}
    if fl:
        best = min(fl, key=fl.get)
        L += [f"Fluid velocity at the grains during the fall, against the resolved fluid: the "
              f"models without a disturbance say u = 0, 100 % off by definition; the Stokeslet "
              f"configurations are {_pc(min(fl.values()))} to {_pc(max(fl.values()))} off "
              f"(pooled relative L2; closest: {best}), so "
              + ("every one is closer to it than u = 0." if max(fl.values()) < 1 else
                 "every one is further from it than u = 0." if min(fl.values()) > 1 else
                 "only those below 100 % are closer to it than u = 0."), ""]
    if failed:
        L += ["Failed configurations (drawn at the top of each panel, crosses):", ""]
        L += [f"- {p['configuration']}: {p['failed_status']} on {p['failed_seeds']} of "
              f"{p['seeds']} seeds: {p['reason']}" for p in failed]
        L.append("")
    flagged = [p for p in pts.values() if p["preflight"]]
    if flagged:
        L += ["The pre-run stability check (hybrid.core.stability; `hybrid run` refuses what it marks "
              "'refuse') said, and what the runs did:", ""]
        L += [f"- {p['configuration']}: {', '.join(p['preflight'])}; the runs: "
              + (f"failed on {p['failed_seeds']} of {p['seeds']} seeds" if p["failed_seeds"]
                 else f"all {p['seeds']} finished") for p in flagged]
        L.append("")
    L += ["## Configurations", "",
          "The key: each configuration's number at its points on the charts.", "",
          "| key | configuration | settings | cost (s/s) | (a) outcome | (b) outcome | "
          "(c) outcome | (b) fluid velocity |", "|---|---|---|---|---|---|---|---|"]
    number = key_numbers(r)
    for n, p in pts.items():
        cost = "-" if p["cost"]["mean"] is None else (f"{_g(p['cost']['mean'])} "
                                                      f"({_g(p['cost']['min'])}-{_g(p['cost']['max'])})")
        tag = f" (failed: {p['failed_seeds']}/{p['seeds']})" if p["status"] == "failed" else ""
        L.append(f"| {number[n]} | {n}{tag} | {p['overrides']} | {cost} | {_err(p, 'a', OUTCOME)} | "
                 f"{_err(p, 'b', OUTCOME)} | {_err(p, 'c', OUTCOME)} | {_err(p, 'b', FLUID)} |")
    L += ["", "## Every quantity", "",
          "Mean relative error over the seeds (smallest-largest). '-': not defined (a tight "
          "run or the reference against itself; no fluid velocity in a model without a "
          "disturbance or in the experiment) or the run failed.", ""]
    for panel in r["panels"]:
        L += [f"### ({panel})", "", "| configuration | " + " | ".join(quantities) + " |",
              "|---" * (len(quantities) + 1) + "|"]
        for n, p in pts.items():
            L.append(f"| {n} | " + " | ".join(_err(p, panel, q) for q in quantities) + " |")
        L.append("")
    L += ["## Per quantity: the front and the cheapest within 5 %", "",
          "| reference | quantity | Pareto front (cheapest first) | cheapest within 5 % |",
          "|---|---|---|---|"]
    for panel in r["panels"]:
        for q in r["quantities"]:
            if panel == "c" and q == FLUID:
                continue
            L.append(f"| ({panel}) | {q} | {', '.join(r['fronts'][panel][q]) or '-'} | "
                     f"{r['cheapest_within'][panel][q] or 'none'} |")
    beds = ", ".join(f"seed {k}: {v:.1f} s" for k, v in r["bed_seconds"].items())
    L += ["", "## How it was measured", "",
          f"Tight runs (reference (a)): {r['tight_settings']}. Reference (b): the two-way "
          f"coupled resolved fluid with model {r['reference_model']}'s drag and added mass on the "
          f"default grid, same bed. Reference (c): the experiment, T1 "
          f"{r['experiment']['T1']} s, T2 {r['experiment']['T2']} s, radii "
          f"{r['experiment']['radius_all'][0] * 1e3:g}-{r['experiment']['radius_all'][1] * 1e3:g} "
          f"and {r['experiment']['radius_90'][0] * 1e3:g}-{r['experiment']['radius_90'][1] * 1e3:g} "
          f"mm (relative distance outside the range, 0 inside). The fluid velocity error pairs "
          f"each grain with itself at the same time, every 10 ms of the fall (before the first "
          f"of the two runs touches the base). Bed preparation (or cache look-up): {beds}. "
          f"Method and decisions: docs/pareto.md.", ""]
    return "\n".join(L)


def write_report(report: dict, out_dir: Path) -> list[Path]:
    """pareto.png, pareto_quantities.png and report.md in out_dir."""
    folder = ParetoFolder(out_dir)
    written = [chart(report, folder.chart), quantities_chart(report, folder.quantities)]
    results.write_text(folder.report, markdown(report))
    return written + [folder.report]
