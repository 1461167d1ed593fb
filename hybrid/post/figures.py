"""The paper's figures from a results folder (matplotlib, Agg, no pyplot).

* :func:`fig5`: xrange, mean y and mean v_y against time, one line per run (paper Fig. 5).
* :func:`fig6`: max y (thick) and min y (thin) against time, one panel per run (Fig. 6).
* :func:`snapshots`: grains coloured by v_y at three times, beside v_y and the local solid
  fraction against x (Figs. 7-8), from the frames/ a run writes.  A 3D run's grains are
  drawn in side view (x-y, all grains projected along z), and v_y and the solid fraction
  against the horizontal distance sqrt(x^2 + z^2) from the release axis.
* :func:`top_view` (3D runs): the final pile seen from above (x-z), with the two circles
  of the summary's radii about the pile's centroid (the experiment's Fig. 3).
* :func:`run_figures`: all of them for one results folder.

Every figure is a :class:`matplotlib.figure.Figure` drawn on its own Agg canvas and then
dropped, so nothing is left in pyplot's global state.  Sizes are fixed (no tight bounding
box), so a figure's pixel size is :func:`pixel_size` of its kind.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from hybrid.core import results
from hybrid.core.frames import side_view
from hybrid.core.layout import RunFolder
from hybrid.core.metrics import SERIES_COLUMNS, SPREAD_COLUMN, pile_radii, series_columns
from hybrid.core.metrics import top_view_distance
from hybrid.forces.solid_fraction import local_solid_fraction
from hybrid.post.report import run_label as report_run_label

DPI = 110
COL = {name: i for i, name in enumerate(series_columns(3))}
FRACTIONS = (1 / 6, 1 / 2, 5 / 6)      # default snapshot times, as fractions of the run
_PANEL6 = (3.8, 2.9)                   # inches per Fig. 6 panel
_SNAP_ROW = (12.0, 3.4)                # inches per snapshot row
_VIEW_ASPECT = 2.0                     # width / height of the grain view (data units)
_TOP_VIEW = (6.4, 5.6)                 # inches of the top view
#: colours of the top view's circles (all grains, 90 %), pure so a test can find them
CIRCLE_COLOURS = {"radius_all": "#ff0000", "radius_90": "#0000ff"}


# -- sizes --------------------------------------------------------------------
def _fig6_grid(n: int) -> tuple[int, int]:
    cols = min(3, n)
    return -(-n // cols), cols


def figure_inches(kind: str, n: int = 1) -> tuple[float, float]:
    """Size in inches of figure ``kind`` ("fig5", "fig6", "snapshots", "top_view") for n
    runs / rows."""
    if kind == "fig5":
        return (8.0, 8.0)
    if kind == "top_view":
        return _TOP_VIEW
    if kind == "fig6":
        rows, cols = _fig6_grid(n)
        return (max(6.0, _PANEL6[0] * cols), max(4.0, _PANEL6[1] * rows + 0.6))
    if kind == "snapshots":
        return (_SNAP_ROW[0], _SNAP_ROW[1] * n + 0.5)
    raise ValueError(f"unknown figure kind {kind!r}")


def pixel_size(kind: str, n: int = 1) -> tuple[int, int]:
    """(width, height) in pixels of the PNG that figure ``kind`` writes."""
    w, h = figure_inches(kind, n)
    return int(round(w * DPI)), int(round(h * DPI))


def _new(kind: str, n: int = 1) -> Figure:
    fig = Figure(figsize=figure_inches(kind, n), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return results.write_atomic(path, lambda fh: fig.savefig(fh, dpi=DPI, format="png"))


# -- series figures -------------------------------------------------------------
def _checked(runs) -> list[tuple[str, np.ndarray]]:
    runs = list(runs)
    if not runs:
        raise ValueError("no runs to plot: give a list of (label, series) pairs")
    out = []
    for label, s in runs:
        s = np.asarray(s, dtype=float)
        if s.ndim == 1 and s.size == len(SERIES_COLUMNS):
            s = s.reshape(1, -1)
        if s.ndim != 2 or s.shape[0] == 0:
            raise ValueError(f"run {label!r}: the series is empty (no rows); nothing to plot")
        if s.shape[1] < len(SERIES_COLUMNS):
            raise ValueError(f"run {label!r}: the series has {s.shape[1]} columns, expected "
                             f"{len(SERIES_COLUMNS)} ({','.join(SERIES_COLUMNS)})")
        out.append((str(label), s))
    return out


def _line(ax, t, y, label=None, **kw):
    """A line, or a marker where a run has a single row."""
    if len(t) == 1:
        kw = {k: v for k, v in kw.items() if k != "lw"}
        return ax.plot(t, y, "o", label=label, **kw)
    return ax.plot(t, y, label=label, **kw)


def fig5(runs, path) -> Path:
    """Paper Fig. 5: xrange (mm), mean y (mm) and mean v_y (m/s) against time, stacked panels
    sharing the time axis, one line per run.  runs: list of (label, series ndarray).  A 3D
    run's series (with the spread_radius column) adds its top-view spread radius, dashed, to
    the first panel."""
    runs = _checked(runs)
    fig = _new("fig5")
    axes = fig.subplots(3, 1, sharex=True)
    panels = (("xrange", 1e3, "horizontal spread xrange (mm)"),
              ("mean_y", 1e3, "mean height y (mm)"),
              ("mean_vy", 1.0, "mean vertical velocity v_y (m/s)"))
    colours = [f"C{i % 10}" for i in range(len(runs))]
    for ax, (col, scale, ylabel) in zip(axes, panels):
        for (label, s), c in zip(runs, colours):
            _line(ax, s[:, COL["time"]], s[:, COL[col]] * scale, label=label, color=c, lw=1.6)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    spread = [(s, c) for (_label, s), c in zip(runs, colours) if s.shape[1] > COL[SPREAD_COLUMN]]
    for s, c in spread:
        _line(axes[0], s[:, COL["time"]], s[:, COL[SPREAD_COLUMN]] * 1e3, color=c, lw=1.2,
              ls="--")
    if spread:
        axes[0].set_ylabel("xrange, solid;\nradius from axis, dashed (mm)")
    axes[2].axhline(0.0, color="0.5", lw=0.8)
    axes[2].set_xlabel("time t (s)")
    axes[0].set_title("Spread, mean height and mean vertical velocity of the grains (paper Fig. 5)")
    axes[0].legend(loc="best", fontsize="small", ncol=min(3, len(runs)))
    return _save(fig, path)


def fig6(runs, path) -> Path:
    """Paper Fig. 6: max y (thick blue) and min y (thin black) of the grains against time (mm),
    one panel per run, panels sharing both axes."""
    runs = _checked(runs)
    rows, cols = _fig6_grid(len(runs))
    fig = _new("fig6", len(runs))
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
    for k, (ax, (label, s)) in enumerate(zip(axes, runs)):
        t = s[:, COL["time"]]
        _line(ax, t, s[:, COL["max_y"]] * 1e3, label="max y", color="tab:blue", lw=2.6)
        _line(ax, t, s[:, COL["min_y"]] * 1e3, label="min y", color="black", lw=0.9)
        ax.set_title(f"({chr(ord('a') + k)}) {label}" if len(runs) > 1 else label)
        ax.grid(True, alpha=0.3)
        if k % cols == 0:
            ax.set_ylabel("y (mm)")
        if k >= len(runs) - cols:
            ax.set_xlabel("time t (s)")
            ax.tick_params(labelbottom=True)
    for ax in axes[len(runs):]:
        ax.set_visible(False)
    axes[0].legend(loc="upper right", fontsize="small")
    fig.suptitle("Highest and lowest grain centre against time (paper Fig. 6)")
    return _save(fig, path)


# -- frames ---------------------------------------------------------------------
def frame_files(results_dir) -> list[Path]:
    """The frames/grains_*.npz files of a results folder, in order (empty if none)."""
    return RunFolder(results_dir).grains_frames()


def _frame_times(files) -> np.ndarray:
    out = []
    for f in files:
        with np.load(f) as z:
            out.append(float(z["time"]))
    return np.array(out)


def _load_frame(path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _phi_of(frame) -> np.ndarray | None:
    """The frame's local solid fraction; recomputed (paper eq. 3) from the positions where the
    frame has none or all zeros (force models without a concentration-dependent drag do not
    compute it during the run)."""
    pos, rad = frame["pos"], frame["radius"]
    phi = frame.get("solid_fraction")
    if phi is not None and np.shape(phi) == (len(pos),) and np.any(np.asarray(phi) > 0):
        return np.asarray(phi, float)
    try:
        return local_solid_fraction(np.ascontiguousarray(pos, dtype=float),
                                    np.ascontiguousarray(2.0 * rad, dtype=float),
                                    np.ones(len(pos), dtype=np.int64))
    except Exception:                             # noqa: BLE001 - the panel then shows v_y only
        return None


def _extent(pos, radius, base_pos, base_radius) -> tuple[tuple, tuple, bool]:
    """x and y limits (m) around the cloud with a margin of three diameters, down to the
    base if it is near, and whether they reach the base."""
    d = 2.0 * float(np.max(radius))
    x0, x1 = float(np.min(pos[:, 0] - radius)), float(np.max(pos[:, 0] + radius))
    y0, y1 = float(np.min(pos[:, 1] - radius)), float(np.max(pos[:, 1] + radius))
    m = 3.0 * d
    x0, x1, y0, y1 = x0 - m, x1 + m, y0 - m, y1 + m
    based = False
    if base_pos is not None and len(base_pos):
        base_bottom = float(np.min(base_pos[:, 1] - base_radius))
        based = y0 - base_bottom < max(y1 - y0, 10 * d)     # base close: show it
        if based:
            y0 = base_bottom - 0.5 * d
    return (x0, x1), (y0, y1), based


def _views(extents) -> list[tuple[tuple, tuple]]:
    """The snapshot rows' x and y limits (m) from their _extent: one x range holding every
    row's, each row as high, width/height _VIEW_ASPECT so that the equal-aspect panels fill
    their boxes (a row's y range starts at the base when it shows it, else is centred on
    its cloud)."""
    x0 = min(e[0][0] for e in extents)
    x1 = max(e[0][1] for e in extents)
    h = max(e[1][1] - e[1][0] for e in extents)
    w = max(x1 - x0, _VIEW_ASPECT * h)
    cx = 0.5 * (x0 + x1)
    h = w / _VIEW_ASPECT
    bottoms = [y0 if based else 0.5 * (y0 + y1 - h) for _, (y0, y1), based in extents]
    return [((cx - 0.5 * w, cx + 0.5 * w), (b, b + h)) for b in bottoms]


def _circles(ax, pos, radius, **kw) -> EllipseCollection:
    """Circles of their true radius, in mm data units."""
    dia = 2e3 * np.broadcast_to(np.asarray(radius, float), (len(pos),))
    coll = EllipseCollection(dia, dia, np.zeros(len(pos)), units="xy", offsets=pos * 1e3,
                             offset_transform=ax.transData, **kw)
    ax.add_collection(coll)
    return coll


def snapshots(results_dir, times=None, path=None) -> Path:
    """Paper Figs. 7-8 for one results folder: a row per chosen time (default 1/6, 1/2 and
    5/6 of the run's frames), the frame nearest it: left, the grains as circles of their true
    radius coloured by v_y (base grains grey), axes in mm at equal aspect; right, each grain's
    v_y and local solid fraction against x.  A 3D run: left the side view (x-y, all grains
    projected along z, nearer ones on top), right against the horizontal distance from the
    release axis.  Raises FileNotFoundError without frames."""
    fig = snapshots_figure(results_dir, times)
    return _save(fig, path if path is not None else RunFolder(results_dir).snapshots)


def snapshots_figure(results_dir, times=None) -> Figure:
    """The Figure of snapshots(): every row at the same scale, over one x range (the left
    panels' views joined, each as high as the widest needs; the right panels' axes shared),
    so that the spreading reads from row to row (each row framed its own cloud before)."""
    results_dir = Path(results_dir)
    files = frame_files(results_dir)
    if not files:
        raise FileNotFoundError(f"{RunFolder(results_dir).frames}/ holds no grains frames; "
                                f"no snapshots to draw")
    ft = _frame_times(files)
    if times is None:
        times = [ft[0] + f * (ft[-1] - ft[0]) for f in FRACTIONS]
    times = list(times)
    if not times:
        raise ValueError("no snapshot times given")
    picks = []
    for t in times:
        i = int(np.argmin(np.abs(ft - float(t))))
        if i not in picks:
            picks.append(i)
    frames = [_load_frame(files[i]) for i in picks]
    for i, fr in zip(picks, frames):
        if len(fr.get("pos", ())) == 0:
            raise ValueError(f"frame {files[i].name} holds no grains")
    base_pos = base_radius = None
    base_file = RunFolder(results_dir).base_frame
    if base_file.exists():
        b = _load_frame(base_file)
        base_pos, base_radius = b.get("base_pos"), b.get("base_radius")
        if base_pos is not None:
            base_pos, order = side_view(base_pos)
            base_pos = base_pos[order]
            base_radius = np.broadcast_to(base_radius, (len(order),))[order]
    vy_all = np.concatenate([fr["vel"][:, 1] for fr in frames])
    lo, hi = float(vy_all.min()), float(vy_all.max())
    if hi - lo < 1e-9:
        lo, hi = lo - 1e-3, hi + 1e-3
    norm = Normalize(lo, hi)

    fig = _new("snapshots", len(frames))
    grid = fig.add_gridspec(len(frames), 2, width_ratios=(1.35, 1.0))
    coll = None
    left_axes, right_axes = [], []
    three_d = frames[0]["pos"].shape[1] == 3
    views = _views([_extent(side_view(fr["pos"])[0], fr["radius"], base_pos, base_radius)
                    for fr in frames])
    for row, fr in enumerate(frames):
        xy, order = side_view(fr["pos"])
        pos, vel, rad = xy[order], fr["vel"][order], fr["radius"][order]
        ax = fig.add_subplot(grid[row, 0])
        left_axes.append(ax)
        (x0, x1), (y0, y1) = views[row]
        if base_pos is not None and len(base_pos):
            near = (base_pos[:, 0] > x0 - 0.01) & (base_pos[:, 0] < x1 + 0.01)
            _circles(ax, base_pos[near], np.broadcast_to(base_radius, (len(base_pos),))[near],
                     facecolors="0.72", edgecolors="0.45", linewidths=0.3)
        coll = _circles(ax, pos, rad, cmap="viridis", norm=norm, edgecolors="k", linewidths=0.2)
        coll.set_array(vel[:, 1])
        ax.set_xlim(x0 * 1e3, x1 * 1e3)
        ax.set_ylim(y0 * 1e3, y1 * 1e3)
        ax.set_aspect("equal", adjustable="box")
        ax.set_ylabel("y (mm)")
        view = "side view, " if three_d else ""
        ax.set_title(f"t = {float(fr['time']):.3f} s: {view}grains coloured by v_y",
                     fontsize="medium")
        if row == len(frames) - 1:
            ax.set_xlabel("x (mm)")

        bx = fig.add_subplot(grid[row, 1], sharex=right_axes[0] if right_axes else None)
        right_axes.append(bx)
        x_mm = (top_view_distance(fr["pos"]) if three_d else fr["pos"][:, 0]) * 1e3
        x_label = "horizontal distance from the axis (mm)" if three_d else "x (mm)"
        bx.scatter(x_mm, fr["vel"][:, 1], s=9, color="tab:blue")
        bx.set_ylabel("v_y (m/s), blue dots", color="tab:blue")
        bx.tick_params(axis="y", colors="tab:blue")
        bx.axhline(0.0, color="0.6", lw=0.7)
        if not three_d:                           # the left panels' x range, in line
            bx.set_xlim(x0 * 1e3, x1 * 1e3)
        bx.grid(True, alpha=0.3)
        phi = _phi_of(fr)
        if phi is not None:
            cx = bx.twinx()
            cx.scatter(x_mm, phi, s=9, marker="^", color="tab:orange")
            cx.set_ylabel("solid fraction phi, orange triangles", color="tab:orange")
            cx.tick_params(axis="y", colors="tab:orange")
            cx.set_ylim(0.0, max(0.05, 1.1 * float(np.max(phi))))
        against = "distance from the axis" if three_d else "x"
        bx.set_title(f"t = {float(fr['time']):.3f} s: v_y and solid fraction against {against}",
                     fontsize="medium")
        if row == len(frames) - 1:
            bx.set_xlabel(x_label)
    cb = fig.colorbar(coll, ax=left_axes, location="right", shrink=0.9, pad=0.01,
                      aspect=40)
    cb.set_label("grain v_y (m/s)")
    fig.suptitle(f"Snapshots of {results_dir.name} (paper Figs. 7-8)")
    return fig


# -- top view of a 3D pile ------------------------------------------------------------
def top_view_figure(pos, radius, title: str = "") -> Figure:
    """The settled 3D pile of grains at pos (n, 3) (m) with radius (n,) (m) seen from above:
    circles of their true radius in x-z (mm, equal aspect) coloured by their height y, the
    release axis (+), the pile's centroid (x) and the two circles of metrics.pile_radii
    about it (all grains red, 90 % blue, CIRCLE_COLOURS), each labelled with its radius."""

    pos = np.asarray(pos, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or not len(pos):
        raise ValueError(f"a top view needs the grains of a 3D scene, (n, 3) positions; got "
                         f"shape {pos.shape}")
    pile = pile_radii(pos)
    cx, cz = pile["pile_centre"]
    fig = _new("top_view")
    ax = fig.add_subplot()
    order = np.argsort(pos[:, 1], kind="stable")           # the highest grains on top
    top = np.column_stack([pos[order, 0], pos[order, 2]])
    coll = _circles(ax, top, np.broadcast_to(np.asarray(radius, float), (len(pos),))[order],
                    cmap="viridis", edgecolors="k", linewidths=0.2)
    coll.set_array(pos[order, 1] * 1e3)
    fig.colorbar(coll, ax=ax, shrink=0.85, pad=0.01).set_label("grain height y (mm)")
    for key, label in (("radius_all", "all grains"), ("radius_90", "90 % of the grains")):
        ax.add_patch(Circle((cx * 1e3, cz * 1e3), pile[key] * 1e3, fill=False, lw=1.6,
                            color=CIRCLE_COLOURS[key], gid=key,
                            label=f"{label}: radius {pile[key] * 1e3:.3g} mm"))
    ax.plot([0.0], [0.0], "+", color="k", ms=12, mew=1.5, label="release axis x = z = 0")
    ax.plot([cx * 1e3], [cz * 1e3], "x", color="k", ms=9, mew=1.5,
            label=f"pile centroid ({cx * 1e3:.3g}, {cz * 1e3:.3g}) mm")
    reach = 1.15 * max(pile["radius_all"], float(np.max(radius))) * 1e3
    ax.set_xlim(cx * 1e3 - reach, cx * 1e3 + reach)
    ax.set_ylim(cz * 1e3 - reach, cz * 1e3 + reach)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.legend(loc="upper right", fontsize="x-small")
    ax.set_title(title or "Top view of the settled pile (the experiment's Fig. 3)",
                 fontsize="medium")
    return fig


def load_final_state(results_dir) -> tuple[Path, dict] | None:
    """(path, arrays) of the results folder's final (else last good) state, None without one."""
    for path in RunFolder(results_dir).states:
        if path.is_file():
            arrays, _meta = results.load_npz(path, results.STATE_FORMAT, "hybrid state file",
                                             "Run the case again to write it anew.",
                                             require_meta=False)
            return path, arrays
    return None


def top_view(results_dir, path=None, state=None) -> Path:
    """top_view.png of a 3D run's results folder, from its final (or last good) state
    (``state``: load_final_state's, if already read).  Raises FileNotFoundError without a
    state file, ValueError for a 2D run's."""
    results_dir = Path(results_dir)
    state = state or load_final_state(results_dir)
    if state is None:
        raise FileNotFoundError(f"{results_dir} holds no "
                                f"{' or '.join(p.name for p in RunFolder(results_dir).states)}; "
                                f"no top view to draw")
    name, st = state
    fig = top_view_figure(st["pos"], st["radius"],
                          f"{results_dir.name}: top view of the pile ({name.name}, t = "
                          f"{float(st['time']):.3f} s)")
    return _save(fig, path if path is not None else RunFolder(results_dir).top_view)


# -- one results folder -------------------------------------------------------------
def load_series(path) -> np.ndarray:
    """series.csv (header line, then rows) as an (n, columns) array, 8 columns in 2D, 9 in
    3D (metrics.series_columns, as the header names them); (0, columns) without rows."""
    with open(path) as fh:
        width = len(fh.readline().strip().split(","))
    s = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return s.reshape(-1, width) if s.size else np.zeros((0, width))


def run_label(results_dir) -> str:
    """The run's name (hybrid.post.report.run_label: "model N", or the composition of an advised
    or hand-made configuration) from its case.json; else "model N" from summary.json; else
    the folder's name."""
    from hybrid.core.case import Case  # fmm3dpy (the force laws): slow to import
    folder = RunFolder(results_dir)
    try:
        return report_run_label(Case.from_dict(json.loads(folder.case.read_text())))
    except (OSError, ValueError, KeyError, TypeError):      # a CaseError is a ValueError
        pass
    try:
        model = json.loads(folder.summary.read_text()).get("model")
    except (OSError, ValueError, AttributeError):
        model = None
    return folder.path.name if model is None else f"model {model}"


def run_figures(results_dir) -> list[Path]:
    """fig5.png, fig6.png (this run), snapshots.png (if frames/ exists) and, for a 3D run,
    top_view.png in results_dir.  Returns the paths written; a figure without data (no
    series rows, no frames, no final state) is skipped."""
    results_dir = Path(results_dir)
    folder = RunFolder(results_dir)
    written = []
    if folder.series.exists():
        s = load_series(folder.series)
        if len(s):
            runs = [(run_label(results_dir), s)]
            written.append(fig5(runs, folder.fig5))
            written.append(fig6(runs, folder.fig6))
    if frame_files(results_dir):
        written.append(snapshots(results_dir, path=folder.snapshots))
    state = load_final_state(results_dir)
    if state is not None and np.shape(state[1].get("pos"))[1:] == (3,):
        written.append(top_view(results_dir, path=folder.top_view, state=state))
    return written
