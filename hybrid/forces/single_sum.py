"""The Stokeslet/RPY sum of eq. 13 over all pairs in single precision: ~3x the double sum's speed.

The double-precision direct sum (disturbance.stokeslet_sum) is bound by its square root and
division per pair term (~5 cycles a term on the 2-core machine, ~4.8e8 terms per CPU second).
In single precision LLVM evaluates 1/sqrt by the CPU's reciprocal square-root estimate and
one Newton step, eight terms at a time: ~1.4e9 terms per CPU second (docs/scale.md,
"Single-precision sum").  Coordinates (relative to the receivers' centroid, so that float32
resolves a neighbour's separation to ~1e-8 of the cloud's size), kernel and strengths (each
vector scaled by its largest component, so that none falls out of float32's range) are
float32; each receiver's sum is accumulated in float32 over CHUNK sources at a time (LLVM
keeps 8-16 partial sums) and the chunks' sums are added in double.

Measured error against the double sum, ||u_single - u|| / ||u|| over all receivers:
9e-8 to 5e-7 (largest component 3e-7 to 2.4e-6) on the 3D experiment bed (4620 grains and
their mirror images) and on a 2D hex bed of 10^4 grains.  The solve uses it only where that
is a small share of its residual (disturbance.StokesletDisturbance.evaluation_for), and
every product is checked on a sample of receivers against the double sum (CheckedSum), so a
run's summary gives the error it had.

The sources are plain Stokeslets/RPY tensors of strength q (the paper's mirror images with
-q among them); Blake's images keep the double sum.  One kernel serves 2D and 3D: 2D
positions are padded with z = 0 (the z terms then vanish).  The RPY formulas are those of
hybrid.forces.rpy, written again with float32 constants and per-source 3d/8, 1/d and d^2:
numba types Python float literals as float64, which would promote the whole term to double
(rpy's docstring says why this copy stays).
"""
from __future__ import annotations

import time

import numpy as np
from numba import njit, prange

from hybrid.forces.checked_sum import CheckedSum, sample_receivers


#: sources per float32 partial sum; each receiver adds its partial sums in double.  The
#: sources are padded to a multiple of it (zero strength, far away): LLVM vectorises the
#: inner loop only with a trip count that does not start at a variable
CHUNK = 512
#: where the padding sources sit (m): their terms are exactly 0 (zero strength), finite
FAR = 1.0e6


@njit(parallel=True, fastmath=True, cache=True)
def _single_sum(recv, src, inv_d, oseen_d, d2, q, use_rpy, out):
    """out[k, i] = sum_s K(x_i - x_s) q[k, :, s] (m/s) in single precision.

    recv (N, 3) float32 m; src (3, S) float32 m, S a multiple of CHUNK; per source 1/d (1/m),
    3d/8 (m), d^2 (m^2); q (k, 3, S) float32 m/s; use_rpy 1 (RPY) or 0 (Oseen, eq. 14); out
    (k, N, 3) float64.  A source at the receiver's own position contributes nothing (j != i).
    """
    one = np.float32(1.0)
    zero = np.float32(0.0)
    near_a = np.float32(0.5625)                 # RPY r < d: a = 1 - 9r/(16d), b r^2 = 3r/(16d)
    near_b = np.float32(0.1875)
    sixth = np.float32(1.0 / 6.0)               # RPY r >= d: a = f (1 + d^2/(6r^2)), b r^2 = f (1 - d^2/(2r^2))
    half = np.float32(0.5)
    chunks = src.shape[1] // CHUNK
    for i in prange(recv.shape[0]):
        xi = recv[i, 0]
        yi = recv[i, 1]
        zi = recv[i, 2]
        for k in range(q.shape[0]):
            ux = 0.0
            uy = 0.0
            uz = 0.0
            for c in range(chunks):
                part = slice(c * CHUNK, (c + 1) * CHUNK)
                sx = src[0, part]
                sy = src[1, part]
                sz = src[2, part]
                cinv_d = inv_d[part]
                coseen_d = oseen_d[part]
                cd2 = d2[part]
                qxs = q[k, 0, part]
                qys = q[k, 1, part]
                qzs = q[k, 2, part]
                px = zero
                py = zero
                pz = zero
                for s in range(CHUNK):
                    dx = xi - sx[s]
                    dy = yi - sy[s]
                    dz = zi - sz[s]
                    r2 = dx * dx + dy * dy + dz * dz
                    live = r2 > zero
                    r2 = r2 if live else one
                    inv_r = one / np.sqrt(r2)
                    f = coseen_d[s] * inv_r          # Oseen, eq. 14: a = b r^2 = 3d/(8r)
                    rd = r2 * inv_r * cinv_d[s]
                    dd = cd2[s] * inv_r * inv_r
                    near = rd < one
                    a_rpy = (one - near_a * rd) if near else f * (one + dd * sixth)
                    b_rpy = (near_b * rd) if near else f * (one - half * dd)
                    a = f + use_rpy * (a_rpy - f)
                    b = f + use_rpy * (b_rpy - f)
                    a = a if live else zero
                    b = b * inv_r * inv_r if live else zero
                    qx = qxs[s]
                    qy = qys[s]
                    qz = qzs[s]
                    proj = b * (dx * qx + dy * qy + dz * qz)
                    px += a * qx + proj * dx
                    py += a * qy + proj * dy
                    pz += a * qz + proj * dz
                ux += px
                uy += py
                uz += pz
            out[k, i, 0] = ux
            out[k, i, 1] = uy
            out[k, i, 2] = uz


def _padded(points: np.ndarray, origin: np.ndarray, rows: int) -> np.ndarray:
    """(rows, 3) float32 coordinates (m) of points (n, D) m relative to ``origin`` (D,) m: 2D
    in the plane z = 0; rows beyond n at FAR."""
    out = np.full((rows, 3), FAR, np.float32)
    out[:len(points)] = 0.0
    out[:len(points), :points.shape[1]] = points - origin
    return out


def _chunked(values: np.ndarray, rows: int) -> np.ndarray:
    """Per-source values (S,) as float32, padded with 1 to ``rows``."""
    out = np.ones(rows, np.float32)
    out[:len(values)] = values
    return out


class SingleSum(CheckedSum):
    """The all-pairs sum in single precision (module docstring), each product checked on a
    sample of receivers against ``direct`` (disturbance.stokeslet_sum); one per run."""

    name = "single"

    def bind(self, recv_pos, src_pos, src_d, rpy: bool) -> "BoundSingle":
        return BoundSingle(self, recv_pos, src_pos, src_d, rpy)


class BoundSingle:
    """The single-precision sum of one configuration: receivers (N,D) m, sources (S,D) m of
    diameters (S,) m."""

    def __init__(self, owner: SingleSum, recv_pos, src_pos, src_d, rpy: bool):
        self.owner, self.rpy = owner, rpy
        self.recv_pos, self.src_pos, self.src_d = recv_pos, src_pos, src_d
        origin = recv_pos.mean(axis=0)          # float32 resolves neighbours near it best
        self._rows = -(-len(src_d) // CHUNK) * CHUNK
        self._recv = _padded(recv_pos, origin, len(recv_pos))
        self._src = np.ascontiguousarray(_padded(src_pos, origin, self._rows).T)
        self._inv_d = _chunked(1.0 / src_d, self._rows)
        self._oseen_d = _chunked(0.375 * src_d, self._rows)
        self._d2 = _chunked(src_d * src_d, self._rows)
        self.sample = sample_receivers(len(recv_pos))

    def apply(self, strengths: np.ndarray) -> np.ndarray:
        """K q for k source strengths (k,S,D) m/s at once: (k,N,D) m/s."""
        t0 = time.perf_counter()
        k, n_src, dim = strengths.shape
        # each strength vector scaled by its largest component (the sum is linear): float32
        # then keeps its relative precision whatever the size (a GMRES vector's few source
        # entries can be 1e-47, below float32's range, while the others are ~1e-2)
        scale = np.abs(strengths).reshape(k, -1).max(axis=1, initial=0.0)
        scale[scale == 0.0] = 1.0
        q = np.zeros((k, 3, self._rows), np.float32)
        q[:, :dim, :n_src] = np.transpose(strengths / scale[:, None, None], (0, 2, 1))
        out = np.empty((k, len(self._recv), 3))
        _single_sum(self._recv, self._src, self._inv_d, self._oseen_d, self._d2, q,
                    np.float32(1.0 if self.rpy else 0.0), out)
        u = np.ascontiguousarray(out[:, :, :dim] * scale[:, None, None])
        self.owner.check(self.recv_pos, self.src_pos, self.src_d, self.rpy, self.sample,
                         strengths, u)
        self.owner.products += k
        self.owner.seconds += time.perf_counter() - t0
        return u
