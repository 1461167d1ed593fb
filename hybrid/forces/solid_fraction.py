"""Local solid fraction, paper eq. 3: an area fraction over a 10d x 10d window.

phi_i = sum_j (pi d_j^2 / 4) / (10 d_i)^2 over the mobile grains j whose
centres lie in the square window of side 10 d_i centred on grain i (itself
included; |dx| < 5 d_i and |dy| < 5 d_i, strict).  Fixed base grains are not
counted: the paper's phi describes the sediment, and the base is a boundary.

Two definitions the paper leaves open are options (:class:`SolidFraction`, the case's
[force_model] solid_fraction_self and solid_fraction_window; docs/decisions.md):

* self: "include" (eq. 3 as written: a lone grain has phi = pi/400) or "exclude" (j != i:
  a lone grain has phi = 0, the voidage of a single particle is one);
* window: "box" (eq. 3: a grain counts wholly or not at all, by its centre) or "smooth"
  (each grain counts the area of its disc inside the window, so phi does not jump when a
  row of centres crosses a window edge; on a hex packing it gives the true 0.907 where the
  box gives 0.849).

phi is an **area** fraction of the plane of the grains' centres, and it is what the drag's
voidage eps = 1 - phi and the added mass read.  A monolayer of spheres of diameter d in a
slab of depth d holds the volume pi d^3/6 per sphere where its disc has the area
pi d^2/4: its volume fraction is phi_3D = (2/3) phi.  The tool keeps the area fraction (no
option): eq. 3 is written with it, and the 2D scene stands for a plane section through a
3D cloud, whose area fraction equals its volume fraction (Delesse's principle), the
fraction Di Felice's voidage means (docs/decisions.md).

In 3D ([scene] dimension = 3, positions (N, 3)) eq. 3's window is the cube of side 10 d_i
about the grain and phi the **volume** fraction: phi_i = sum_j (pi d_j^3/6) / (10 d_i)^3 over
the grains whose centres are strictly inside ("box"), or each grain's volume times the
fraction of its sphere inside the cube ("smooth", sphere_fraction_in_window: a cap across one
face, slices integrated across an edge or a corner); the self term means the same.  A lone
grain has phi = pi/6000 with itself; simple cubic packing gives pi/6 in the smooth window.
local_solid_fraction picks the kernel by pos.shape[1]; both are O(N) with a cell list
(docs/forces3d.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from dem.neighbours import bin_cells
from dem.registry import check_choice

#: Side of the eq. 3 window in grain diameters.
WINDOW_DIAMETERS = 10.0
#: Columns of cells a window reaches (its own and one each side): the cells are as wide as
#: the half-window of the largest grain, so any window lies in the 3 x 3 cells around its centre.
STENCIL_COLUMNS = 3
#: whether a grain counts in its own window: eq. 3 as written ("include"), or not
SELF_TERMS = ("include", "exclude")
#: how a grain fills a window: by its centre, strict edges ("box", eq. 3), or by the area of
#: its disc inside ("smooth")
WINDOWS = ("box", "smooth")


@njit(cache=True, inline="always")
def _quadrant_area(x, y, r):
    """Signed area (m^2) of the disc of radius r (m) centred at 0 inside the rectangle between
    0 and (x, y): odd in x and in y, so that sums of four corners give any rectangle."""
    ax = min(abs(x), r)
    ay = min(abs(y), r)
    xc = min(ax, math.sqrt(max(r * r - ay * ay, 0.0)))     # where Y = ay leaves the disc
    # xc ay (the part under Y = ay) + the circle's integral from xc to ax
    area = xc * ay + 0.5 * (ax * math.sqrt(r * r - ax * ax) + r * r * math.asin(ax / r)
                            - xc * math.sqrt(r * r - xc * xc) - r * r * math.asin(xc / r))
    return math.copysign(1.0, x) * math.copysign(1.0, y) * area


@njit(cache=True, inline="always")
def _segment_fraction(t, r):
    """Fraction (-) of a disc of radius r (m) on the inner side of a line its centre is t (m)
    inside of (|t| < r)."""
    return (r * r * math.acos(-t / r) + t * math.sqrt(r * r - t * t)) / (math.pi * r * r)


@njit(cache=True, inline="always")
def disc_fraction_in_window(dx, dy, h, r):
    """Fraction (-) of a disc of radius r (m) whose centre is (dx, dy) (m) from the centre of
    the square window of half-side h (m) that lies inside the window.  A disc across one
    edge only (clear of the corners) is a circular segment; across two, the four corners."""
    tx = h - abs(dx)            # the centre's distance inside the nearer x edge (m)
    ty = h - abs(dy)
    if ty >= r and abs(tx) < r:
        return _segment_fraction(tx, r)
    if tx >= r and abs(ty) < r:
        return _segment_fraction(ty, r)
    x0 = -h - dx
    x1 = h - dx
    y0 = -h - dy
    y1 = h - dy
    area = (_quadrant_area(x1, y1, r) - _quadrant_area(x0, y1, r)
            - _quadrant_area(x1, y0, r) + _quadrant_area(x0, y0, r))
    return area / (math.pi * r * r)


#: Gauss-Legendre nodes and weights on (0, 1) for the slices of a sphere across a cube's edge
#: or corner (sphere_fraction_in_window): each smooth piece between the kinks of the slice's
#: area gets this many (measured: within 3e-6 of the fraction with 64 nodes over 2000 random
#: spheres across edges and corners; 6 nodes: 2.5e-5; one sphere is 5e-4 of the cube's phi)
_LEGENDRE = np.polynomial.legendre.leggauss(8)
SLICE_NODES = 0.5 * (_LEGENDRE[0] + 1.0)
SLICE_WEIGHTS = 0.5 * _LEGENDRE[1]


@njit(cache=True, inline="always")
def _cap_fraction(t, r):
    """Fraction (-) of a sphere of radius r (m) on the inner side of a plane its centre is t (m)
    inside of (|t| < r): one less the cap of height r - t, pi (r - t)^2 (2r + t)/3."""
    return 1.0 - (r - t) ** 2 * (2.0 * r + t) / (4.0 * r ** 3)


@njit(cache=True)
def sphere_fraction_in_window(dx, dy, dz, h, r, nodes, weights):
    """Fraction (-) of a sphere of radius r (m) whose centre is (dx, dy, dz) (m) from the centre
    of the cube of half-side h (m) that lies inside the cube.  A sphere across one face only is
    a cap (_cap_fraction); across two or three, the sum of its slices normal to the axis whose
    face is farthest: disc_fraction_in_window of each slice times its area, integrated by
    Gauss-Legendre (``nodes``, ``weights`` on (0, 1)) on each piece between the heights where a
    slice's disc meets an edge line or a corner of the others (the kinks of its area), with a
    smoothstep map that removes the (kink - z)^(3/2) behaviour at the pieces' ends."""
    t0 = h - abs(dx)
    t1 = h - abs(dy)
    t2 = h - abs(dz)
    if min(t0, min(t1, t2)) <= -r:
        return 0.0
    crossing = (abs(t0) < r) + (abs(t1) < r) + (abs(t2) < r)
    if crossing == 0:
        return 1.0
    if crossing == 1:
        return _cap_fraction(min(t0, min(t1, t2)), r)
    # slices normal to the axis of the largest t (the farthest face): the others are (a, b)
    if t0 >= t1 and t0 >= t2:
        a, b, c = dy, dz, dx
        ta, tb = t1, t2
    elif t1 >= t2:
        a, b, c = dx, dz, dy
        ta, tb = t0, t2
    else:
        a, b, c = dx, dy, dz
        ta, tb = t0, t1
    lo = max(-r, -h - c)
    hi = min(r, h - c)
    # kinks: slice radii equal to |ta|, |tb| and the corner distance, at heights +-sqrt(r^2 - rho^2)
    cuts = np.empty(8)
    cuts[0] = lo
    m = 1
    for rho in (abs(ta), abs(tb), math.sqrt(ta * ta + tb * tb)):
        if rho < r:
            z = math.sqrt(r * r - rho * rho)
            for zc in (-z, z):
                if lo < zc < hi:
                    cuts[m] = zc
                    m += 1
    cuts[m] = hi
    m += 1
    cuts[:m].sort()
    volume = 0.0
    for k in range(m - 1):
        za = cuts[k]
        length = cuts[k + 1] - za
        for g in range(nodes.shape[0]):
            s = nodes[g]
            z = za + length * s * s * (3.0 - 2.0 * s)
            rho2 = r * r - z * z
            if rho2 > 0.0:
                area = math.pi * rho2 * disc_fraction_in_window(a, b, h, math.sqrt(rho2))
                volume += weights[g] * length * 6.0 * s * (1.0 - s) * area
    return volume / (4.0 / 3.0 * math.pi * r ** 3)


def local_solid_fraction(pos, diameter, counted, window=WINDOW_DIAMETERS, include_self=True,
                         smooth=False):
    """phi (N,), dimensionless, of grains at pos (N, D) in m, D = 2 (area fraction in a
    square window, _plane_solid_fraction) or 3 (volume fraction in a cube,
    _space_solid_fraction), with diameter (N,) in m; the options as there."""
    kernel = _plane_solid_fraction if pos.shape[1] == 2 else _space_solid_fraction
    return kernel(pos, diameter, counted, window, include_self, smooth)


@njit(cache=True)
def _plane_solid_fraction(pos, diameter, counted, window, include_self, smooth):
    """phi (N,), dimensionless, of grains at pos (N, 2) in m with diameter (N,) in m.

    Only grains with counted[j] != 0 fill windows; ``window`` is the window's side in
    diameters of the receiving grain.  include_self: grain i counts in its own window (eq. 3);
    smooth: a grain counts the fraction of its disc inside the window
    (disc_fraction_in_window) instead of 1 or 0 by its centre.  The grains are binned into
    cells of side window * max(d) / 2 (m; (window + 1) max(d) / 2 with ``smooth``, so that
    the discs reaching into a window are in the stencil) and visited in cell order.  A window's 3 x 3 block of cells
    is three columns of 3 cells with consecutive keys, so each column is one range of
    the cell-sorted grains, found by pointers that only move forward (no binary search
    per cell).  The candidates are gathered into that order first, with their area
    pi d^2 / 4 (m^2), zero for uncounted grains, so the inner loop reads contiguous
    arrays and has no branch: it adds area * inside (1.0 or 0.0; adding 0.0 leaves a
    sum unchanged), 2x faster than an ``if`` that the near-even in/out split mispredicts.
    Each window's areas are summed in the order of the former cell-by-cell search (cell
    order: ascending within a column, columns left to right), so phi is bit-identical.
    """
    n = pos.shape[0]
    reach = window + 1.0 if smooth else window
    cell_key, order, sorted_keys, ny = bin_cells(pos, 0.5 * reach * diameter.max())
    xs = np.empty(n)
    ys = np.empty(n)
    rs = np.empty(n)
    area_of = np.empty(n)
    for s in range(n):
        j = order[s]
        xs[s] = pos[j, 0]
        ys[s] = pos[j, 1]
        rs[s] = 0.5 * diameter[j]
        area_of[s] = 0.25 * np.pi * diameter[j] ** 2 if counted[j] != 0 else 0.0

    lo = np.zeros(STENCIL_COLUMNS, np.int64)   # first grain of column c's 3 cells
    hi = np.zeros(STENCIL_COLUMNS, np.int64)   # one past its last
    phi = np.empty(n)
    for si in range(n):
        i = order[si]
        h = 0.5 * window * diameter[i]
        x = xs[si]
        y = ys[si]
        area = 0.0
        for c in range(STENCIL_COLUMNS):
            middle = sorted_keys[si] + (c - STENCIL_COLUMNS // 2) * ny
            while lo[c] < n and sorted_keys[lo[c]] < middle - 1:
                lo[c] += 1
            hi[c] = max(hi[c], lo[c])
            while hi[c] < n and sorted_keys[hi[c]] <= middle + 1:
                hi[c] += 1
            for s in range(lo[c], hi[c]):
                inside = (abs(xs[s] - x) < h) & (abs(ys[s] - y) < h)
                area += area_of[s] * inside
            if smooth:
                # a disc across an edge counts its fraction inside instead of 1 or 0
                for s in range(lo[c], hi[c]):
                    dx = xs[s] - x
                    dy = ys[s] - y
                    if (abs(h - abs(dx)) < rs[s]) | (abs(h - abs(dy)) < rs[s]):
                        inside = (abs(dx) < h) & (abs(dy) < h)
                        area += area_of[s] * (disc_fraction_in_window(dx, dy, h, rs[s]) - inside)
        if not include_self:
            # its own term: the whole disc, in the box and in the smooth window (h > r)
            area = max(area - area_of[si], 0.0)
        phi[i] = area / (window * diameter[i]) ** 2
    return phi


@njit(cache=True)
def _bin_space_cells(pos, cell):
    """Sort points (N, 3) into cubic cells of side ``cell`` (m), as dem.neighbours.bin_cells
    does in the plane: returns (order, sorted_keys, ny, nz); the cell offset by
    (dcx, dcy, dcz) has the key + (dcx ny + dcy) nz + dcz."""
    n = pos.shape[0]
    x0 = pos[:, 0].min()
    y0 = pos[:, 1].min()
    z0 = pos[:, 2].min()
    ny = int((pos[:, 1].max() - y0) / cell) + 3
    nz = int((pos[:, 2].max() - z0) / cell) + 3
    key = np.empty(n, np.int64)
    for i in range(n):
        cx = int((pos[i, 0] - x0) / cell) + 1
        cy = int((pos[i, 1] - y0) / cell) + 1
        cz = int((pos[i, 2] - z0) / cell) + 1
        key[i] = (cx * ny + cy) * nz + cz
    order = np.argsort(key)
    return order, key[order], ny, nz


#: blocks of cell-sorted grains the 3D solid fraction splits its grains into, for numba's
#: threads (each block finds its cell ranges by binary search, then walks them forward)
SPACE_BLOCKS = 64


@njit(parallel=True, cache=True)
def _space_solid_fraction(pos, diameter, counted, window, include_self, smooth):
    """phi (N,), dimensionless: eq. 3 in 3D, the volume fraction of the cube of side
    window x d_i about grain i, of grains at pos (N, 3) in m with diameter (N,) in m.

    As _plane_solid_fraction with one more axis: a grain j counts its volume pi d_j^3/6
    (zero if not counted[j]) when its centre is strictly inside the cube (box), or that
    volume times the fraction of its sphere inside (smooth: sphere_fraction_in_window); the
    grains are binned into cubic cells of side window * max(d) / 2 ((window + 1) max(d) / 2
    with ``smooth``), so a window lies in the 3 x 3 x 3 cells about its centre's: 9 columns
    of 3 cells with consecutive keys, each a range of the cell-sorted grains found by
    pointers that only move forward.  O(N) for a bounded density.  The cell-sorted grains
    are split into SPACE_BLOCKS blocks run in parallel; each block starts its pointers where
    the walk from the first grain would have them (binary search), so every grain sums the
    same terms in the same order as one walk over all of them.
    """
    n = pos.shape[0]
    reach = window + 1.0 if smooth else window
    order, sorted_keys, ny, nz = _bin_space_cells(pos, 0.5 * reach * diameter.max())
    xs = np.empty(n)
    ys = np.empty(n)
    zs = np.empty(n)
    rs = np.empty(n)
    volume_of = np.empty(n)
    for s in range(n):
        j = order[s]
        xs[s] = pos[j, 0]
        ys[s] = pos[j, 1]
        zs[s] = pos[j, 2]
        rs[s] = 0.5 * diameter[j]
        volume_of[s] = np.pi / 6.0 * diameter[j] ** 3 if counted[j] != 0 else 0.0
    columns = STENCIL_COLUMNS * STENCIL_COLUMNS
    phi = np.empty(n)
    blocks = min(n, SPACE_BLOCKS)
    for b in prange(blocks):
        _space_block(b * n // blocks, (b + 1) * n // blocks, order, sorted_keys, ny, nz, xs,
                     ys, zs, rs, volume_of, diameter, window, include_self, smooth, columns,
                     phi)
    return phi


@njit(cache=True)
def _space_block(first, last, order, sorted_keys, ny, nz, xs, ys, zs, rs, volume_of, diameter,
                 window, include_self, smooth, columns, phi):
    """phi of the cell-sorted grains first..last-1 (_space_solid_fraction)."""
    n = xs.shape[0]
    lo = np.zeros(columns, np.int64)
    hi = np.zeros(columns, np.int64)
    for c in range(columns):
        cx = c // STENCIL_COLUMNS - STENCIL_COLUMNS // 2
        cy = c % STENCIL_COLUMNS - STENCIL_COLUMNS // 2
        lo[c] = np.searchsorted(sorted_keys, sorted_keys[first] + (cx * ny + cy) * nz - 1)
        hi[c] = lo[c]
    for si in range(first, last):
        i = order[si]
        h = 0.5 * window * diameter[i]
        x = xs[si]
        y = ys[si]
        z = zs[si]
        volume = 0.0
        for c in range(columns):
            cx = c // STENCIL_COLUMNS - STENCIL_COLUMNS // 2
            cy = c % STENCIL_COLUMNS - STENCIL_COLUMNS // 2
            middle = sorted_keys[si] + (cx * ny + cy) * nz
            while lo[c] < n and sorted_keys[lo[c]] < middle - 1:
                lo[c] += 1
            hi[c] = max(hi[c], lo[c])
            while hi[c] < n and sorted_keys[hi[c]] <= middle + 1:
                hi[c] += 1
            for s in range(lo[c], hi[c]):
                inside = (abs(xs[s] - x) < h) & (abs(ys[s] - y) < h) & (abs(zs[s] - z) < h)
                volume += volume_of[s] * inside
            if smooth:
                for s in range(lo[c], hi[c]):
                    dx = xs[s] - x
                    dy = ys[s] - y
                    dz = zs[s] - z
                    r = rs[s]
                    if (abs(h - abs(dx)) < r) | (abs(h - abs(dy)) < r) | (abs(h - abs(dz)) < r):
                        inside = (abs(dx) < h) & (abs(dy) < h) & (abs(dz) < h)
                        volume += volume_of[s] * (sphere_fraction_in_window(
                            dx, dy, dz, h, r, SLICE_NODES, SLICE_WEIGHTS) - inside)
        if not include_self:
            volume = max(volume - volume_of[si], 0.0)
        phi[i] = volume / (window * diameter[i]) ** 3


@dataclass(frozen=True)
class SolidFraction:
    """Eq. 3 with the definitions the paper leaves open: self_term (SELF_TERMS) and window
    (WINDOWS), see the module docstring; the defaults are eq. 3 as written."""
    self_term: str = "include"
    window: str = "box"

    def __post_init__(self):
        check_choice("solid fraction: self_term", self.self_term, SELF_TERMS)
        check_choice("solid fraction: window", self.window, WINDOWS)

    @classmethod
    def from_case(cls, force_model):
        """The rule of a case's [force_model] section (solid_fraction_self, _window)."""
        return cls(force_model.solid_fraction_self, force_model.solid_fraction_window)

    def of(self, pos, diameter, counted) -> np.ndarray:
        """phi (N,) of grains at pos (N, D) m with diameter (N,) m (see local_solid_fraction)."""
        return local_solid_fraction(pos, diameter, counted, WINDOW_DIAMETERS,
                                    self.self_term == "include", self.window == "smooth")
