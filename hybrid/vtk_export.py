"""VTK export of a results folder for ParaView (``hybrid export RESULTS_DIR``).

Reads RESULTS/frames/ (hybrid.frames lists their arrays) and writes RESULTS/vtk/:

* ``grains_XXXXXX.vtu``: the granular scene of one frame, an UnstructuredGrid written by
  meshio (so ``meshio.read`` reads it back as well as ParaView and pyvista do):

  - points: the n mobile grains, then the m fixed base grains of base.npz; a 3D scene's
    (x, y, z) as they are, a 2D scene's at z = 0 (the frames' D = pos.shape[1]);
  - cells: one ``vertex`` per grain (n + m), then one ``line`` per contact, grain centre to
    grain centre (a base grain's for a contact with the base): the contact network, whose
    cell array normal_force (N) shows the force chains;
  - point arrays: id (the grain's index, the same in every frame: ParaView's tracks),
    base (1 for a base grain), radius, diameter (m), velocity (m/s, 3-vector; z = 0 in 2D),
    speed (m/s), omega (rad/s: about z in 2D, a 3-vector in 3D), solid_fraction (-),
    fluid_velocity (m/s, 3-vector, the fluid
    velocity the grain sees), fluid_speed (m/s), drag (N, 3-vector: the force ON the grain
    BY the fluid, -c (v - u)), contacts (per grain; a base grain's from the network);
    base grains are at rest and feel no fluid force (velocity, omega, drag 0), and have no
    solid fraction or fluid velocity (NaN);
  - cell array normal_force: F_n of eq. 1 on the lines (positive pushes the two grains
    apart), NaN on the vertices;
  - the active attributes ParaView colours by on open: point scalars ``speed``, point
    vectors ``velocity``, cell scalars ``normal_force`` (ACTIVE).

  A frame written before the contact network was stored exports without lines (logged).
* ``fluid_XXXXXX.vtr``: RectilinearGrid of the nx x ny cells (z = 0), written by pyvista;
  cell arrays velocity (m/s, 3-vector, face values averaged to the centre), speed (m/s),
  pressure (Pa, as stored), vorticity (1/s), solid_fraction (-); field array TimeValue (s);
* ``grains.pvd``, ``fluid.pvd``: the time series (each DataSet's timestep is the frame
  time), so ParaView opens each as one animation.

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

import logging
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from hybrid import results
from hybrid.frames import CONTACT_KEYS, GRAIN_SCALARS, GRAIN_VECTORS, find_frames, load_base
from hybrid.frames import load_fluid, load_grains
from hybrid.layout import RunFolder

log = logging.getLogger(__name__)

#: the attributes ParaView shows on open, per section of a grains file: colour the grains by
#: their speed, the contact lines by their normal force
ACTIVE = {"PointData": {"Scalars": "speed", "Vectors": "velocity"},
          "CellData": {"Scalars": "normal_force"}}


def _xyz(a: np.ndarray) -> np.ndarray:
    """Points or vectors (k, D), D = 2 or 3, as (k, 3): a 2D one gets z = 0."""
    a = np.asarray(a, dtype=float)
    return a if a.shape[1] == 3 else np.column_stack([a, np.zeros(len(a))])


def _time_field(mesh, time: float) -> None:
    mesh.field_data["TimeValue"] = np.array([time])


def scene_mesh(fr: dict, base: tuple[np.ndarray, np.ndarray] | None, source: Path):
    """The meshio.Mesh of one grains frame ``fr`` (hybrid.frames.load_grains) with the base
    grains ``base`` (load_base; None: none); see the module docstring.  ValueError naming
    ``source`` when a contact names a grain the frame does not hold."""
    import meshio
    n, dim = fr["pos"].shape
    base_pos, base_r = base if base is not None else (np.zeros((0, dim)), np.zeros(0))
    if base_pos.shape[1] != dim:
        raise ValueError(f"grain frame {source} holds {dim}D grains but {RunFolder.BASE_FRAME} "
                         f"{base_pos.shape[1]}D base grains: the frames are of two runs")
    m = len(base_pos)
    total = n + m
    rest, undefined = np.zeros(m), np.full(m, np.nan)
    pd = {"id": np.arange(total, dtype=np.int64),
          "base": np.concatenate([np.zeros(n, np.uint8), np.ones(m, np.uint8)]),
          "radius": np.concatenate([fr["radius"], base_r]),
          "diameter": 2.0 * np.concatenate([fr["radius"], base_r])}
    for key, name, absent in (("vel", "velocity", rest), ("fluid_velocity", "fluid_velocity",
                                                          undefined), ("drag", "drag", rest)):
        if key in fr:
            pd[name] = _xyz(np.concatenate([fr[key], np.column_stack([absent] * dim)]))
            pd[name][n:, 2] = absent
    if "vel" in fr:
        pd["speed"] = np.linalg.norm(pd["velocity"], axis=1)
    if "omega" in fr:
        omega = fr["omega"]
        pd["omega"] = np.concatenate([omega, np.zeros((m,) + omega.shape[1:])])
    if "solid_fraction" in fr:
        pd["solid_fraction"] = np.concatenate([fr["solid_fraction"], undefined])
    if "fluid_velocity" in fr:
        pd["fluid_speed"] = np.linalg.norm(pd["fluid_velocity"], axis=1)
    cells = [("vertex", np.arange(total, dtype=np.int64).reshape(-1, 1))]
    normal_force = [np.full(total, np.nan)]
    pairs = fr.get("contact_pairs", np.zeros((0, 2), np.int64))
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= total):
        raise ValueError(f"grain frame {source}: contact_pairs name grain {int(pairs.max())}, "
                         f"but the frame holds {n} grains and {RunFolder.BASE_FRAME} {m} base grains")
    if "contacts" in fr:
        per_base = np.bincount(pairs.ravel(), minlength=total)[n:]
        pd["contacts"] = np.concatenate([fr["contacts"], per_base]).astype(np.int64)
    if len(pairs):
        cells.append(("line", pairs))
        normal_force.append(fr["contact_normal_force"])
    return meshio.Mesh(_xyz(np.concatenate([fr["pos"], base_pos])), cells, point_data=pd,
                       cell_data={"normal_force": normal_force})


def write_vtu(path: Path, mesh, active: dict[str, dict[str, str]] = ACTIVE) -> Path:
    """``meshio.write`` the .vtu, then name its active attributes on its PointData /
    CellData elements (meshio has no option for them): ParaView colours by these on open.
    An attribute naming an array the mesh lacks is left out."""
    return results.write_atomic_path(path, lambda tmp: _write_vtu_file(tmp, mesh, active))


def _write_vtu_file(path: Path, mesh, active: dict[str, dict[str, str]]) -> None:
    import meshio
    meshio.write(path, mesh, file_format="vtu")
    names = {"PointData": set(mesh.point_data), "CellData": set(mesh.cell_data)}
    text = Path(path).read_text()
    for section, attrs in active.items():
        marks = " ".join(f'{k}="{v}"' for k, v in attrs.items() if v in names[section])
        if marks and names[section]:
            tag = f"<{section}>"
            if text.count(tag) != 1:
                raise RuntimeError(f"{path}: meshio wrote {text.count(tag)} {tag} elements, "
                                   f"expected 1; cannot name the active {section} arrays")
            text = text.replace(tag, f"<{section} {marks}>")
    Path(path).write_text(text)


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
    results.write_text(path, "\n".join(lines))


def export(results_dir) -> dict:
    """Write RESULTS/vtk/ (see the module docstring); return what was written.

    Raises ValueError naming the folder when RESULTS/frames is missing or holds no grain
    frames, or when a frame lacks an array or has one of the wrong shape.
    """
    results_dir = Path(results_dir)
    frames, grain_files, fluid_files = find_frames(results_dir)
    vtk = RunFolder(results_dir).vtk
    out = vtk.path
    out.mkdir(parents=True, exist_ok=True)
    for old in vtk.stale():                 # frames of an earlier export that may be gone now
        old.unlink()
    base = load_base(frames)

    grains_entries, fluid_entries, grain_frames = [], [], {}
    missing, no_contacts = set(), []
    n_grains = n_contacts = 0
    for k, f in grain_files.items():
        fr = load_grains(f)
        grain_frames[k] = fr
        missing |= {key for key in GRAIN_VECTORS + GRAIN_SCALARS + CONTACT_KEYS if key not in fr}
        if "contact_pairs" not in fr:
            no_contacts.append(k)
        n_grains = max(n_grains, len(fr["pos"]))
        n_contacts = max(n_contacts, len(fr.get("contact_pairs", ())))
        name = vtk.grains(k).name
        write_vtu(vtk.grains(k), scene_mesh(fr, base, f))
        grains_entries.append((fr["time"], name))
    write_pvd(vtk.grains_series, grains_entries)
    if no_contacts:
        log.warning("%d of %d grain frames in %s hold no contact network (written by an "
                    "earlier hybrid): exported without contact lines", len(no_contacts),
                    len(grain_files), frames)

    fluid_shape = None
    no_grains_for = []
    for k, f in fluid_files.items():
        fl = load_fluid(f)
        fluid_shape = (fl["nx"], fl["ny"])
        gpos = grad = None
        if k in grain_frames and "radius" in grain_frames[k]:
            gpos, grad = grain_frames[k]["pos"], grain_frames[k]["radius"]
            if base is not None:
                gpos = np.concatenate([gpos, base[0]])
                grad = np.concatenate([grad, base[1]])
        else:
            no_grains_for.append(k)
        name = vtk.fluid(k).name
        grid = fluid_grid(fl, cell_fields(fl, gpos, grad))
        results.write_atomic_path(vtk.fluid(k), grid.save, keep_suffix=True)
        fluid_entries.append((fl["time"], name))
    fluid_pvd = None
    if fluid_entries:
        fluid_pvd = vtk.fluid_series
        write_pvd(fluid_pvd, fluid_entries)
    elif vtk.fluid_series.exists():
        vtk.fluid_series.unlink()

    return {"vtk_dir": out,
            "grains_frames": len(grains_entries), "grains_pvd": vtk.grains_series,
            "grains_files": [out / n for _, n in grains_entries], "n_grains": n_grains,
            "n_base": 0 if base is None else len(base[0]), "max_contacts": n_contacts,
            "fluid_frames": len(fluid_entries), "fluid_pvd": fluid_pvd,
            "fluid_files": [out / n for _, n in fluid_entries], "fluid_shape": fluid_shape,
            "time_range": (grains_entries[0][0], grains_entries[-1][0]),
            "missing_grain_arrays": sorted(missing),
            "frames_without_contacts": no_contacts,
            "fluid_frames_without_grains": no_grains_for}
