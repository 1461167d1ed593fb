"""Up-front checks of a scene against the resolved reference fluid, before any run.

The reference fluid fills base_width x [reference] height above the base (hybrid.core.scene.
reference_solver): its top is the water surface, so a grain released above it would start in
air, and a grain that leaves the grid stops the run (hybrid.core.reference.FluidDomainError).
These checks refuse, with a CaseError naming the fields and the fix, a scene the reference
cannot hold (docs/release.md, "Bad input"):

* a grain above the water surface, or the bed within one cell of the surface or of the
  domain's sides (the coupling spreads a grain's force over the faces one cell around it,
  so a grain closer than a cell to a boundary puts force on the boundary's faces; the
  Navier-Stokes reference's kernel folds back at walls, so there the bed only has to be
  inside its box: base_width x height in 2D, tank_x x water_depth x tank_z in 3D);
* a cell smaller than MIN_CELL_DIAMETERS grain diameters: the reference is an *unresolved*
  coupling (a grain is a point force spread to the faces, its drag from a law on the slip),
  valid only where a cell is larger than the grain; and a cell wider than the cloud (the
  released bed's width), which would leave the cloud's own flow unresolved.

Model-only runs (no resolved fluid) do not call these: the force models' fluid is unbounded
above the base, with no surface, so a release above the paper's 0.145 m water depth is legal
there (docs/release.md says why).
"""
from __future__ import annotations

import numpy as np

from hybrid.core.reference import MIN_CELL_DIAMETERS, check_cell_size
from hybrid.errors import CaseError


def released_extent(case, bed_pos: np.ndarray) -> dict:
    """The released bed's extent (m): its grains' largest |x| (and |z| in 3D) plus a radius
    ("half_width"), its bottom and top above the base's top ("bottom", "top") and its width
    in x ("width"), as hybrid.core.scene.release places it."""
    pos = np.asarray(bed_pos, dtype=np.float64)
    r = 0.5 * case.grains.diameter
    bottom = case.scene.release_height
    height = float(np.ptp(pos[:, 1])) + 2.0 * r
    lateral = np.abs(pos[:, [0] + ([2] if pos.shape[1] == 3 else [])])
    return {"half_width": float(np.max(lateral)) + r, "bottom": bottom,
            "top": bottom + height, "height": height,
            "width": float(np.ptp(pos[:, 0])) + 2.0 * r}


def check_reference(case, bed_pos: np.ndarray, cell_size: float | None = None) -> None:
    """Refuse (CaseError) a scene the resolved reference cannot hold: see the module's
    docstring.  ``cell_size`` (m): a grid other than [reference] cell_size (a convergence
    run's)."""
    from hybrid.core.ns_reference import choose_physics, domain  # py-pde: slow to import
    ref, scene, d = case.reference, case.scene, case.grains.diameter
    h = ref.cell_size if cell_size is None else cell_size
    cell = "[reference] cell_size" if cell_size is None else "the reference's cell size"
    check_cell_size(case, h, cell)
    # the Stokes reference's bilinear transfer puts a grain within a cell of a boundary onto
    # the boundary's faces; the Navier-Stokes kernel folds back at walls (fluid_ref.
    # particle_grid), so there a grain only has to be inside the water
    navier_stokes = scene.dimension == 3 or choose_physics(case)[0] == "navier-stokes"
    margin = 0.0 if navier_stokes else h
    if navier_stokes:
        lower, upper, _ = domain(case, h)       # the Navier-Stokes fluid's box
        depth = upper[1]
        half = min(-lower[0], upper[0], *([-lower[2], upper[2]] if len(lower) == 3 else []))
    else:
        depth, half = ref.height, 0.5 * scene.base_width
    depth_name = "[reference] water_depth" if scene.dimension == 3 else "[reference] height"
    side_name = ("[reference] tank_x / tank_z" if scene.dimension == 3
                 else "[scene] base_width")
    ext = released_extent(case, bed_pos)
    if h > ext["width"] and ext["width"] >= MIN_CELL_DIAMETERS * d:
        raise CaseError(f"{cell} = {h:g} m is wider than the released cloud ({ext['width']:.4g} m "
                        f"across in x): the reference would not resolve the cloud's own flow. "
                        f"Set cell_size to at most {ext['width']:.3g} m (and at least "
                        f"{MIN_CELL_DIAMETERS * d:.3g} m, {MIN_CELL_DIAMETERS:g} grain diameters).")
    if ext["top"] + margin > depth:
        where = ("the grains start above the water surface" if ext["top"] > depth else
                 f"the released bed's top is within one cell ({cell} = {h:g} m) of the water "
                 f"surface, where the grains' forces would be spread onto the surface")
        raise CaseError(f"{where}: the released bed reaches {ext['top']:.4g} m above the base "
                        f"([scene] release_height = {scene.release_height:g} m plus the bed's "
                        f"{ext['height']:.4g} m), and the reference fluid is {depth_name} = "
                        f"{depth:g} m deep (the paper's tank held 0.145 m of water). Lower "
                        f"[scene] release_height to at most "
                        f"{max(depth - ext['height'] - h, 0.0):.3g} m, make the bed lower "
                        f"(fewer [grains] count, or a smaller [preparation] lattice_spacing), or "
                        f"raise {depth_name} to at least {ext['top'] + h:.3g} m.")
    if ext["half_width"] + margin > half:
        raise CaseError(f"the released bed reaches {ext['half_width']:.4g} m from the release axis, "
                        f"within one cell ({h:g} m) of the reference fluid's side walls at "
                        f"{half:g} m ({side_name}): the domain cuts the cloud. Raise "
                        f"{side_name} to at least {2 * (ext['half_width'] + h):.3g} m.")
