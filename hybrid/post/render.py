"""PNG of chosen frames of a results folder (``hybrid render RESULTS_DIR``).

Grains are drawn as disks of their true radius, coloured by one field, base grains in grey,
a 3D scene in side view (x-y, every grain projected along z, the nearer ones on top),
one panel per frame side by side with a common colour scale, a labelled colour bar and
axes in mm at equal aspect.  Drawn with matplotlib (Agg): it needs no OpenGL, so it works
on headless machines; it reads the frames' npz directly and does not need the VTK export.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hybrid.core.frames import find_frames, load_base, load_grains, side_view
from hybrid.core.layout import RunFolder
from hybrid.core.results import write_atomic

FIELDS = {
    # name: (label of the colour bar, function of a grains frame, colour map)
    "speed": ("grain speed |v| (m/s)",
              lambda f: np.hypot.reduce(f["vel"], axis=1), "viridis"),
    "vel_y": ("grain vertical velocity v_y (m/s)", lambda f: f["vel"][:, 1], "RdBu_r"),
    "solid_fraction": ("local solid fraction (-)", lambda f: f["solid_fraction"], "cividis"),
    "contacts": ("contacts per grain", lambda f: f["contacts"], "plasma"),
    "fluid_speed": ("fluid speed seen by the grain |u_f| (m/s)",
                    lambda f: np.hypot.reduce(f["fluid_velocity"], axis=1),
                    "magma"),
}
_NEEDS = {"speed": "vel", "vel_y": "vel", "solid_fraction": "solid_fraction",
          "contacts": "contacts", "fluid_speed": "fluid_velocity"}


def parse_frames(spec, available) -> list[int]:
    """'0,10,20' or a list of ints -> frame indices; negative counts from the end (-1: last)."""
    if isinstance(spec, str):
        try:
            spec = [int(s) for s in spec.split(",")]       # an empty item is refused too
        except ValueError:
            raise ValueError(f"--frames {spec!r} must be frame numbers separated by commas, "
                             f"e.g. --frames 0,10,20 (-1 is the last frame)")
    available = sorted(available)
    out = []
    for k in spec:
        k = int(k)
        if k < 0:
            if -k > len(available):
                raise ValueError(f"frame {k}: there are only {len(available)} frames")
            k = available[k]
        if k not in available:
            raise ValueError(f"frame {k} does not exist; frames are {available[0]}..."
                             f"{available[-1]} ({len(available)} of them)")
        out.append(k)
    if not out:
        raise ValueError("no frames to render: give e.g. --frames 0,10,20")
    return out


def render(results_dir, frames, field: str = "speed", out_png=None,
           width_px: int = 1600, height_px: int = 900, dpi: int = 100) -> Path:
    """Write a PNG (width_px x height_px) of `frames` (indices, or '0,10,20') coloured by
    `field` (one of FIELDS); returns its path (default RESULTS/render_<field>.png)."""
    import matplotlib  # matplotlib: ~1.6 s to import, only figures need it
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt  # matplotlib: ~1.6 s to import, only figures need it
    from matplotlib.collections import EllipseCollection  # matplotlib: slow to import
    from matplotlib.colors import BoundaryNorm, Normalize  # matplotlib: slow to import

    if field not in FIELDS:
        raise ValueError(f"unknown field {field!r}; choose one of {', '.join(FIELDS)}")
    results = Path(results_dir)
    frames_dir, grain_files, _ = find_frames(results)
    ks = parse_frames(frames, grain_files)
    data = [load_grains(grain_files[k]) for k in ks]
    for k, d in zip(ks, data):
        if _NEEDS[field] not in d:
            raise ValueError(f"field {field!r} needs '{_NEEDS[field]}', which frame {k} "
                             f"({grain_files[k]}) lacks")
    label, fn, cmap = FIELDS[field]
    values = [np.asarray(fn(d), dtype=float) for d in data]

    base = load_base(frames_dir)
    base_pos, base_r = (None, None)
    if base is not None:
        xy, order = side_view(base[0])
        base_pos, base_r = xy[order] * 1e3, base[1][order] * 1e3
    views = [side_view(d["pos"]) for d in data]
    three_d = data[0]["pos"].shape[1] == 3

    # common extent (mm) of all panels: every moving grain of every chosen frame, down to
    # the base under them (a wide base would otherwise shrink the grains to dots); the
    # panels' equal aspect then widens whichever range is short
    boxes = [np.column_stack([xy * 1e3 - d["radius"][:, None] * 1e3,
                              xy * 1e3 + d["radius"][:, None] * 1e3])
             for d, (xy, _) in zip(data, views)]
    boxes = [b for b in boxes if len(b)]
    if boxes:
        allb = np.concatenate(boxes)
        xlo, ylo, xhi, yhi = allb[:, 0].min(), allb[:, 1].min(), allb[:, 2].max(), allb[:, 3].max()
    elif base_pos is not None and len(base_pos):
        xlo, xhi = (base_pos[:, 0] - base_r).min(), (base_pos[:, 0] + base_r).max()
        ylo = yhi = base_pos[:, 1].max()
    else:
        xlo, ylo, xhi, yhi = -1.0, -1.0, 1.0, 1.0
    if base_pos is not None and len(base_pos):
        under = (base_pos[:, 0] + base_r >= xlo) & (base_pos[:, 0] - base_r <= xhi)
        if under.any():
            ylo = min(ylo, (base_pos[under, 1] - base_r[under]).min())
    pad = 0.04 * max(xhi - xlo, yhi - ylo, 1e-9)
    xlo, xhi, ylo, yhi = xlo - pad, xhi + pad, ylo - pad, yhi + pad

    allv = np.concatenate(values) if any(len(v) for v in values) else np.zeros(1)
    allv = allv[np.isfinite(allv)] if np.isfinite(allv).any() else np.zeros(1)
    if field == "contacts":
        top = int(max(allv.max(), 1))
        norm = BoundaryNorm(np.arange(-0.5, top + 1.5), plt.get_cmap(cmap).N)
    elif field == "vel_y":
        m = float(np.abs(allv).max()) or 1.0
        norm = Normalize(-m, m)
    else:
        lo, hi = float(allv.min()), float(allv.max())
        if field == "solid_fraction":
            lo = min(lo, 0.0)
        norm = Normalize(lo, hi if hi > lo else lo + 1.0)

    fig, axes = plt.subplots(1, len(ks), figsize=(width_px / dpi, height_px / dpi), dpi=dpi,
                             squeeze=False,
                             layout="constrained")
    axes = axes[0]
    coll = None
    for ax, k, d, val, (xy, order) in zip(axes, ks, data, values, views):
        if base_pos is not None and len(base_pos):
            ax.add_collection(EllipseCollection(
                2 * base_r, 2 * base_r, np.zeros(len(base_r)), units="xy",
                offsets=base_pos, offset_transform=ax.transData,
                facecolors="0.65", edgecolors="0.35", linewidths=0.3), autolim=False)
        pos_mm, r_mm, val = xy[order] * 1e3, d["radius"][order] * 1e3, val[order]
        coll = EllipseCollection(2 * r_mm, 2 * r_mm, np.zeros(len(r_mm)), units="xy",
                                 offsets=pos_mm, offset_transform=ax.transData,
                                 cmap=cmap, norm=norm, edgecolors="k", linewidths=0.2)
        coll.set_array(val)
        ax.add_collection(coll, autolim=False)
        ax.set_aspect("equal", adjustable="datalim")
        ax.margins(0.0)
        ax.update_datalim([(xlo, ylo), (xhi, yhi)])     # same limits in every panel
        ax.autoscale_view()
        ax.set_title(f"frame {k}, t = {d['time']:.3f} s\n{len(r_mm)} grain{'' if len(r_mm) == 1 else 's'}", fontsize=11)
        ax.set_xlabel("x (mm)")
        if ax is not axes[0]:
            ax.tick_params(labelleft=False)
        ax.grid(alpha=0.25, linewidth=0.5)
    axes[0].set_ylabel("y (mm)")
    sm = coll if coll is not None else plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    cb = fig.colorbar(sm, ax=list(axes), shrink=0.85, pad=0.02)
    cb.set_label(label, fontsize=11)
    if field == "contacts":
        cb.set_ticks(np.arange(0, int(norm.boundaries[-1] + 0.5)))
    view = " (3D scene, side view: x-y, projected along z)" if three_d else ""
    fig.suptitle(f"{results.name}: grains coloured by {field}{view}", fontsize=13)
    out_png = Path(out_png) if out_png else RunFolder(results).render(field)
    try:                                   # closed also when the PNG cannot be written
        out_png.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(out_png, lambda fh: fig.savefig(fh, dpi=dpi, format="png"))
    finally:
        plt.close(fig)
    return out_png
