"""VTK export of a results folder for ParaView (``hybrid export RESULTS_DIR``).

Reads RESULTS/frames/ (hybrid.core.frames lists their arrays) and writes RESULTS/vtk/:

* ``grains_XXXXXX.vtu``: the mobile grains of one frame, an UnstructuredGrid written by
  meshio (so ``meshio.read`` reads it back as well as ParaView and pyvista do):

  - points: the n mobile grains, then those fixed base grains of base.npz that end a
    contact line of this frame; a 3D scene's (x, y, z) as they are, a 2D scene's at z = 0
    (the frames' D = pos.shape[1]);
  - cells: one ``vertex`` per mobile grain (n), then one ``line`` per contact, grain centre
    to grain centre (a base grain's for a contact with the base): the contact network,
    whose cell array normal_force (N) shows the force chains;
  - point arrays: id (the grain's index, the same in every frame: ParaView's tracks; base
    grain j is N + j, N the most mobile grains of any frame, base_ids), base (1 for a base
    grain), radius, diameter (m), velocity (m/s, 3-vector; z = 0 in 2D),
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

* ``base.vtu``: all m base grains, once (they never move; a 3D base of 63,001 grains
  repeated in every frame was 93 % of each file), as vertices with the point arrays of the
  grains files but ``contacts``; part 1 of every time of grains.pvd.
  A frame written before the contact network was stored exports without lines (logged).
* ``fluid_XXXXXX.vtr``: RectilinearGrid of the nx x ny cells (z = 0), written by pyvista;
  cell arrays velocity (m/s, 3-vector, face values averaged to the centre), speed (m/s),
  pressure (Pa, as stored), vorticity (1/s), solid_fraction (-); field array TimeValue (s);
* ``grains.pvd``, ``fluid.pvd``: the time series (each DataSet's timestep is the frame
  time), so ParaView opens each as one animation; grains.pvd's every time has two parts,
  the frame's grains file (0) and base.vtu (1).
* ``open_in_paraview.py``: ``paraview --script=`` (or ``pvpython``) it to open grains.pvd
  framed on the mobile grains (mobile_bounds), not on the base, the grains as spheres of
  their diameter coloured by speed, the base grey, the contact lines by normal_force, each
  colour range from 0 to the COLOUR_PERCENTILE-th percentile of all frames' values pooled
  (normal_force_range, speed_range: the peak of one impact would make every other contact
  the colour of zero; ParaView's own range is the first frame's, all grains at rest).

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

Rendering is elsewhere (``hybrid.post.render``); export never depends on it.
"""
from __future__ import annotations

import logging
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from hybrid.core import results
from hybrid.core.frames import CONTACT_KEYS, GRAIN_SCALARS, GRAIN_VECTORS, find_frames, load_base
from hybrid.core.frames import load_fluid, load_grains
from hybrid.core.layout import RunFolder, VtkFolder

log = logging.getLogger(__name__)

#: the attributes ParaView shows on open, per section of a grains file: colour the grains by
#: their speed, the contact lines by their normal force
ACTIVE = {"PointData": {"Scalars": "speed", "Vectors": "velocity"},
          "CellData": {"Scalars": "normal_force"}}
#: the percentile of all frames' values (contact normal forces, grain speeds) that tops the
#: script's colour ranges
COLOUR_PERCENTILE = 99.0
#: the view script; str.format fills in bounds, force_range, speed_range, dimension,
#: percentile and the file names (script, series, base)
VIEW_SCRIPT = '''"""Open this export in ParaView, framed on the mobile grains (written by hybrid export).

    paraview --script={script}      the GUI
    pvpython {script} [view.png]    no GUI: the last frame saved to view.png
                                               (xvfb-run -a pvpython ... without a display)

{series}: the mobile grains as spheres of their diameter coloured by speed, the fixed
base grains ({base}, part 1 at every time of {series}) as grey points, the contact
lines coloured by normal_force; each colour range from 0 to the {percentile:g}th percentile
of all frames' values (so that one impact does not set it); the camera frames the mobile
grains of every frame, not the base (hybrid's docs/vtk.md).
"""
import os
import sys

from paraview.simple import (ColorBy, ExtractCellsByType, GetActiveViewOrCreate,
                             GetAnimationScene, GetColorTransferFunction, Glyph, PVDReader,
                             Render, SaveScreenshot, Show, Threshold)

HERE = os.path.dirname(os.path.abspath(__file__))
#: (xmin, xmax, ymin, ymax, zmin, zmax) in m: the mobile grains of all frames
MOBILE_BOUNDS = {bounds!r}
#: the colour ranges of normal_force (N) and speed (m/s)
NORMAL_FORCE_RANGE = {force_range!r}
SPEED_RANGE = {speed_range!r}
#: the scene's dimension: 2 (the x-y plane, seen from +z) or 3 (y up, seen obliquely)
DIMENSION = {dimension}

grains = PVDReader(registrationName="{series}", FileName=os.path.join(HERE, "{series}"))
view = GetActiveViewOrCreate("RenderView")


def part(name, base):
    """The grains of {series} with base == 0 (mobile) or 1 (base) as a Threshold."""
    return Threshold(registrationName=name, Input=grains, Scalars=["POINTS", "base"],
                     LowerThreshold=base, UpperThreshold=base)


spheres = Glyph(registrationName="mobile grains", Input=part("mobile", 0),
                GlyphType="Sphere", GlyphMode="All Points")
spheres.ScaleArray = ["POINTS", "diameter"]
spheres.GlyphType.Radius = 0.5
spheres.ScaleFactor = 1.0                     # after ScaleArray, which proposes another
spheres.OrientationArray = ["POINTS", "No orientation array"]
shown = Show(spheres, view)
ColorBy(shown, ("POINTS", "speed"))
shown.SetScalarBarVisibility(view, True)


def fix_range(name, lo_hi):
    """Colour ``name`` over lo_hi at every time (not over the frame first shown)."""
    if lo_hi[1] > lo_hi[0]:
        lut = GetColorTransferFunction(name)
        lut.AutomaticRescaleRangeMode = "Never"
        lut.RescaleTransferFunction(*lo_hi)


fix_range("speed", SPEED_RANGE)

base = Show(part("base grains", 1), view)
ColorBy(base, None)
base.AmbientColor = base.DiffuseColor = [0.6, 0.6, 0.6]
base.Representation = "Points"

lines = Show(ExtractCellsByType(registrationName="contacts", Input=grains,
                                CellTypes=["Line"]), view)
ColorBy(lines, ("CELLS", "normal_force"))
lines.LineWidth = 2.0
fix_range("normal_force", NORMAL_FORCE_RANGE)
lines.SetScalarBarVisibility(view, True)

lo, hi = MOBILE_BOUNDS[0::2], MOBILE_BOUNDS[1::2]
centre = [0.5 * (a + b) for a, b in zip(lo, hi)]
size = max(b - a for a, b in zip(lo, hi))
look = [0.0, 0.0, 1.0] if DIMENSION == 2 else [0.6, 0.45, 1.0]
view.CameraFocalPoint = centre
view.CameraPosition = [c + 3.0 * size * d for c, d in zip(centre, look)]
view.CameraViewUp = [0.0, 1.0, 0.0]
if DIMENSION == 2:
    view.InteractionMode = "2D"
view.SMProxy.ResetCamera(*MOBILE_BOUNDS)
scene = GetAnimationScene()
scene.UpdateAnimationUsingDataTimeSteps()
if len(sys.argv) > 1:
    scene.AnimationTime = grains.TimestepValues[-1]
    SaveScreenshot(sys.argv[1], view, ImageResolution=[1200, 900])
else:
    Render(view)
'''


def _xyz(a: np.ndarray) -> np.ndarray:
    """Points or vectors (k, D), D = 2 or 3, as (k, 3): a 2D one gets z = 0."""
    a = np.asarray(a, dtype=float)
    return a if a.shape[1] == 3 else np.column_stack([a, np.zeros(len(a))])


def _time_field(mesh, time: float) -> None:
    mesh.field_data["TimeValue"] = np.array([time])


def base_ids(n_mobile: int, m: int) -> np.ndarray:
    """The ``id`` of base grains 0..m-1 in every file of an export: after the ids of the
    most mobile grains any frame holds, so that no id is a mobile grain's in another frame
    (a discharge adds grains as it runs)."""
    return n_mobile + np.arange(m, dtype=np.int64)


def _base_arrays(fr: dict, m: int, dim: int) -> dict:
    """The point arrays of m base grains matching frame ``fr``'s: at rest, no fluid force,
    no solid fraction or fluid velocity (NaN)."""
    rest, undefined = np.zeros(m), np.full(m, np.nan)
    pd = {}
    for key, name, absent in (("vel", "velocity", rest), ("fluid_velocity", "fluid_velocity",
                                                          undefined), ("drag", "drag", rest)):
        if key in fr:
            pd[name] = np.column_stack([absent] * 3)
    if "vel" in fr:
        pd["speed"] = rest.copy()
    if "omega" in fr:
        pd["omega"] = np.zeros((m,) + fr["omega"].shape[1:])
    if "solid_fraction" in fr:
        pd["solid_fraction"] = undefined.copy()
    if "fluid_velocity" in fr:
        pd["fluid_speed"] = undefined.copy()
    return pd


def same_dimension(fr: dict, base_pos: np.ndarray, source: Path) -> None:
    """ValueError naming ``source`` when the base grains are of another dimension than the
    frame's grains (files of two runs mixed)."""
    dim = fr["pos"].shape[1]
    if base_pos.shape[1] != dim:
        raise ValueError(f"grain frame {source} holds {dim}D grains but {RunFolder.BASE_FRAME} "
                         f"{base_pos.shape[1]}D base grains: the frames are of two runs")


def base_mesh(base: tuple[np.ndarray, np.ndarray], fr: dict, n_mobile: int):
    """The meshio.Mesh of base.vtu: the m fixed base grains, once for the whole export, as
    vertices with the point arrays of the grains files (``fr``: a frame whose arrays they
    match; ids base_ids(n_mobile, m)); no contacts array (a base grain's count changes from
    frame to frame: the frames' contact ends carry it)."""
    import meshio  # meshio: slow to import, only VTK files need it
    pos, r = base
    m = len(pos)
    pd = {"id": base_ids(n_mobile, m), "base": np.ones(m, np.uint8), "radius": r,
          "diameter": 2.0 * r, **_base_arrays(fr, m, pos.shape[1])}
    return meshio.Mesh(_xyz(pos), [("vertex", np.arange(m, dtype=np.int64).reshape(-1, 1))],
                       point_data=pd)


def scene_mesh(fr: dict, base: tuple[np.ndarray, np.ndarray] | None, source: Path,
               n_mobile: int | None = None):
    """The meshio.Mesh of one grains frame ``fr`` (hybrid.core.frames.load_grains): its mobile
    grains as vertices, and as line ends only (points without a vertex) the base grains of
    ``base`` (load_base; None: none) that touch a grain in this frame; see the module
    docstring.  ``n_mobile``: the most mobile grains of any frame of the export (base_ids;
    default this frame's).  ValueError naming ``source`` when a contact names a grain the
    frame does not hold."""
    import meshio  # meshio: slow to import, only VTK files need it
    n, dim = fr["pos"].shape
    base_pos, base_r = base if base is not None else (np.zeros((0, dim)), np.zeros(0))
    same_dimension(fr, base_pos, source)
    m = len(base_pos)
    pairs = fr.get("contact_pairs", np.zeros((0, 2), np.int64))
    if len(pairs) and (pairs.min() < 0 or pairs.max() >= n + m):
        raise ValueError(f"grain frame {source}: contact_pairs name grain {int(pairs.max())}, "
                         f"but the frame holds {n} grains and {RunFolder.BASE_FRAME} {m} base "
                         f"grains")
    touched = np.unique(pairs[pairs >= n]) - n          # base grains at a contact line's end
    k = len(touched)
    ends = np.arange(n + m, dtype=np.int64)             # frame id -> point of this file
    ends[n + touched] = n + np.arange(k)
    pd = {"id": np.concatenate([np.arange(n, dtype=np.int64),
                                base_ids(n if n_mobile is None else n_mobile, m)[touched]]),
          "base": np.concatenate([np.zeros(n, np.uint8), np.ones(k, np.uint8)]),
          "radius": np.concatenate([fr["radius"], base_r[touched]])}
    pd["diameter"] = 2.0 * pd["radius"]
    at_base = _base_arrays(fr, k, dim)
    for key, name in (("vel", "velocity"), ("fluid_velocity", "fluid_velocity"),
                      ("drag", "drag")):
        if key in fr:
            pd[name] = np.concatenate([_xyz(fr[key]), at_base[name]])
    if "vel" in fr:
        pd["speed"] = np.linalg.norm(pd["velocity"], axis=1)
    if "omega" in fr:
        pd["omega"] = np.concatenate([fr["omega"], at_base["omega"]])
    if "solid_fraction" in fr:
        pd["solid_fraction"] = np.concatenate([fr["solid_fraction"], at_base["solid_fraction"]])
    if "fluid_velocity" in fr:
        pd["fluid_speed"] = np.linalg.norm(pd["fluid_velocity"], axis=1)
    if "contacts" in fr:
        per_end = np.bincount(pairs.ravel(), minlength=n + m)[n + touched]
        pd["contacts"] = np.concatenate([fr["contacts"], per_end]).astype(np.int64)
    cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    normal_force = [np.full(n, np.nan)]
    if len(pairs):
        cells.append(("line", ends[pairs]))
        normal_force.append(fr["contact_normal_force"])
    points = _xyz(np.concatenate([fr["pos"], base_pos[touched]]))
    return meshio.Mesh(points, cells, point_data=pd, cell_data={"normal_force": normal_force})


def write_vtu(path: Path, mesh, active: dict[str, dict[str, str]] = ACTIVE) -> Path:
    """``meshio.write`` the .vtu, then name its active attributes on its PointData /
    CellData elements (meshio has no option for them): ParaView colours by these on open.
    An attribute naming an array the mesh lacks is left out."""
    return results.write_atomic_path(path, lambda tmp: _write_vtu_file(tmp, mesh, active))


def _write_vtu_file(path: Path, mesh, active: dict[str, dict[str, str]]) -> None:
    import meshio  # meshio: slow to import, only VTK files need it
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
    import pyvista as pv  # pyvista: ~1.4 s to import, only VTK files need it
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


def write_pvd(path: Path, entries: list[tuple[float, str] | tuple[float, str, int]]) -> None:
    """ParaView collection file: one DataSet per (time, file name relative to the .pvd[,
    part]); the parts of one time are read together (ParaView and pyvista: one block each)."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, name, *part in entries:
        lines.append(f'    <DataSet timestep="{t!r}" group="" part="{part[0] if part else 0}" '
                     f'file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    results.write_text(path, "\n".join(lines))


def mobile_bounds(grain_frames) -> tuple[float, ...]:
    """(xmin, xmax, ymin, ymax, zmin, zmax) in m of the mobile grains over all frames,
    their centres +- radius (zmin = zmax = 0 in 2D; all 0 without a grain): what the
    viewing script frames."""
    held = [f for f in grain_frames if len(f["pos"])]
    if not held:
        return (0.0,) * 6
    lo = _xyz(np.min([(f["pos"] - f["radius"][:, None]).min(axis=0) for f in held],
                     axis=0)[None])[0]
    hi = _xyz(np.max([(f["pos"] + f["radius"][:, None]).max(axis=0) for f in held],
                     axis=0)[None])[0]
    return tuple(float(v) for pair in zip(lo, hi) for v in pair)


def colour_range(values: np.ndarray) -> tuple[float, float]:
    """0 to the COLOUR_PERCENTILE-th percentile of the finite ``values``, (0, 0) for none."""
    values = values[np.isfinite(values)]
    if not len(values):
        return 0.0, 0.0
    return 0.0, float(np.percentile(values, COLOUR_PERCENTILE))


def normal_force_range(grain_frames) -> tuple[float, float]:
    """The colour range (N) of normal_force in the viewing script: colour_range of the
    contact forces of all frames pooled, so that one impact's peak does not make every
    other contact the colour of zero."""
    return colour_range(np.concatenate([f.get("contact_normal_force", np.zeros(0))
                                        for f in grain_frames]))


def speed_range(grain_frames) -> tuple[float, float]:
    """The colour range (m/s) of speed in the viewing script: colour_range of the mobile
    grains' speeds of all frames pooled."""
    return colour_range(np.concatenate([np.linalg.norm(f["vel"], axis=1) for f in grain_frames
                                        if "vel" in f] + [np.zeros(0)]))


def write_view_script(path: Path, bounds: tuple[float, ...], force_range: tuple[float, float],
                      speeds: tuple[float, float], dimension: int) -> None:
    """open_in_paraview.py (VIEW_SCRIPT): grains.pvd framed on the mobile grains, the
    grains coloured over ``speeds``, the contact lines over ``force_range``."""
    results.write_text(path, VIEW_SCRIPT.format(bounds=bounds, force_range=force_range,
                                                speed_range=speeds, dimension=dimension,
                                                percentile=COLOUR_PERCENTILE,
                                                script=VtkFolder.VIEW_SCRIPT,
                                                series=VtkFolder.GRAINS_SERIES,
                                                base=VtkFolder.BASE))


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

    grain_frames = {k: load_grains(f) for k, f in grain_files.items()}
    n_grains = max(len(fr["pos"]) for fr in grain_frames.values())
    k0, first = next(iter(grain_frames.items()))
    if base is not None:
        same_dimension(first, base[0], grain_files[k0])
        write_vtu(vtk.base, base_mesh(base, first, n_grains))
    grains_entries = []
    missing, no_contacts = set(), []
    n_contacts = 0
    for k, fr in grain_frames.items():
        missing |= {key for key in GRAIN_VECTORS + GRAIN_SCALARS + CONTACT_KEYS if key not in fr}
        if "contact_pairs" not in fr:
            no_contacts.append(k)
        n_contacts = max(n_contacts, len(fr.get("contact_pairs", ())))
        name = vtk.grains(k).name
        write_vtu(vtk.grains(k), scene_mesh(fr, base, grain_files[k], n_grains))
        grains_entries.append((fr["time"], name))
    write_pvd(vtk.grains_series, [e for t, name in grains_entries for e in [(t, name, 0)] +
                                  ([(t, VtkFolder.BASE, 1)] if base is not None else [])])
    if no_contacts:
        log.warning("%d of %d grain frames in %s hold no contact network (written by an "
                    "earlier hybrid): exported without contact lines", len(no_contacts),
                    len(grain_files), frames)
    bounds = mobile_bounds(grain_frames.values())
    force_range = normal_force_range(grain_frames.values())
    speeds = speed_range(grain_frames.values())
    write_view_script(vtk.view_script, bounds, force_range, speeds, first["pos"].shape[1])

    fluid_shape = None
    no_grains_for = []
    fluid_entries = []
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
            "n_base": 0 if base is None else len(base[0]),
            "base_file": None if base is None else vtk.base,
            "view_script": vtk.view_script, "mobile_bounds": bounds,
            "normal_force_range": force_range, "speed_range": speeds,
            "max_contacts": n_contacts,
            "fluid_frames": len(fluid_entries), "fluid_pvd": fluid_pvd,
            "fluid_files": [out / n for _, n in fluid_entries], "fluid_shape": fluid_shape,
            "time_range": (grains_entries[0][0], grains_entries[-1][0]),
            "missing_grain_arrays": sorted(missing),
            "frames_without_contacts": no_contacts,
            "fluid_frames_without_grains": no_grains_for}
