"""Verlet pair list with a skin, built from a sort-based cell list (numba).

Cells (squares in 2D, cubes in 3D) have the size of the largest interaction distance of
the grains in reach (r_mobile + max(r_mobile, r_fixed) + skin: two fixed grains are never a
pair).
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
def cell_grid(pos, cell):
    """Sort points (N, D), D = 2 or 3, into square (cubic) cells of side ``cell`` (m).

    Returns (cell_key, order, sorted_keys, stride): point i lies in cell cell_key[i]; the
    cell offset by (dc_0, .., dc_{D-1}) has key cell_key[i] + sum_k dc_k stride[k] (stride
    (n_y, 1) in 2D, (n_y n_z, n_z, 1) in 3D: cells of one column of the last axis have
    consecutive keys); ``order`` lists the points by cell and ``sorted_keys`` =
    cell_key[order] for binary search.  Every cell index has a margin of one empty cell on
    either side, so the neighbours of an occupied cell never wrap.
    """
    n = pos.shape[0]
    dim = pos.shape[1]
    lo = np.empty(dim)
    stride = np.ones(dim, np.int64)
    for k in range(dim):
        lo[k] = pos[:, k].min()
    for k in range(dim - 1, 0, -1):
        stride[k - 1] = stride[k] * (int((pos[:, k].max() - lo[k]) / cell) + 3)
    cell_key = np.zeros(n, np.int64)
    for i in range(n):
        for k in range(dim):
            cell_key[i] += (int((pos[i, k] - lo[k]) / cell) + 1) * stride[k]
    order = np.argsort(cell_key)
    return cell_key, order, cell_key[order], stride


@njit(cache=True)
def bin_cells(pos, cell):
    """Sort points (N, 2) into square cells of side ``cell`` (m) (:func:`cell_grid` in 2D).

    Returns (cell_key, order, sorted_keys, ny): the neighbouring cell offset by (dcx, dcy)
    has key cell_key[i] + dcx * ny + dcy.
    """
    cell_key, order, sorted_keys, stride = cell_grid(pos, cell)
    return cell_key, order, sorted_keys, stride[0]


@njit(cache=True)
def half_stencil(stride):
    """The half stencil of a cell as ranges of keys, (R, 2) offsets (first, last) from its key:
    the cell itself and the next of its column first (the grains after a grain's own), then
    the rest of the cells that follow it in key order among its 3^D - 1 neighbours, each run of
    consecutive keys (three cells of a column) one range: 1 + 1 ranges in 2D (4 of the 8
    neighbours), 1 + 1 + 3 in 3D (13 of the 26)."""
    if stride.shape[0] == 2:
        out = np.empty((2, 2), np.int64)
        out[1, 0] = stride[0] - 1
    else:
        out = np.empty((5, 2), np.int64)
        out[1, 0] = stride[1] - 1
        for r in range(3):
            out[2 + r, 0] = stride[0] + (r - 1) * stride[1] - 1
    out[0, 0] = 0
    for r in range(out.shape[0]):
        out[r, 1] = out[r, 0] + 2
    out[0, 1] = 1
    return out


@njit(cache=True)
def _within_reach(pos, fixed, cell):
    """Indices of the grains a pair can involve: every mobile grain, and the fixed grains
    inside the mobile grains' bounding box widened by ``cell`` (m, the largest interaction
    distance).  A fixed grain outside it is farther than that from every mobile grain, and
    pairs of two fixed grains are never listed, so leaving it out changes no pair; a wide
    base patch (63 001 fixed grains in cases/experiment3d.toml) then costs nothing where no
    grain has reached it."""
    n, dim = pos.shape
    lo = np.full(dim, np.inf)
    hi = np.full(dim, -np.inf)
    for i in range(n):
        if fixed[i] == 0:
            for c in range(dim):
                lo[c] = min(lo[c], pos[i, c])
                hi[c] = max(hi[c], pos[i, c])
    out = np.empty(n, np.int64)
    m = 0
    for i in range(n):
        keep = fixed[i] == 0
        if not keep:
            keep = True
            for c in range(dim):
                if pos[i, c] < lo[c] - cell or pos[i, c] > hi[c] + cell:
                    keep = False
        if keep:
            out[m] = i
            m += 1
    return out[:m]


@njit(cache=True)
def build_pairs(pos, radius, fixed, skin):
    """All pairs (i < j, not both fixed) closer than r_i + r_j + skin, positions (N, D).

    Returns (pair_i, pair_j, keys) with keys = i * N + j ascending.  The
    grains are visited in cell order with their data gathered into that
    order; each is tested only against those after it in its own cell and the
    next of its column, and against the cells of the half stencil
    (:func:`half_stencil`) that follow it, which hold consecutive keys and so are
    ranges of the sorted grains, found by pointers that only move forward.
    The output arrays grow before a grain's candidates, never inside their
    loop (a reallocation there keeps the loop from being optimised: 4x
    slower).  The pairs are then ordered by i (counting sort) and by j
    within each i (insertion, a few partners per grain).
    """
    n_all = radius.shape[0]
    dim = pos.shape[1]
    # the cells are as large as the largest pair reach of the grains taken: two fixed grains
    # are never a pair, so r_mobile + r_fixed + skin (the 2 mm base under 1 mm grains: 1.8 mm
    # cells, not 2.3 mm, half the candidates in 3D) and, while no fixed grain is in reach,
    # 2 r_mobile + skin (1.3 mm in free fall: a sixth of them)
    r_mobile = 0.0
    for i in range(n_all):
        if fixed[i] == 0:
            r_mobile = max(r_mobile, radius[i])
    taking = _within_reach(pos, fixed, r_mobile + radius.max() + skin)
    n = taking.shape[0]
    if n == 0:                             # no mobile grain: no pair
        empty = np.empty(0, np.int64)
        return empty, empty.copy(), empty.copy()
    r_fixed = 0.0
    for s in range(n):
        if fixed[taking[s]] != 0:
            r_fixed = max(r_fixed, radius[taking[s]])
    cell = r_mobile + max(r_mobile, r_fixed) + skin
    cell_key, order, sorted_keys, stride = cell_grid(pos[taking], cell)
    stencil = half_stencil(stride)
    ranges = stencil.shape[0]
    xs = np.empty((n, dim))
    rs = np.empty(n)
    fs = np.empty(n, np.uint8)
    for s in range(n):
        order[s] = taking[order[s]]        # the grain's own index from here on
        for c in range(dim):
            xs[s, c] = pos[order[s], c]
        rs[s] = radius[order[s]]
        fs[s] = fixed[order[s]]

    cap = 8 * n + 16 if dim == 2 else 16 * n + 16
    pa = np.empty(cap, np.int64)
    pb = np.empty(cap, np.int64)
    m = 0
    first = np.zeros(ranges, np.int64)     # start of each range of the stencil
    end = np.zeros(ranges, np.int64)       # and its end
    for si in range(n):
        k = sorted_keys[si]
        count = 0
        for r in range(ranges):
            if r == 0:
                first[0] = si + 1          # own cell: only the grains after this one
            while first[r] < n and sorted_keys[first[r]] < k + stencil[r, 0]:
                first[r] += 1
            end[r] = max(end[r], first[r])
            while end[r] < n and sorted_keys[end[r]] <= k + stencil[r, 1]:
                end[r] += 1
            count += end[r] - first[r]
        if m + count > cap:
            cap = 2 * cap + count
            pa2 = np.empty(cap, np.int64)
            pb2 = np.empty(cap, np.int64)
            pa2[:m] = pa[:m]
            pb2[:m] = pb[:m]
            pa, pb = pa2, pb2
        for r in range(ranges):
            for s in range(first[r], end[r]):
                d2 = 0.0
                for c in range(dim):
                    d = xs[si, c] - xs[s, c]
                    d2 += d * d
                cut = rs[si] + rs[s] + skin
                if d2 < cut * cut and (fs[si] == 0 or fs[s] == 0):
                    pa[m] = min(order[si], order[s])
                    pb[m] = max(order[si], order[s])
                    m += 1

    n = n_all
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


@njit(cache=True)
def _quantiles(pos, fixed, sides, bins=1024):
    """The x (m) that cut the mobile grains into ``sides`` runs of about equal counts: edges of
    a histogram of ``bins`` bins over their x range, O(N) (a sort cost 2 ms for 10^5 grains,
    more than the split saves in ten steps)."""
    lo = np.inf
    hi = -np.inf
    for i in range(pos.shape[0]):
        if fixed[i] == 0:
            lo = min(lo, pos[i, 0])
            hi = max(hi, pos[i, 0])
    cuts = np.full(max(sides - 1, 0), np.inf)
    if not hi > lo:
        return cuts
    width = (hi - lo) / bins
    counts = np.zeros(bins + 1, np.int64)
    total = 0
    for i in range(pos.shape[0]):
        if fixed[i] == 0:
            counts[min(int((pos[i, 0] - lo) / width), bins)] += 1
            total += 1
    seen = 0
    c = 1
    for b in range(bins + 1):
        seen += counts[b]
        while c < sides and seen * sides >= c * total:
            cuts[c - 1] = lo + (b + 1) * width
            c += 1
    return cuts


@njit(cache=True)
def split_pairs(pair_i, pair_j, pos, fixed, sides):
    """The pair list cut into ``sides`` sides by planes of constant x, for a pair loop on that
    many threads (dem.contacts add_contact_forces_split): each grain belongs to the side whose
    x range holds it in ``pos`` (m; the positions at the list's build, so the cut is a function
    of the saved state), the ranges holding about equal numbers of mobile grains (``_quantiles``).  Returns (order, bounds): pair indices, ascending within each group,
    first those of side 0 (both grains in it), then side 1, ..., then those across two sides,
    which bounds[sides] starts; bounds[c] starts side c."""
    m = pair_i.shape[0]
    n = pos.shape[0]
    cuts = _quantiles(pos, fixed, sides)
    side = np.zeros(n, np.int64)
    for i in range(n):
        for c in range(sides - 1):
            if pos[i, 0] >= cuts[c]:
                side[i] = c + 1
    group = np.empty(m, np.int64)
    count = np.zeros(sides + 2, np.int64)
    for k in range(m):
        a = side[pair_i[k]]
        group[k] = a if a == side[pair_j[k]] else sides
        count[group[k] + 1] += 1
    for g in range(sides + 1):
        count[g + 1] += count[g]
    bounds = count[:sides + 1].copy()
    order = np.empty(m, np.int64)
    for k in range(m):
        order[count[group[k]]] = k
        count[group[k]] += 1
    return order, bounds
