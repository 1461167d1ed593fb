"""Grain <-> grid transfer for unresolved CFD-DEM, 2D and 3D: one smoothing kernel for all.

The kernel is Peskin's cosine (Peskin 2002, Acta Numerica 11, eq. 6.27 shape), separable
over the axes, of half-width b (m; the coupling takes b = 1.5 d, a support 3 d wide, the
width Sun & Xiao 2015 (J. Comput. Phys. 299) and Zhou et al. 2010 recommend for the
fraction field to be smooth):

    K(r) = (1 + cos(pi r / b)) / (2 b)   for |r| < b,   0 beyond;      K(x) = prod_a K(x_a)

Its weights are not point samples: each control volume (a cell for the fraction, a face's
volume for a velocity component) gets the *integral* of the kernel over it,

    w_k(x) = prod_a [C(B_{a,k+1} - x_a) - C(B_{a,k} - x_a)],   C the kernel's integral,

so the weights of one point sum to 1 whatever b / h is (the sum telescopes): a kernel
narrower than a cell falls back by itself onto the cell-based (nearest control volume)
weights and still conserves exactly.  At a wall the part of the kernel beyond it is mirrored
back into the domain (the image point 2 x_wall - x), so a grain near a wall keeps its full
sum and the field keeps the kernel's shape; the weights are then renormalised to sum to 1 to
the last bit.

Control volumes (uniform grid, spacing h, n cells along an axis):

* the fraction, and the velocity components a' != a along axis a: the cells [x_i, x_{i+1}];
* velocity component a along axis a: the n - 1 interior faces x_i (i = 1 .. n-1), each over
  [x_i - h/2, x_i + h/2], the first and last stretched to the wall (the wall faces carry zero
  velocity and get no weight: a spread force goes wholly to the fluid).

With those weights, for points x_p of volume V_p (m^3; in 2D an area, m^2 per unit depth)
and values F_p:

* fraction:    phi_c = sum_p w_c(x_p) V_p / V_cell,   so sum_c phi_c V_cell = sum_p V_p;
* spread:      f_f   = sum_p w_f(x_p) F_p / V_cell,   so sum_f f_f V_cell   = sum_p F_p;
* interpolate: u(x_p) = sum_f w_f(x_p) u_f, the transpose: sum_f V_cell f_f u_f = sum_p F_p u(x_p).

The grid is any object with ``lower``, ``upper``, ``shape`` (fluid_ref.navier_stokes'
UniformGrid); axis 0 = x, 1 = y, 2 = z.  The loops are numba.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _cdf(r, b):
    """Integral of the cosine kernel of half-width b from -inf to r (-)."""
    if r <= -b:
        return 0.0
    if r >= b:
        return 1.0
    return (r + b) / (2.0 * b) + math.sin(math.pi * r / b) / (2.0 * math.pi)


@njit(cache=True)
def _axis_stencils(x, bounds, b, width, start, weight):
    """1D weights of points x (N,) on the control volumes [bounds[k], bounds[k+1]]: the first
    CV index into ``start`` (N,), the weights of CVs start .. start+width-1 into weight (N, width)."""
    m = len(bounds) - 1
    lo, hi = bounds[0], bounds[m]
    for p in range(len(x)):
        xp = x[p]
        k0 = np.searchsorted(bounds, xp - b, side="right") - 1
        k0 = min(max(k0, 0), max(m - width, 0))
        start[p] = k0
        total = 0.0
        for j in range(width):
            k = k0 + j
            w = 0.0
            if k < m:
                a, c = bounds[k], bounds[k + 1]
                w = _cdf(c - xp, b) - _cdf(a - xp, b)
                xl = 2.0 * lo - xp                     # mirror images at the two walls
                w += _cdf(c - xl, b) - _cdf(a - xl, b)
                xr = 2.0 * hi - xp
                w += _cdf(c - xr, b) - _cdf(a - xr, b)
                # C is flat at the support's edges, where a difference can round to -1e-17
                w = max(w, 0.0)
            weight[p, j] = w
            total += w
        for j in range(width):
            weight[p, j] /= total


@njit(cache=True)
def _spread(start, weight, offset, shape, values, out):
    """out[flat] += prod weights * values[p] over each point's stencil (3 axes; a 2D grid has
    a singleton third axis with weight 1); offset: index shift per axis (1 for face-own axes)."""
    n1, n2 = shape[1], shape[2]
    w0, w1, w2 = weight[0].shape[1], weight[1].shape[1], weight[2].shape[1]
    for p in range(values.shape[0]):
        for i in range(w0):
            a = weight[0][p, i] * values[p]
            ii = start[0][p] + i + offset[0]
            for j in range(w1):
                bb = a * weight[1][p, j]
                jj = start[1][p] + j + offset[1]
                for k in range(w2):
                    out[(ii * n1 + jj) * n2 + start[2][p] + k + offset[2]] += bb * weight[2][p, k]


@njit(cache=True)
def _interpolate(start, weight, offset, shape, field, out):
    """out[p] = sum over the stencil of prod weights * field[flat] (the transpose of _spread)."""
    n1, n2 = shape[1], shape[2]
    w0, w1, w2 = weight[0].shape[1], weight[1].shape[1], weight[2].shape[1]
    for p in range(out.shape[0]):
        s = 0.0
        for i in range(w0):
            ii = start[0][p] + i + offset[0]
            for j in range(w1):
                jj = start[1][p] + j + offset[1]
                a = weight[0][p, i] * weight[1][p, j]
                for k in range(w2):
                    s += a * weight[2][p, k] * field[(ii * n1 + jj) * n2 + start[2][p] + k + offset[2]]
        out[p] = s


class Stencils:
    """The kernel weights of a set of points (N, dim), for the cells and each velocity
    component's faces; built once per fluid step and used by every transfer of that step."""

    def __init__(self, transfer: "ParticleGrid", points: np.ndarray):
        self.transfer = transfer
        self.count = len(points)
        self.cell = []          # per axis: (start, weight) on the cells
        self.face = []          # per axis: (start, weight) on that axis's interior faces
        for a in range(3):
            if a < transfer.dim:
                x = np.ascontiguousarray(points[:, a], dtype=np.float64)
                self.cell.append(transfer._axis(x, a, False))
                self.face.append(transfer._axis(x, a, True))
            else:               # the singleton third axis of a 2D grid
                one = (np.zeros(self.count, np.int64), np.ones((self.count, 1)))
                self.cell.append(one)
                self.face.append(one)

    def _of(self, component: int | None):
        """(starts, weights, offsets, padded shape) for the cells (None) or component a's faces."""
        t = self.transfer
        parts = [self.face[a] if a == component else self.cell[a] for a in range(3)]
        offset = np.array([1 if a == component else 0 for a in range(3)], np.int64)
        shape = list(t.shape) + [1] * (3 - t.dim)
        if component is not None:
            shape[component] += 1
        return (tuple(p[0] for p in parts), tuple(p[1] for p in parts), offset,
                np.array(shape, np.int64))


class ParticleGrid:
    """Kernel transfer between points and a uniform staggered grid (see the module text).

    grid: lower, upper, shape (m, m, cells); half_width: the kernel's b (m), > 0.
    """

    def __init__(self, grid, half_width: float):
        if not (np.isfinite(half_width) and half_width > 0):
            raise ValueError(f"kernel half-width must be a positive length (m), got {half_width!r}")
        self.lower = tuple(float(v) for v in grid.lower)
        self.upper = tuple(float(v) for v in grid.upper)
        self.shape = tuple(int(n) for n in grid.shape)
        self.dim = len(self.shape)
        if self.dim not in (2, 3) or min(self.shape) < 2:
            raise ValueError(f"grid must be 2D or 3D with at least 2 cells per axis, got {self.shape}")
        self.half_width = float(half_width)
        self.spacing = tuple((u - l) / n for l, u, n in zip(self.lower, self.upper, self.shape))
        self.cell_volume = float(np.prod(self.spacing))
        self._cell_bounds, self._face_bounds, self._width = [], [], []
        for lo, hi, n, h in zip(self.lower, self.upper, self.shape, self.spacing):
            nodes = lo + np.arange(n + 1) * h
            nodes[-1] = hi
            faces = np.concatenate([[lo], lo + (np.arange(1, n - 1) + 0.5) * h, [hi]])
            self._cell_bounds.append(nodes)
            self._face_bounds.append(faces)
            # CVs a support of 2b can touch (the stretched end CVs are longer, never shorter)
            self._width.append(min(int(math.floor(2.0 * self.half_width / h)) + 2, n))

    def _axis(self, x, axis: int, faces: bool):
        """(start (N,), weight (N, width)) of coordinates x along ``axis``: on its cells, or
        (faces) on its interior faces."""
        bounds = (self._face_bounds if faces else self._cell_bounds)[axis]
        width = min(self._width[axis], len(bounds) - 1)
        start = np.empty(len(x), np.int64)
        weight = np.empty((len(x), width))
        _axis_stencils(x, bounds, self.half_width, width, start, weight)
        return start, weight

    def stencils(self, points) -> Stencils:
        """The weights of points (N, dim) (m), which must lie inside the grid (ValueError)."""
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != self.dim:
            raise ValueError(f"points must have shape (N, {self.dim}), got {p.shape}")
        inside = np.all((p >= np.array(self.lower)) & (p <= np.array(self.upper)), axis=1)
        if not inside.all():
            k = int(np.flatnonzero(~inside)[0])
            raise ValueError(f"{int((~inside).sum())} point(s) outside the grid "
                             f"{self.lower} - {self.upper} m (first: index {k}, {tuple(p[k])})")
        return Stencils(self, p)

    def _accumulate(self, st: Stencils, component, values) -> np.ndarray:
        starts, weights, offset, shape = st._of(component)
        out = np.zeros(int(np.prod(shape)))
        _spread(starts, weights, offset, shape, np.ascontiguousarray(values, dtype=np.float64), out)
        full = self.shape if component is None else tuple(
            n + (a == component) for a, n in enumerate(self.shape))
        return out.reshape(full)

    def solid_fraction(self, st: Stencils, volumes) -> np.ndarray:
        """phi at the cell centres (grid.shape) (-) of points of volume ``volumes`` (N,)
        (m^3; in 2D m^2 per unit depth): sum(phi) * cell_volume == sum(volumes)."""
        return self._accumulate(st, None, volumes) / self.cell_volume

    def spread(self, st: Stencils, values) -> tuple[np.ndarray, ...]:
        """Face densities, one array per component (grid.face_shape(a)), of point values:
        (N, dim) a vector (component a to the a faces), (N,) a scalar put on every component
        (a resistance).  Per unit cell volume: sum(f_a) * cell_volume == sum(values[:, a])."""
        v = np.asarray(values, dtype=np.float64)
        if v.shape == (st.count,):
            v = np.repeat(v[:, None], self.dim, axis=1)
        if v.shape != (st.count, self.dim):
            raise ValueError(f"values must have shape ({st.count}, {self.dim}) or ({st.count},), "
                             f"got {v.shape}")
        return tuple(self._accumulate(st, a, v[:, a]) / self.cell_volume for a in range(self.dim))

    def interpolate_centres(self, st: Stencils, field) -> np.ndarray:
        """(N,): a cell-centred field (grid.shape) at the points, with the fraction's weights
        (the transpose of ``solid_fraction`` times the cell volume)."""
        starts, weights, offset, shape = st._of(None)
        f = np.ascontiguousarray(field, dtype=np.float64).ravel()
        if f.size != int(np.prod(shape)):
            raise ValueError(f"cell field has {f.size} values, the grid {self.shape} cells")
        out = np.empty(st.count)
        _interpolate(starts, weights, offset, shape, f, out)
        return out

    def interpolate(self, st: Stencils, fields) -> np.ndarray:
        """(N, dim): face fields (one per component, grid.face_shape(a)) at the points, the
        transpose of ``spread`` (times the cell volume)."""
        out = np.empty((st.count, self.dim))
        for a in range(self.dim):
            starts, weights, offset, shape = st._of(a)
            f = np.ascontiguousarray(fields[a], dtype=np.float64).ravel()
            if f.size != int(np.prod(shape)):
                raise ValueError(f"field of component {a} has {f.size} values, "
                                 f"the grid's faces {tuple(shape[:self.dim])}")
            col = np.empty(st.count)
            _interpolate(starts, weights, offset, shape, f, col)
            out[:, a] = col
        return out


def centred_gradient(face_gradient: np.ndarray, axis: int) -> np.ndarray:
    """A face field of component ``axis`` (grid.face_shape(axis)) averaged to the cell
    centres (grid.shape): the mean of each cell's two faces along ``axis``."""
    lo = [slice(None)] * face_gradient.ndim
    hi = [slice(None)] * face_gradient.ndim
    lo[axis], hi[axis] = slice(0, -1), slice(1, None)
    return 0.5 * (face_gradient[tuple(lo)] + face_gradient[tuple(hi)])
