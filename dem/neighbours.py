"""Verlet pair list with a skin, built from a sort-based cell list (numba).

Cells have the size of the largest interaction distance (2 r_max + skin).
Grains are binned by cell key and sorted, so empty space costs nothing: a
grain that flies far from the rest does not blow up a grid.  Pairs of two
fixed grains are never listed.  The list is kept sorted by the key
i * N + j (i < j) so that tangential history can be carried over a rebuild
by binary search.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def bin_cells(pos, cell):
    """Sort points into square cells of side ``cell`` (m).

    Returns (cell_key, order, sorted_keys, ny): point i lies in cell
    cell_key[i]; the neighbouring cell offset by (dcx, dcy) has key
    cell_key[i] + dcx * ny + dcy; ``order`` lists the points by cell and
    ``sorted_keys`` = cell_key[order] for binary search.
    """
    n = pos.shape[0]
    x0 = pos[:, 0].min()
    y0 = pos[:, 1].min()
    ny = int((pos[:, 1].max() - y0) / cell) + 3
    cell_key = np.empty(n, np.int64)
    for i in range(n):
        cx = int((pos[i, 0] - x0) / cell) + 1
        cy = int((pos[i, 1] - y0) / cell) + 1
        cell_key[i] = cx * ny + cy
    order = np.argsort(cell_key)
    return cell_key, order, cell_key[order], ny


@njit(cache=True)
def build_pairs(pos, radius, fixed, skin):
    """All pairs (i < j, not both fixed) closer than r_i + r_j + skin.

    Returns (pair_i, pair_j, keys) with keys = i * N + j ascending.  The
    grains are visited in cell order with their data gathered into that
    order; each is tested only against those after it in its own stencil
    column (cells cy .. cy + 1 of column cx) and in the next column (cells
    cy - 1 .. cy + 1 of cx + 1), which hold consecutive keys and so are
    ranges of the sorted grains, found by pointers that only move forward.
    The output arrays grow before a grain's candidates, never inside their
    loop (a reallocation there keeps the loop from being optimised: 4x
    slower).  The pairs are then ordered by i (counting sort) and by j
    within each i (insertion, a few partners per grain).
    """
    n = radius.shape[0]
    cell_key, order, sorted_keys, ny = bin_cells(pos, 2.0 * radius.max() + skin)
    xs = np.empty(n)
    ys = np.empty(n)
    rs = np.empty(n)
    fs = np.empty(n, np.uint8)
    for s in range(n):
        xs[s] = pos[order[s], 0]
        ys[s] = pos[order[s], 1]
        rs[s] = radius[order[s]]
        fs[s] = fixed[order[s]]

    cap = 8 * n + 16
    pa = np.empty(cap, np.int64)
    pb = np.empty(cap, np.int64)
    m = 0
    own_end = 0         # end of the cells cy .. cy + 1 of column cx
    next_lo = 0         # start of the cells cy - 1 .. cy + 1 of column cx + 1
    next_end = 0        # and their end
    for si in range(n):
        k = sorted_keys[si]
        while own_end < n and sorted_keys[own_end] <= k + 1:
            own_end += 1
        while next_lo < n and sorted_keys[next_lo] < k + ny - 1:
            next_lo += 1
        next_end = max(next_end, next_lo)
        while next_end < n and sorted_keys[next_end] <= k + ny + 1:
            next_end += 1
        if m + (own_end - si - 1) + (next_end - next_lo) > cap:
            cap = 2 * cap + (own_end - si - 1) + (next_end - next_lo)
            pa2 = np.empty(cap, np.int64)
            pb2 = np.empty(cap, np.int64)
            pa2[:m] = pa[:m]
            pb2[:m] = pb[:m]
            pa, pb = pa2, pb2
        for part in range(2):
            lo, hi = (si + 1, own_end) if part == 0 else (next_lo, next_end)
            for s in range(lo, hi):
                dx = xs[si] - xs[s]
                dy = ys[si] - ys[s]
                cut = rs[si] + rs[s] + skin
                if dx * dx + dy * dy < cut * cut and (fs[si] == 0 or fs[s] == 0):
                    pa[m] = min(order[si], order[s])
                    pb[m] = max(order[si], order[s])
                    m += 1

    start = np.zeros(n + 1, np.int64)
    for k in range(m):
        start[pa[k] + 1] += 1
    for i in range(n):
        start[i + 1] += start[i]
    pair_i = np.empty(m, np.int64)
    pair_j = np.empty(m, np.int64)
    fill = start[:n].copy()
    for k in range(m):
        i = pa[k]
        s = fill[i]
        while s > start[i] and pair_j[s - 1] > pb[k]:
            pair_j[s] = pair_j[s - 1]
            s -= 1
        pair_j[s] = pb[k]
        pair_i[fill[i]] = i
        fill[i] += 1
    return pair_i, pair_j, pair_i * n + pair_j


@njit(cache=True)
def carry_history(old_keys, old_hist, new_keys, width):
    """Contact history of the new pair list, ``width`` entries per pair in a flat array
    (dem.contacts): kept where the pair existed before, else 0.

    Both key lists are ascending, so one merge pass finds the common pairs.
    """
    new_hist = np.zeros(width * new_keys.shape[0])
    s = 0
    for k in range(new_keys.shape[0]):
        while s < old_keys.shape[0] and old_keys[s] < new_keys[k]:
            s += 1
        if s < old_keys.shape[0] and old_keys[s] == new_keys[k]:
            for c in range(width):
                new_hist[width * k + c] = old_hist[width * s + c]
    return new_hist
