"""The Stokeslet/RPY sum of eq. 13 by the fast multipole method (fmm3dpy): O(N log N).

The direct sum (disturbance.stokeslet_sum) costs N x S pair terms for N receivers and S
sources (real grains and their mirror images): at 10^4 grains ~2e8 terms, 0.3 s a product on
2 cores, and ten times the grains is a hundred times the cost.  Here the same sum is split
into what the FMM libraries of Greengard, Gimbutas et al. (FMM3D) compute in O(S + N):

* the Oseen part, K = 3d/(8r) (I + r_hat r_hat) (eq. 14), is a Stokeslet of strength
  3 pi d q: fmm3dpy.stfmm3d sums G = (I/r + r r^T/r^3) / (8 pi) (checked in the tests);
* the RPY part for r >= d adds (d^3/16) (I - 3 r_hat r_hat) q / r^3 = (a^2/3) lap of the
  Oseen tensor, a = d/2: the gradient of a Laplace dipole potential, since
  grad (v . r / (4 pi r^3)) = (I - 3 r_hat r_hat) v / (4 pi r^3): fmm3dpy.lfmm3d with dipole
  vectors (pi d^3/4) q, gradients at the receivers;
* pairs closer than d (overlapping grains, a receiver within d of an image) follow RPY's
  near form (1 - 9r/(16d)) I + (3r/(16d)) r_hat r_hat instead: the difference from the two
  far terms is a sparse correction, its pairs found once per source set (scipy cKDTree)
  and its D x D blocks kept.

In the 2D scene the grains lie in the plane z = 0: the FMM's octree is then a quadtree in
effect, and the velocity stays in the plane; in 3D ([scene] dimension = 3) the positions go
to FMM3D as they are and all three velocity components come back (near blocks 3 x 3).  A source at a receiver's own position is
skipped (FMM3D drops coincident target-source pairs), as in the direct sum.  The paper's
mirror images (appendix A) are ordinary sources of strength -q; Blake's image system
(wall = "blake") is not a sum of free-space Stokeslets and dipoles at fixed strengths that
this module offers, so it keeps the direct sum (disturbance.py refuses evaluation = "fmm"
with it).

``precision`` is FMM3D's requested relative precision (eps).  Every product is checked
against the direct sum on a sample of receivers (checked_sum.CheckedSum): the summary gives
the largest and median relative error.  Measurements: docs/scale.md.
"""
from __future__ import annotations

import math
import time

import fmm3dpy
import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from hybrid.forces.checked_sum import CheckedSum, sample_receivers
from hybrid.forces.rpy import far, near
#: Stokeslet strength per unit q and source diameter: K = 3 pi mu d w (eq. 13) with w the
#: Oseen tensor (eq. 14) and FMM3D's G = 8 pi mu w, so K q = G (3 pi d q)
STOKESLET_PER_DIAMETER = 3.0 * math.pi
#: Laplace dipole vector per unit q and source diameter cubed: (d^3/16) x 4 pi (FMM3D's 1/(4 pi r))
DIPOLE_PER_DIAMETER_CUBED = math.pi / 4.0


@njit(cache=True)
def _near_blocks(sep, d):
    """For pairs at separation sep (n, D) (m), 0 < r < d (m): the D x D blocks (n, D, D),
    RPY's near form less the Oseen and dipole far terms (-)."""
    n, dim = sep.shape
    out = np.empty((n, dim, dim))
    e = np.empty(dim)
    for k in range(n):
        r2 = 0.0
        for m in range(dim):
            r2 += sep[k, m] * sep[k, m]
        r = math.sqrt(r2)
        for m in range(dim):
            e[m] = sep[k, m] / r
        dk = d[k]
        f = 0.375 * dk / r
        dd = dk * dk / r2
        a_far, b_far = far(f, dd)               # RPY's r >= d form: Oseen + dipole term
        a_near, b_near = near(r, dk)
        da = a_near - a_far
        db = b_near - b_far
        for m in range(dim):
            out[k, m, m] = da + db * e[m] * e[m]
            for l in range(m + 1, dim):
                out[k, m, l] = db * e[m] * e[l]
                out[k, l, m] = out[k, m, l]
    return out


class FmmSum(CheckedSum):
    """u_i = sum_s K(x_i - x_s) q_s (m/s) for the receivers and sources of a source set, by
    FMM to relative ``precision`` (-), each product checked on a sample (CheckedSum).

    One object serves a whole run (its checks accumulate); :meth:`bind` gives the
    evaluator of one configuration (receivers, sources), with its near-field correction.
    ``direct`` is the exact sum the samples are checked against (disturbance.stokeslet_sum).
    """

    name = "fmm"

    def __init__(self, precision: float, direct):
        if not 0.0 < precision < 1.0:
            raise ValueError(f"FMM precision = {precision} must be in (0, 1)")
        super().__init__(direct)
        self.precision = float(precision)

    def bind(self, recv_pos, src_pos, src_d, rpy: bool) -> "BoundFmm":
        return BoundFmm(self, recv_pos, src_pos, src_d, rpy)

    def report(self) -> dict:
        """CheckedSum's report and the precision asked."""
        return {**super().report(), "fmm_precision": self.precision}


class BoundFmm:
    """The FMM sum of one configuration: receivers (N,D) m, sources (S,D) m of diameters (S,) m."""

    def __init__(self, owner: FmmSum, recv_pos, src_pos, src_d, rpy: bool):
        self.owner, self.rpy = owner, rpy
        self.recv_pos = np.ascontiguousarray(recv_pos, dtype=np.float64)
        self.src_pos = np.ascontiguousarray(src_pos, dtype=np.float64)
        self.src_d = np.asarray(src_d, dtype=np.float64)
        self._targets = _space(self.recv_pos)
        self._sources = _space(self.src_pos)
        n = len(self.recv_pos)
        self.sample = sample_receivers(n)
        self._near_i = self._near_s = self._near = None
        if rpy and len(self.src_d):
            pairs = cKDTree(self.recv_pos).sparse_distance_matrix(
                cKDTree(self.src_pos), float(self.src_d.max()), output_type="ndarray")
            i, s = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
            sep = self.recv_pos[i] - self.src_pos[s]
            r = np.hypot.reduce(sep, axis=1)
            keep = (r > 0.0) & (r < self.src_d[s])
            self._near_i, self._near_s = i[keep], s[keep]
            self._near = _near_blocks(np.ascontiguousarray(sep[keep]), self.src_d[s[keep]])

    def apply(self, strengths: np.ndarray) -> np.ndarray:
        """K q for k source strengths (k,S,D) m/s at once: (k,N,D) m/s."""
        t0 = time.perf_counter()
        k, n_src, dim = strengths.shape
        eps = self.owner.precision
        q3 = np.zeros((k, 3, n_src))
        q3[:, :dim, :] = np.transpose(strengths, (0, 2, 1))
        if k == 1:
            q3 = q3[0]                  # fmm3dpy takes (3, S) for one density, (nd, 3, S) else
        out = fmm3dpy.stfmm3d(eps=eps, sources=self._sources, targets=self._targets,
                              stoklet=q3 * (STOKESLET_PER_DIAMETER * self.src_d), ifppregtarg=1,
                              nd=k).pottarg.reshape(k, 3, -1)[:, :dim, :]
        if self.rpy:
            out = out + fmm3dpy.lfmm3d(eps=eps, sources=self._sources, targets=self._targets,
                                       dipvec=q3 * (DIPOLE_PER_DIAMETER_CUBED * self.src_d ** 3),
                                       pgt=2, nd=k).gradtarg.reshape(k, 3, -1)[:, :dim, :]
        u = np.ascontiguousarray(np.transpose(out, (0, 2, 1)))
        if self._near is not None and len(self._near):
            q = strengths[:, self._near_s, :]
            blk = self._near
            for m in range(dim):
                row = blk[:, m, 0] * q[..., 0]
                for l in range(1, dim):
                    row = row + blk[:, m, l] * q[..., l]
                np.add.at(u, (slice(None), self._near_i, m), row)
        self.owner.check(self.recv_pos, self.src_pos, self.src_d, self.rpy, self.sample,
                         strengths, u)
        self.owner.products += k
        self.owner.seconds += time.perf_counter() - t0
        return u


def _space(pos: np.ndarray) -> np.ndarray:
    """(3, n) coordinates for FMM3D of points (n, D): in 3D as they are, in 2D in the plane z = 0."""
    out = np.zeros((3, len(pos)))
    out[:pos.shape[1]] = pos.T
    return out
