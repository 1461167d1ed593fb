"""Local solid fraction, paper eq. 3: an area fraction over a 10d x 10d window.

phi_i = sum_j (pi d_j^2 / 4) / (10 d_i)^2 over the mobile grains j whose
centres lie in the square window of side 10 d_i centred on grain i (itself
included; |dx| < 5 d_i and |dy| < 5 d_i, strict).  Fixed base grains are not
counted: the paper's phi describes the sediment, and the base is a boundary.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from dem.neighbours import bin_cells

#: Side of the eq. 3 window in grain diameters.
WINDOW_DIAMETERS = 10.0
#: Columns of cells a window reaches (its own and one each side): the cells are as wide as
#: the half-window of the largest grain, so any window lies in the 3 x 3 cells around its centre.
STENCIL_COLUMNS = 3


@njit(cache=True)
def local_solid_fraction(pos, diameter, counted, window=WINDOW_DIAMETERS):
    """phi (N,), dimensionless, of grains at pos (N, 2) in m with diameter (N,) in m.

    Only grains with counted[j] != 0 fill windows; ``window`` is the window's side in
    diameters of the receiving grain.  The grains are binned into cells of side
    window * max(d) / 2 (m) and visited in cell order.  A window's 3 x 3 block of cells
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
    cell_key, order, sorted_keys, ny = bin_cells(pos, 0.5 * window * diameter.max())
    xs = np.empty(n)
    ys = np.empty(n)
    area_of = np.empty(n)
    for s in range(n):
        j = order[s]
        xs[s] = pos[j, 0]
        ys[s] = pos[j, 1]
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
        phi[i] = area / (window * diameter[i]) ** 2
    return phi
