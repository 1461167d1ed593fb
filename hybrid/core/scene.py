"""Build the paper's scene from a validated case: material, bed, base, release, force model."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Callable

import numpy as np

from dem.bed import PourError, PourProtocol, prepare_bed
from dem.grains import Grains
from dem.material import Material
from dem.timestep import check_time_step
from dem.walls import Walls
from hybrid.core import discharge, results
from hybrid.core.case import SCHEMA
from hybrid.core.layout import bed_cache
from hybrid.errors import CaseError
from hybrid.forces import FluidForces
from hybrid.forces.from_case import force_model
from hybrid.forces.solid_fraction import SolidFraction
from hybrid.core.reference import ReferenceFluid

BED_FORMAT = 1


def check_time_step_of(case) -> None:
    """Refuse an unstable [run] dt before any work is done (dem.timestep.TimeStepError)."""
    g = case.grains
    check_time_step(case.run.dt, material(case), 0.5 * g.diameter, g.density)


def gravity_vector(case) -> np.ndarray:
    """The gravity of the [scene] (m/s^2): g along -y, a vector of the [scene] dimension."""
    g = np.zeros(case.scene.dimension)
    g[1] = -case.scene.gravity
    return g


def material(case) -> Material:
    """The contact law of the case's [contact] sub-models (dem.material.Material.from_case)."""
    return Material.from_case(case)


def reference_solver(case, cell_size: float | None = None):
    """The resolved reference fluid over the tank: base_width x height, grid of cell_size (m)."""
    from fluid_ref import StaggeredGrid, StokesBrinkman  # py-pde: slow to import
    r, s = case.reference, case.scene
    h = r.cell_size if cell_size is None else cell_size
    half = 0.5 * s.base_width
    shape = (max(2, int(round(2 * half / h))), max(2, int(round(r.height / h))))
    grid = StaggeredGrid((-half, half), (0.0, r.height), shape)
    return StokesBrinkman(grid, case.fluid.density, case.fluid.viscosity, r.dt,
                          top=r.top)


def fluid_forces(case, model: int | None = None, fluid: str = "model",
                 cell_size: float | None = None) -> FluidForces:
    """The coupling provider: the force model; with fluid="reference" the resolved fluid
    replaces the model's disturbance (two-way coupled), keeping its drag and added mass: the
    Stokes/Brinkman or the Navier-Stokes one, as [reference] physics chooses
    (hybrid.core.ns_reference.choose_physics)."""
    fm = force_model(case, model)
    if fluid == "reference":
        from hybrid.core import ns_reference  # py-pde: slow to import
        physics, why = ns_reference.choose_physics(case, model)
        if physics == "navier-stokes":
            fm.disturbance = ns_reference.source_of(case, why, cell_size)
        else:
            fm.disturbance = ReferenceFluid(reference_solver(case, cell_size),
                                            case.reference.grain_depth)
    return FluidForces(fm, case.fluid.density, case.fluid.viscosity,
                       sample_interval=case.run.output_interval,
                       solid_fraction_rule=SolidFraction.from_case(case.force_model))


# -- the prepared bed --------------------------------------------------------
def _bed_recipe(case) -> dict:
    prep = case.preparation.to_dict()
    if prep["lattice_spacing"] == 1.0:       # beds cached before the key existed keep their hash
        del prep["lattice_spacing"]
    if prep["release_state"] == "pressed":   # likewise: the state every earlier bed was stored in
        del prep["release_state"]
    grains = case.grains.to_dict()
    # likewise: what were [grains] keys before [contact] keep their names there (wet damping
    # was restitution_model = "wet", sds rolling a rolling_friction above 0); any other
    # [contact] value that is not the default joins the recipe as itself
    law = case.contact.to_dict()
    if law["damping"] == "wet":
        grains["restitution_model"] = "wet"
        grains["restitution_viscosity"] = case.fluid.viscosity     # the law reads it
    if law["critical_stokes"] != SCHEMA["contact"]["critical_stokes"].default:
        grains["critical_stokes"] = law["critical_stokes"]
    if law["rolling"] == "sds":
        grains["rolling_friction"] = law["rolling_friction"]
    recipe = {"format": BED_FORMAT, "grains": grains, "preparation": prep,
              "gravity": case.scene.gravity, "dt": case.run.dt}
    known = {("damping", "wet"), ("rolling", "sds"), ("critical_stokes", law["critical_stokes"]),
             ("rolling_friction", law["rolling_friction"])}
    other = {k: v for k, v in law.items()
             if v != SCHEMA["contact"][k].default and (k, v) not in known}
    if other:
        recipe["contact"] = other
    if case.scene.dimension != 2:                  # 2D beds keep their hash
        recipe["dimension"] = case.scene.dimension
    return recipe


def bed_path(case, case_dir: Path) -> Path:
    """Where the prepared bed of this case is cached: beds/ beside the case file."""
    key = hashlib.sha256(json.dumps(_bed_recipe(case), sort_keys=True).encode()).hexdigest()[:12]
    return bed_cache(case_dir, key)


def lattice_bed(n: int, diameter: float, columns: int, spacing: float = 1.0,
                dimension: int = 2) -> np.ndarray:
    """Centres (n, dimension) of a packed column, ``columns`` wide, ``spacing`` diameters apart
    (1: touching), centred on the release axis, bottom at y = d/2: in 2D a hex column; in 3D
    layers of columns x columns on a square grid, each layer shifted by half a pitch in x and
    z over the one below (a face-centred cubic stacking, layers pitch / sqrt 2 apart)."""
    pitch = spacing * diameter
    if dimension == 2:
        rows = np.arange(n) // columns
        cols = np.arange(n) % columns
        x = (cols + 0.5 * (rows % 2) - 0.5 * (columns - 1)) * pitch
        y = 0.5 * diameter + rows * pitch * np.sqrt(3.0) / 2.0
        return np.column_stack([x, y])
    layer, k = np.divmod(np.arange(n), columns * columns)
    shift = 0.5 * (layer % 2) - 0.5 * (columns - 1) - 0.25
    x = (k % columns + shift) * pitch
    z = (k // columns + shift) * pitch
    y = 0.5 * diameter + layer * pitch / np.sqrt(2.0)
    return np.column_stack([x, y, z])


def make_bed(case, progress: Callable[[str], None] = lambda s: None,
             stop: Callable[[], bool] = lambda: False) -> np.ndarray:
    """Grain centres (n, D) of a freshly prepared bed of the [scene] dimension D (container
    frame, floor at y = 0); ``stop``: see dem.bed.prepare_bed."""
    g, p = case.grains, case.preparation
    dim = case.scene.dimension
    if p.method == "lattice":
        spacing = p.lattice_spacing
        columns = max(1, int(p.container_width / (spacing * g.diameter)))
        return lattice_bed(g.count, g.diameter, min(columns, g.count), spacing, dim)
    protocol = PourProtocol(p.container_width, p.container_height, p.wall_grain_count,
                            p.wall_grain_diameter, p.compression_force, p.wall_speed,
                            p.settle_speed, p.max_settle_time,
                            release_state=p.release_state)
    try:
        bed = prepare_bed(g.count, g.diameter, g.density, material(case),
                          case.run.dt, case.scene.gravity, protocol, p.seed, progress, stop,
                          dimension=dim)
    except PourError as exc:
        raise CaseError(f"[grains] count = {g.count}: {exc} ([preparation] container_height "
                        f"= {p.container_height} m), or lower the count") from None
    return bed.pos


def load_or_prepare_bed(case, case_dir: Path, regenerate: bool = False,
                        progress: Callable[[str], None] = lambda s: None,
                        stop: Callable[[], bool] = lambda: False) -> np.ndarray:
    """The cached bed of this case, prepared (and cached, atomically) if missing, damaged
    (said through ``progress``) or if ``regenerate``; ``stop``: see dem.bed.prepare_bed.
    A case with a [source] has no bed: its grains' parking places (hybrid.core.discharge)."""
    if discharge.active(case):
        src = case.source
        return discharge.parking(case.grains.count, case.grains.diameter,
                                 src.height, src.x, src.z,
                                 case.scene.dimension)
    path = bed_path(case, case_dir)
    if path.exists() and not regenerate:
        try:
            return _cached_bed(path, case.grains.count, case.scene.dimension)
        except results.DataFileError as exc:
            progress(f"{exc} Preparing the bed anew.")
    pos = make_bed(case, progress, stop)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        results.save_npz(path, results.BED_FORMAT, {"pos": pos},
                         {"recipe": json.dumps(_bed_recipe(case), sort_keys=True)})
        progress(f"bed cached in {path}")
    except OSError as exc:
        progress(f"could not cache the bed in {path} ({exc}); continuing")
    return pos


def _cached_bed(path: Path, count: int, dimension: int = 2) -> np.ndarray:
    """Grain centres (count, dimension) m of a cached bed; DataFileError if it is unreadable or
    does not hold ``count`` finite positions (beds cached before format 1, with no metadata,
    pass)."""
    fix = "It is only a cache of the prepared bed (hybrid prepare CASE writes it anew)."
    arrays, _meta = results.load_npz(path, results.BED_FORMAT, "cached bed", fix,
                                     require_meta=False)
    pos = arrays.get("pos")
    if pos is None or pos.shape != (count, dimension) or not np.all(np.isfinite(pos)):
        shape = None if pos is None else pos.shape
        raise results.DataFileError(f"{path} is not a readable cached bed: it should hold "
                                    f"'pos' of shape ({count}, {dimension}), finite, and holds "
                                    f"{shape}. {fix}")
    return np.asarray(pos, dtype=np.float64)


# -- the release scene -------------------------------------------------------
def base_grain_count(case) -> int:
    """Number of fixed base grains: base_width spanned by grains of base_grain_diameter (in
    3D that many per side of the square base, squared)."""
    s = case.scene
    per_side = int(np.ceil(s.base_width / s.base_grain_diameter)) + 1
    return per_side ** (s.dimension - 1)


def base_grains(case) -> Grains:
    """Fixed base grains, tops at y = 0 (the mirror plane), spanning base_width centred on the
    release axis: a row in 2D; in 3D a square patch, base_width a side, on a square lattice
    of pitch base_grain_diameter."""
    s = case.scene
    db = s.base_grain_diameter
    per_side = int(np.ceil(s.base_width / db)) + 1
    x = (np.arange(per_side) - 0.5 * (per_side - 1)) * db
    if s.dimension == 2:
        pos = np.column_stack([x, np.full(per_side, -0.5 * db)])
    else:
        gx, gz = np.meshgrid(x, x, indexing="ij")
        pos = np.column_stack([gx.ravel(), np.full(gx.size, -0.5 * db), gz.ravel()])
    return Grains.create(pos, 0.5 * db, case.grains.density, fixed=np.ones(len(pos)))


def release_walls(case, grains: Grains) -> Walls | None:
    """The walls of the release: with [scene] release = "sliding-panel" a panel under the
    released bed (its plane at y = release_height, the bed's bottom), covering it from the
    first grain's centre on (its edge a radius before the lowest x), withdrawn along +x at
    panel_speed (dem.walls.Walls.panel); None for an instant release."""
    s = case.scene
    if s.release == "instant":
        return None
    n = case.grains.count
    edge = float(np.min(grains.pos[:n, 0])) - 0.5 * case.grains.diameter
    return Walls.panel(s.release_height, edge, s.panel_speed, s.dimension)


def release(case, bed_pos: np.ndarray) -> Grains:
    """Bed grains at rest (container frame, so x = 0, and z = 0 in 3D, is the release axis),
    the lowest grain's bottom release_height above y = 0; then the base grains.

    Mobile grains come first (indices 0..count-1).  With a [source] the "bed" is the
    source's grains, parked (fixed) where they are until they enter (hybrid.core.discharge).
    """
    g = case.grains
    r = 0.5 * g.diameter
    pos = np.array(bed_pos, dtype=np.float64)
    if discharge.active(case):
        bed = Grains.create(pos, r, g.density, fixed=np.ones(len(pos)))
        return Grains.concatenate([bed, base_grains(case)])
    pos[:, 1] += case.scene.release_height + r - pos[:, 1].min()
    bed = Grains.create(pos, r, g.density)
    return Grains.concatenate([bed, base_grains(case)])
