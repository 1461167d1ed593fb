"""VTK export of a results folder for ParaView (``hybrid export RESULTS_DIR``).

Reads RESULTS/frames/ (written by the run):

* ``base.npz``: base_pos (m, 2) m, base_radius (m,) m, the fixed base grains;
* ``grains_XXXXXX.npz``: time (s), pos (n, 2) m, vel (n, 2) m/s, radius (n,) m,
  solid_fraction (n,), fluid_velocity (n, 2) m/s, drag (n, 2) N, contacts (n,);
* ``fluid_XXXXXX.npz`` (only when the resolved reference fluid ran): time, x_range,
  y_range, shape (nx, ny), u (nx+1, ny), v (nx, ny+1), p (nx, ny) on the MAC grid of
  ``fluid_ref.grid``;

and writes RESULTS/vtk/:

* ``grains_XXXXXX.vtp``: PolyData, one vertex per grain at (x, y, 0); point arrays
  radius, diameter (m), velocity (m/s, 3-vector, z = 0), speed (m/s), solid_fraction (-),
  fluid_velocity (m/s, 3-vector), fluid_speed (m/s), drag (N, 3-vector), contacts;
* ``base.vtp``: the fixed base grains, point arrays radius, diameter (m);
* ``fluid_XXXXXX.vtr``: RectilinearGrid of the nx x ny cells (z = 0); cell arrays
  velocity (m/s, 3-vector, face values averaged to the centre), speed (m/s), pressure
  (Pa, as stored), vorticity (1/s), solid_fraction (-);
* ``grains.pvd``, ``fluid.pvd``: the time series (each DataSet's timestep is the frame
  time), so ParaView opens each as one animation.

Every data file also carries a field array ``TimeValue`` (s), which ParaView uses when
the files are opened without the .pvd.

Vorticity omega = dv/dx - du/dy at the cell centres: the face values are averaged to the
centres and differentiated there with ``numpy.gradient`` (central differences inside,
second-order one-sided differences at the edges of the grid; no wall condition is
assumed, unlike ``fluid_ref.output``, which uses ghost values of the wall condition).
It is exact for velocity fields linear in x and y.

Solid fraction of a cell: the cell-count estimate. Each grain (moving grains of the frame
with the same index, and base grains) whose centre lies in the grid adds pi r^2 to the cell
that contains its centre; the sum is divided by the cell area dx dy. A grain straddling
cells is counted wholly in one, so the field is blocky at the scale of a grain and can
exceed 1 in a cell smaller than a grain.

Rendering is elsewhere (``hybrid.render``); export never depends on it.
"""
from __future__ import annotations

import re
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from hybrid.results import FRAME_FORMAT
from hybrid.results import load_npz as load_data_file

FRAME_RE = re.compile(r"^(grains|fluid)_(\d{6})\.npz$")
GRAIN_VECTORS = ("vel", "fluid_velocity", "drag")
GRAIN_SCALARS = ("radius", "solid_fraction", "contacts")


def find_frames(results_dir) -> tuple[Path, dict[int, Path], dict[int, Path]]:
    """(frames folder, {index: grains npz}, {index: fluid npz}); ValueError if there are none."""
    results = Path(results_dir)
    frames = results / "frames"
    if not results.is_dir():
        raise ValueError(f"results folder {results} does not exist")
    if not frames.is_dir():
        raise ValueError(f"results folder {results} has no frames/ folder (expected "
                         f"{frames}/grains_000000.npz, ...): was the run written with frame "
                         f"output?")
    grains, fluid = {}, {}
    for f in frames.iterdir():
        m = FRAME_RE.match(f.name)
        if m:
            (grains if m.group(1) == "grains" else fluid)[int(m.group(2))] = f
    if not grains:
        raise ValueError(f"{frames} holds no grain frames (grains_000000.npz, ...)")
    return frames, dict(sorted(grains.items())), dict(sorted(fluid.items()))


def load_npz(path: Path) -> dict:
    """The arrays of one frame file (never unpickled); a damaged, truncated or foreign file
    raises hybrid.results.DataFileError naming it."""
    arrays, _meta = load_data_file(
        path, FRAME_FORMAT, "hybrid frame file",
        f"Run the case again (hybrid run CASE --out {Path(path).parent.parent} --overwrite) to "
        f"write its frames anew, or remove the file.", require_meta=False)
    return arrays


def load_grains(path: Path) -> dict:
    """One grains frame as float/int arrays, shapes checked; missing optional arrays left out."""
    d = load_npz(path)
    for key in ("time", "pos", "radius"):
        if key not in d:
            raise ValueError(f"grain frame {path} lacks '{key}'")
    pos = np.asarray(d["pos"], dtype=float).reshape(-1, 2)
    n = len(pos)
    out = {"time": float(d["time"]), "pos": pos}
    for key in GRAIN_VECTORS:
        if key in d:
            a = np.asarray(d[key], dtype=float)
            if a.shape != (n, 2):
                raise ValueError(f"grain frame {path}: '{key}' has shape {a.shape}, "
                                 f"expected ({n}, 2) like pos")
            out[key] = a
    for key in GRAIN_SCALARS:
        if key in d:
            a = np.asarray(d[key])
            if a.shape != (n,):
                raise ValueError(f"grain frame {path}: '{key}' has shape {a.shape}, "
                                 f"expected ({n},) like pos")
            out[key] = a.astype(np.int64 if key == "contacts" else float)
    return out


def load_fluid(path: Path) -> dict:
    """One fluid frame, shapes checked against (nx, ny)."""
    d = load_npz(path)
    for key in ("time", "x_range", "y_range", "shape", "u", "v", "p"):
        if key not in d:
            raise ValueError(f"fluid frame {path} lacks '{key}'")
    nx, ny = (int(s) for s in d["shape"])
    want = {"u": (nx + 1, ny), "v": (nx, ny + 1), "p": (nx, ny)}
    for key, shape in want.items():
        if d[key].shape != shape:
            raise ValueError(f"fluid frame {path}: '{key}' has shape {d[key].shape}, expected "
                             f"{shape} for a grid of shape ({nx}, {ny})")
    return {"time": float(d["time"]), "x_range": np.asarray(d["x_range"], dtype=float),
            "y_range": np.asarray(d["y_range"], dtype=float), "nx": nx, "ny": ny,
            "u": np.asarray(d["u"], dtype=float), "v": np.asarray(d["v"], dtype=float),
            "p": np.asarray(d["p"], dtype=float)}


def _xyz(a2: np.ndarray) -> np.ndarray:
    a2 = np.asarray(a2, dtype=float).reshape(-1, 2)
    return np.column_stack([a2, np.zeros(len(a2))])


def _time_field(mesh, time: float) -> None:
    mesh.field_data["TimeValue"] = np.array([time])


def grains_polydata(fr: dict):
    import pyvista as pv
    if not len(fr["pos"]):              # no grains (pyvista refuses empty arrays)
        mesh = pv.PolyData()
        _time_field(mesh, fr["time"])
        return mesh
    mesh = pv.PolyData(_xyz(fr["pos"]))
    pd = mesh.point_data
    if "radius" in fr:
        pd["radius"] = fr["radius"]
        pd["diameter"] = 2.0 * fr["radius"]
    if "vel" in fr:
        pd["velocity"] = _xyz(fr["vel"])
        pd["speed"] = np.hypot(fr["vel"][:, 0], fr["vel"][:, 1])
    if "solid_fraction" in fr:
        pd["solid_fraction"] = fr["solid_fraction"]
    if "fluid_velocity" in fr:
        pd["fluid_velocity"] = _xyz(fr["fluid_velocity"])
        pd["fluid_speed"] = np.hypot(fr["fluid_velocity"][:, 0], fr["fluid_velocity"][:, 1])
    if "drag" in fr:
        pd["drag"] = _xyz(fr["drag"])
    if "contacts" in fr:
        pd["contacts"] = fr["contacts"]
    _time_field(mesh, fr["time"])
    return mesh


def cell_fields(fl: dict, grain_pos=None, grain_radius=None) -> dict:
    """Cell-centred arrays (nx, ny[, 2]) of a fluid frame: velocity, speed, pressure,
    vorticity, and solid_fraction (cell-count estimate) when grains are given."""
    nx, ny = fl["nx"], fl["ny"]
    (x0, x1), (y0, y1) = fl["x_range"], fl["y_range"]
    dx, dy = (x1 - x0) / nx, (y1 - y0) / ny
    uc = 0.5 * (fl["u"][1:, :] + fl["u"][:-1, :])
    vc = 0.5 * (fl["v"][:, 1:] + fl["v"][:, :-1])
    dvdx = np.gradient(vc, dx, axis=0, edge_order=2 if nx >= 3 else 1)
    dudy = np.gradient(uc, dy, axis=1, edge_order=2 if ny >= 3 else 1)
    out = {"velocity": np.stack([uc, vc], axis=-1), "speed": np.hypot(uc, vc),
           "pressure": fl["p"], "vorticity": dvdx - dudy}
    if grain_pos is not None:
        out["solid_fraction"] = solid_fraction_cells(
            fl["x_range"], fl["y_range"], (nx, ny), grain_pos, grain_radius)
    return out


def solid_fraction_cells(x_range, y_range, shape, pos, radius) -> np.ndarray:
    """Cell-count estimate (nx, ny): sum of pi r^2 of the grains whose centre lies in a
    cell (closed grid rectangle; centres outside are ignored), over dx dy."""
    (x0, x1), (y0, y1) = (float(a) for a in x_range), (float(a) for a in y_range)
    nx, ny = (int(s) for s in shape)
    dx, dy = (x1 - x0) / nx, (y1 - y0) / ny
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    r = np.asarray(radius, dtype=float).reshape(-1)
    inside = (pos[:, 0] >= x0) & (pos[:, 0] <= x1) & (pos[:, 1] >= y0) & (pos[:, 1] <= y1)
    i = np.clip(np.floor((pos[inside, 0] - x0) / dx).astype(int), 0, nx - 1)
    j = np.clip(np.floor((pos[inside, 1] - y0) / dy).astype(int), 0, ny - 1)
    area = np.zeros((nx, ny))
    np.add.at(area, (i, j), np.pi * r[inside] ** 2)
    return area / (dx * dy)


def fluid_grid(fl: dict, fields: dict):
    import pyvista as pv
    nx, ny = fl["nx"], fl["ny"]
    x = np.linspace(fl["x_range"][0], fl["x_range"][1], nx + 1)
    y = np.linspace(fl["y_range"][0], fl["y_range"][1], ny + 1)
    grid = pv.RectilinearGrid(x, y, np.array([0.0]))
    # VTK orders cells with x fastest: flatten (nx, ny) arrays in Fortran order
    for name, a in fields.items():
        if a.ndim == 3:
            flat = np.column_stack([a[..., 0].ravel(order="F"), a[..., 1].ravel(order="F"),
                                    np.zeros(nx * ny)])
        else:
            flat = a.ravel(order="F")
        grid.cell_data[name] = flat
    _time_field(grid, fl["time"])
    return grid


def write_pvd(path: Path, entries: list[tuple[float, str]]) -> None:
    """ParaView collection file: one DataSet per (time, file name relative to the .pvd)."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines))


def export(results_dir) -> dict:
    """Write RESULTS/vtk/ (see the module docstring); return what was written.

    Raises ValueError naming the folder when RESULTS/frames is missing or holds no grain
    frames, or when a frame lacks an array or has one of the wrong shape.
    """
    results = Path(results_dir)
    frames, grain_files, fluid_files = find_frames(results)
    out = results / "vtk"
    out.mkdir(parents=True, exist_ok=True)
    for old in list(out.glob("grains_*.vtp")) + list(out.glob("fluid_*.vtr")):
        old.unlink()                      # frames of an earlier export that may be gone now

    base_pos = base_radius = None
    base_path = None
    if (frames / "base.npz").exists():
        b = load_npz(frames / "base.npz")
        if "base_pos" not in b or "base_radius" not in b:
            raise ValueError(f"{frames / 'base.npz'} lacks base_pos or base_radius")
        base_pos = np.asarray(b["base_pos"], dtype=float).reshape(-1, 2)
        base_radius = np.asarray(b["base_radius"], dtype=float).reshape(-1)
        import pyvista as pv
        base = pv.PolyData(_xyz(base_pos)) if len(base_pos) else pv.PolyData()
        if len(base_pos):
            base.point_data["radius"] = base_radius
            base.point_data["diameter"] = 2.0 * base_radius
        base_path = out / "base.vtp"
        base.save(base_path)

    grains_entries, fluid_entries, grain_frames = [], [], {}
    missing = set()
    n_grains = 0
    for k, f in grain_files.items():
        fr = load_grains(f)
        grain_frames[k] = fr
        missing |= {key for key in GRAIN_VECTORS + GRAIN_SCALARS if key not in fr}
        n_grains = max(n_grains, len(fr["pos"]))
        name = f"grains_{k:06d}.vtp"
        grains_polydata(fr).save(out / name)
        grains_entries.append((fr["time"], name))
    write_pvd(out / "grains.pvd", grains_entries)

    fluid_shape = None
    no_grains_for = []
    for k, f in fluid_files.items():
        fl = load_fluid(f)
        fluid_shape = (fl["nx"], fl["ny"])
        gpos = grad = None
        if k in grain_frames and "radius" in grain_frames[k]:
            gpos, grad = grain_frames[k]["pos"], grain_frames[k]["radius"]
            if base_pos is not None:
                gpos = np.concatenate([gpos, base_pos])
                grad = np.concatenate([grad, base_radius])
        else:
            no_grains_for.append(k)
        name = f"fluid_{k:06d}.vtr"
        fluid_grid(fl, cell_fields(fl, gpos, grad)).save(out / name)
        fluid_entries.append((fl["time"], name))
    fluid_pvd = None
    if fluid_entries:
        fluid_pvd = out / "fluid.pvd"
        write_pvd(fluid_pvd, fluid_entries)
    elif (out / "fluid.pvd").exists():
        (out / "fluid.pvd").unlink()

    return {"vtk_dir": out,
            "grains_frames": len(grains_entries), "grains_pvd": out / "grains.pvd",
            "grains_files": [out / n for _, n in grains_entries], "n_grains": n_grains,
            "base": base_path, "n_base": 0 if base_pos is None else len(base_pos),
            "fluid_frames": len(fluid_entries), "fluid_pvd": fluid_pvd,
            "fluid_files": [out / n for _, n in fluid_entries], "fluid_shape": fluid_shape,
            "time_range": (grains_entries[0][0], grains_entries[-1][0]),
            "missing_grain_arrays": sorted(missing),
            "fluid_frames_without_grains": no_grains_for}
