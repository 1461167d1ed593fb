"""Neighbour disturbance: Stokeslet superposition, paper eqs. 13-14 and appendix A.

    u_i = sum_{j != i} w(x_i; x_j) 3 pi mu d (v_j - u_j)                 (eq. 13)

The strength 3 pi mu d cancels the 1/(8 pi mu) of the kernel, so the scaled
kernel K = 3 pi mu d w depends on geometry only:

* "oseen" (eq. 14):  K = 3d/(8r) (I + r_hat r_hat), the 3D Stokeslet in the plane;
* "rpy" (Rotne-Prager-Yamakawa, a = d/2), positive definite at all r:
    r >= d:  K = 3d/(8r) [(1 + d^2/(6 r^2)) I + (1 - d^2/(2 r^2)) r_hat r_hat]
    r <  d:  K = (1 - 9r/(16d)) I + (3r/(16d)) r_hat r_hat.

Mirror particles (appendix A): a grain j at height h above the wall plane
y = wall_y has an image at (x_j, 2 wall_y - y_j) with strength -(v_j - u_j),
which cancels the disturbance along the wall (exactly below the grain and in
the isotropic part everywhere).  Zones (Table 6) classify *sources* by h:
real grains contribute when h > real_above, images when h > mirror_above.
Every mobile grain receives the sum, whatever its zone, its own image included.
With wall = "blake" the images are Blake's exact no-slip image system instead
(image Stokeslet, Stokes doublet and source dipole; Rotne-Prager-Blake with
the RPY kernel): _wall_image_block.

Two formulations of the coupling between the u_j:

* "lagged": the paper's literal update u <- W (v - u_old).  It multiplies its
  error by -W each update; on a packed column the spectral radius of W is
  ~36, so it diverges.  It is detected and stopped with DisturbanceDiverged.
* "self-consistent": solve (I + W) u = W v, warm-started from a linear
  extrapolation of the last two solutions.  With a dense W (up to
  DENSE_MAX_GRAINS) by iterative refinement on single-precision LU factors of
  an earlier I + W (each step: one product, one pair of triangular solves),
  falling back to GMRES preconditioned by the same factors when refinement
  contracts too slowly; matrix-free by restarted GMRES.  With Stokes drag this gives the forces F = M^-1 v of far-field
  Stokesian dynamics; with the RPY kernel M is positive definite, so the
  problem is well posed at contact.

When u is updated (it is held in between) is the update clock's business
(update_clock.py); the design and its measurements: docs/stokeslet.md.

In 3D ([scene] dimension = 3: positions, velocities and u (N, 3), the base the plane
y = wall_y) the same kernels act as 3 x 3 blocks (they are the 3D Oseen and RPY tensors in
either case), the mirror reflects y, Blake's image is its exact 3D form (its horizontal part
turned to the horizontal separation: _space_wall_image_block), W is 3N x 3N, and the FMM
takes the real z.  stokeslet_sum and stokeslet_matrix pick the plane's or space's kernel by
pos.shape[1], so the 2D results are those of the plane's kernels, bit for bit
(docs/forces3d.md).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange
from scipy.linalg.lapack import sgetrf, sgetrs
from scipy.sparse.linalg import LinearOperator, gmres
from threadpoolctl import ThreadpoolController

from dem.registry import check_choice
from hybrid.forces.source import FLUID_VELOCITY_SOURCES
from hybrid.forces.checked_sum import CheckedSum
from hybrid.forces.rpy import coefficients as kernel_coefficients
from hybrid.forces.single_sum import SingleSum
from hybrid.forces.stokes_fmm import FmmSum
from hybrid.forces.update_clock import UpdateClock

KERNELS = ("oseen", "rpy")
#: the base's image system: the paper's mirror (appendix A) or Blake's no-slip image
WALLS = ("mirror", "blake")
SOLVES = ("lagged", "self-consistent")
OPERATORS = ("auto", "dense", "matrix-free")
#: how the matrix-free sum is evaluated: all pairs in double precision ("direct",
#: stokeslet_sum), all pairs in single precision ("single", single_sum: the mirror wall
#: only), by the fast multipole method ("fmm", stokes_fmm: the mirror wall only), or "auto"
#: (with the mirror wall: the FMM from FMM_MIN_GRAINS grains on, below it the single-precision
#: sum where the solve's tolerance allows it, SINGLE_SUM_ERROR, with its own crossover
#: FMM_MIN_GRAINS_SINGLE; "direct" otherwise)
EVALUATIONS = ("auto", "direct", "single", "fmm")
#: "auto" evaluates the matrix-free sum by FMM from this many grains on: the measured
#: crossover with the direct sum at the FMM's default precision (a tenth of the default
#: solve's 3e-5).  CPU seconds of one product on packed beds with their mirror images
#: (benchmarks/bench_disturbance.py --scaling, 2-core machine under load, docs/scale.md):
#: 1e4 grains direct 0.43, FMM 3.3 (precision 1e-3: 1.2); 3e4 grains 3.9 against 8.1 (3.8);
#: 1e5 grains 45 against 28-29 (14-17): the direct sum grows as N^2, the FMM as N^1.1-1.3
FMM_MIN_GRAINS = 60000
#: the same crossover against the single-precision sum, where "auto" uses that below the FMM:
#: CPU seconds of one product (same benchmark, 2026-12-15, load 4-5): 3e4 grains 1.5 against
#: 7.9 (FMM at 3e-6); 1e5 grains 22 against 27 (14 at 1e-3): log-extrapolated to ~1.2e5
FMM_MIN_GRAINS_SINGLE = 120000
#: the FMM's requested precision when [disturbance] fmm_precision = 0: this share of the
#: solve's relative residual, so that the FMM's error moves the true residual by <= 10 %
FMM_SHARE = 0.1
#: relative error of the single-precision sum (single_sum) that "auto" allows for: the largest
#: measured component error (2.4e-6 on a 2D bed of 10^4 grains, 1.5e-6 on the 3D experiment's
#: 4620; in norm 5e-7).  "auto" sums in single precision when this is at most FMM_SHARE x the
#: solve's tolerance (tolerances from 3e-5 on: the adaptive clock's default 9e-5 is; the fixed
#: clock's 1e-5 is not)
SINGLE_SUM_ERROR = 3e-6
#: "auto" assembles W densely (with the LU preconditioner) up to this many grains.  Measured
#: per update of model 4 on the loaded 2-core machine: 450 grains, dense 7 ms against
#: matrix-free 18 ms; 1800 grains (lattice bed), dense 0.35 s (its LU: (2N)^3) against
#: matrix-free 0.26 s
DENSE_MAX_GRAINS = 1000
#: the self-consistent solve's share of the hold budget: residual = SOLVE_SHARE x hold tolerance.
#: The error of u is 20-70 x the relative residual here (kappa of I + W), the hold error
#: compares two solves and weighs their difference by what the grains took up of it
#: (1 - exp(-D/tau) ~ 0.05-0.2): 3e-3 keeps that solver noise below ~5 % of the tolerance
SOLVE_SHARE = 3e-3
#: relative residual of the solve with the fixed clock (no budget to follow)
FIXED_CLOCK_TOLERANCE = 1e-5
#: GMRES restart length (Krylov vectors kept)
GMRES_RESTART = 60
#: the dense solve refines on the LU factors of an earlier I + W.  Renewing them is a
#: rent-or-buy choice: they are renewed once the products spent beyond what fresh factors
#: need (FRESH_PRODUCTS a solve: W v, the first residual's and the one that confirms the step) add
#: up to the cost of a factorisation, counted in products (not seconds, so that a run is
#: reproducible): FACTOR_COST_PER_UNKNOWN x 2N (measured on the 2-core machine: LU of 900
#: unknowns 13 ms, a refinement step -- product plus triangular solves -- 0.25 ms)
FRESH_PRODUCTS = 3
FACTOR_COST_PER_UNKNOWN = 0.06
#: a refinement step must cut the residual at least this much, or the solve goes on by GMRES
#: (factors of a W that has changed too much: refinement converges as (W - W_factored)^k)
REFINEMENT_CONTRACTION = 0.5
#: refinement steps before GMRES takes over
REFINEMENT_STEPS = 12
#: the dense W is kept while no grain has moved more than this many diameters since it was
#: assembled (and no zone of Table 6 has gained or lost a grain): W changes by ~this
#: fraction (measured on the falling paper bed: 0.04 d of motion, 0.2 % change of u), and a
#: pile at rest then costs one product and one preconditioner solve an update
REUSE_DISPLACEMENT = 1e-3
#: a dense W is stored in single precision when the solve's relative residual is at least
#: this: rounding W moves u by at most kappa(I + W) x 6e-8 (measured 1.4e-8 on a packed
#: column of 450 grains, kappa 260), and the products and the assembly move half the bytes
#: (0.05 ms against 0.10 ms a product on the paper bed).  Tighter solves (the fixed clock's 1e-5 is not, 1e-8 is)
#: keep W in double precision.
SINGLE_PRECISION_TOLERANCE = 1e-6
#: smallest eigenvalue of I + W (RPY) on the paper's packed, released bed (docs/stokeslet.md):
#: the assumption of the matrix-free operator, which has no factors to estimate it from
PACKED_BED_MIN_EIGENVALUE = 0.148
#: inverse-iteration steps for the smallest eigenvalue of I + W
INVERSE_ITERATIONS = 10
#: BLAS runs single-threaded inside an update: its own spinning threads would fight
#: numba's for the same cores (a 900 x 900 product: 0.3 ms on one thread, 15 ms on two
#: under load on the 2-core machine)
_BLAS = ThreadpoolController()
#: Table 6, as (mirror_above, real_above) heights above the wall in grain diameters.
#: Table 6's y is h - 10 d: e.g. setting i has Zone I y > 0 (h > 10d, real + mirror),
#: Zone II 0 >= y > -5 (5d < h <= 10d, real only), Zone III (h <= 5d, none).
ZONE_SETTINGS = {
    "i": (10.0, 5.0),
    "ii": (10.0, 10.0),
    "iii": (20.0, 5.0),
    "iv": (5.0, 5.0),
    "v": (-math.inf, -math.inf),
}


def zone_members(pos, diameter, wall_y, zones):
    """Indices of the grains (pos (N, D) m, diameters (N,) m) that are real sources and of
    those that are mirrored about y = wall_y (m) in the Table 6 setting ``zones``."""
    mirror_above, real_above = ZONE_SETTINGS[zones]
    h = (pos[:, 1] - wall_y) / diameter
    return np.flatnonzero(h > real_above), np.flatnonzero(h > mirror_above)


class DisturbanceDiverged(RuntimeError):
    """The Stokeslet disturbance grew without bound or its solve failed."""


@njit(cache=True, fastmath=True, inline="always")
def _pair_coefficients(dx, dy, d, use_rpy):
    """K = a I + b r r^T (r = (dx, dy), m) of a source of diameter d (m), as (a, b) with b in
    1/m^2 (kernel_coefficients of r^2)."""
    return kernel_coefficients(dx * dx + dy * dy, d, use_rpy)


@njit(cache=True, fastmath=True, inline="always")
def _wall_image_block(dx, h_recv, h_src, d, use_rpy, min_height):
    """Blake's no-slip image of a source of diameter d (m) at height h_src (m) above the wall,
    seen by a receiver at height h_recv (m) and dx = x_recv - x_src (m) along it: the block
    (kxx, kxy, kyx, kyy) (-), k_kl the velocity k per unit strength l, acting like the mirror's
    K(R) on the image's strength -q (so that the image adds k (-q)).

    With R = (dx, Y), Y = h_recv + h_src, rho = |R|, Blake's (1971) image system of a point
    force is -G(R) (the paper's mirror) + D (Stokes doublet and source dipole, 2 h_src (...));
    use_rpy adds the Faxen terms (1 + a^2/6 lap_recv)(1 + a^2/6 lap_src) of the
    Rotne-Prager-Blake mobility (Swan & Brady 2007), a = d/2.  Heights below min_height x a
    count as that: with 1 (SourceSet's), a grain nestled in the bumpy base, its centre less
    than a radius above the mirror plane, interacts as a sphere touching the wall (RPB is
    positive definite only above h = a); 0 gives the bare field.  The in-plane blocks
    (derived with sympy; docs/stokeslet.md), in 1/m, with the strength's
    3 pi mu d / (8 pi mu) = 3d/8 in front:
        -G + D:  xx -(1/rho + dx^2/rho^3) + 2 h_src h_recv (3 dx^2 - rho^2)/rho^5
                 xy -dx Y/rho^3 + 2 h_src dx (rho^2 - 3 Y h_recv)/rho^5   (yx: + 3 Y h_recv)
                 yy -(1/rho + Y^2/rho^3) - 2 h_src h_recv (3 Y^2 - rho^2)/rho^5
        Faxen:   2 a^2/(3 rho^9) x the polynomials below (yx = -xy).
    """
    a = 0.5 * d
    hi = max(h_recv, min_height * a)
    hj = max(h_src, min_height * a)
    x = dx
    y = hi + hj
    x2 = x * x
    y2 = y * y
    rho2 = x2 + y2
    inv = 1.0 / math.sqrt(rho2)
    inv2 = inv * inv
    inv3 = inv * inv2
    t = 2.0 * hj * inv3 * inv2
    kxx = -(inv + x2 * inv3) + t * hi * (3.0 * x2 - rho2)
    kxy = -x * y * inv3 + t * x * (rho2 - 3.0 * y * hi)
    kyx = -x * y * inv3 + t * x * (rho2 + 3.0 * y * hi)
    kyy = -(inv + y2 * inv3) - t * hi * (3.0 * y2 - rho2)
    a2 = use_rpy * a * a
    c = 2.0 * a2 / 3.0 * inv3 * inv3 * inv3
    fxx = -c * (-2.0 * x2 * x2 * x2 + 9.0 * x2 * x2 * y2 + 9.0 * x2 * y2 * y2 - 2.0 * y2 * y2 * y2
                + a2 * (4.0 * x2 * x2 - 27.0 * x2 * y2 + 4.0 * y2 * y2))
    fxy = c * x * y * (-3.0 * x2 * x2 + 9.0 * x2 * y2 + 12.0 * y2 * y2 + a2 * (15.0 * x2 - 20.0 * y2))
    fyy = -c * (x2 * x2 * x2 + 9.0 * x2 * x2 * y2 - 8.0 * y2 * y2 * y2
                + a2 * (3.0 * x2 * x2 - 24.0 * x2 * y2 + 8.0 * y2 * y2))
    f = -0.375 * d                      # 3d/8, negated: the block acts on -q
    return f * (kxx + fxx), f * (kxy + fxy), f * (kyx - fxy), f * (kyy + fyy)


@njit(cache=True, fastmath=True, inline="always")
def _wall_transverse(s, h_recv, h_src, d, use_rpy, min_height):
    """The component of Blake's image (as _wall_image_block: acting on -q, heights floored
    at min_height radii) along the horizontal direction normal to the horizontal separation
    s (m) of receiver and source: velocity per unit strength there (-).  With
    rho^2 = s^2 + Y^2, Y = h_recv + h_src (derived with sympy from Blake's formula and the
    Faxen terms, docs/forces3d.md):
        -(1/rho + 2 h_src h_recv/rho^3) - 2 a^2/(3 rho^7) (rho^4 - 3 Y^2 rho^2 - a^2 rho^2 + 5 Y^2 a^2).
    """
    a = 0.5 * d
    hi = max(h_recv, min_height * a)
    hj = max(h_src, min_height * a)
    y2 = (hi + hj) ** 2
    rho2 = s * s + y2
    inv = 1.0 / math.sqrt(rho2)
    inv3 = inv * inv * inv
    a2 = use_rpy * a * a
    faxen = 2.0 * a2 / 3.0 * inv3 * inv3 * inv * (rho2 * rho2 - 3.0 * y2 * rho2 - a2 * rho2
                                                  + 5.0 * y2 * a2)
    return -0.375 * d * (-(inv + 2.0 * hj * hi * inv3) - faxen)


@njit(cache=True, fastmath=True, inline="always")
def _space_wall_image_block(dx, dz, h_recv, h_src, d, use_rpy, min_height, k):
    """Blake's image block in 3D (wall normal y): k (3, 3) gets k[m, l], the velocity m per
    unit strength l (-), acting on -q as _wall_image_block's.  The image system is
    axisymmetric about the wall normal through the source: with s = (dx, dz) the horizontal
    separation (m) and e = s/|s|, the in-plane block of _wall_image_block at |s| gives the
    e-e, e-y, y-e and y-y parts, _wall_transverse the part normal to e (at s = 0 both
    horizontal parts are equal)."""
    s = math.sqrt(dx * dx + dz * dz)
    kee, key, kye, kyy = _wall_image_block(s, h_recv, h_src, d, use_rpy, min_height)
    ktt = _wall_transverse(s, h_recv, h_src, d, use_rpy, min_height)
    live = s > 0.0
    inv = 1.0 / s if live else 0.0
    ex = dx * inv
    ez = dz * inv
    diff = kee - ktt
    k[0, 0] = ktt + diff * ex * ex
    k[0, 2] = diff * ex * ez
    k[2, 0] = k[0, 2]
    k[2, 2] = ktt + diff * ez * ez
    k[0, 1] = key * ex
    k[2, 1] = key * ez
    k[1, 0] = kye * ex
    k[1, 2] = kye * ez
    k[1, 1] = kyy


def stokeslet_sum(recv_pos, src_pos, src_strength, src_d, rpy, out, first_image=-1, wall_y=0.0,
                  min_height=1.0):
    """out_i = sum_s K(x_i - x_s) q_s (m/s) for receivers and sources (N, D) m, strengths (S, D)
    m/s, D = 2 (_plane_stokeslet_sum) or 3 (_space_stokeslet_sum), the arguments as there."""
    kernel = _plane_stokeslet_sum if recv_pos.shape[1] == 2 else _space_stokeslet_sum
    kernel(recv_pos, src_pos, src_strength, src_d, rpy, out, first_image, wall_y, min_height)


@njit(parallel=True, fastmath=True, cache=True)
def _plane_stokeslet_sum(recv_pos, src_pos, src_strength, src_d, rpy, out, first_image, wall_y,
                         min_height):
    """out_i = sum_s K(x_i - x_s) q_s (m/s); a source at the receiver's own position is skipped (j != i).

    Sources from first_image on (none if -1) are Blake images about y = wall_y (m) with the
    image strength -q, summed by _wall_image_block (min_height: its floor, in radii) after
    the others (the paper's mirror images are ordinary sources of strength -q).
    Branch-free inner loop over contiguous coordinate arrays, so that it
    vectorises: ~0.7e9 pair terms per second on 2 cores.
    """
    use_rpy = 1.0 if rpy else 0.0
    n_src = src_pos.shape[0]
    n_plain = n_src if first_image < 0 else first_image
    sx = src_pos[:, 0].copy()
    sy = src_pos[:, 1].copy()
    qxs = src_strength[:, 0].copy()
    qys = src_strength[:, 1].copy()
    for i in prange(recv_pos.shape[0]):
        xi = recv_pos[i, 0]
        yi = recv_pos[i, 1]
        ux = 0.0
        uy = 0.0
        for s in range(n_plain):
            dx = xi - sx[s]
            dy = yi - sy[s]
            a, b = _pair_coefficients(dx, dy, src_d[s], use_rpy)
            qx = qxs[s]
            qy = qys[s]
            proj = b * (dx * qx + dy * qy)
            ux += a * qx + proj * dx
            uy += a * qy + proj * dy
        for s in range(n_plain, n_src):
            kxx, kxy, kyx, kyy = _wall_image_block(xi - sx[s], yi - wall_y, wall_y - sy[s],
                                                   src_d[s], use_rpy, min_height)
            ux += kxx * qxs[s] + kxy * qys[s]
            uy += kyx * qxs[s] + kyy * qys[s]
        out[i, 0] = ux
        out[i, 1] = uy


def stokeslet_matrix(recv_pos, src_pos, src_d, src_grain, src_sign, rpy, out, first_image=-1,
                     wall_y=0.0, min_height=1.0):
    """The dense W (DN x DN) of receivers (N, D), D = 2 (_plane_stokeslet_matrix) or 3
    (_space_stokeslet_matrix), the arguments as there."""
    kernel = _plane_stokeslet_matrix if recv_pos.shape[1] == 2 else _space_stokeslet_matrix
    kernel(recv_pos, src_pos, src_d, src_grain, src_sign, rpy, out, first_image, wall_y,
           min_height)


@njit(parallel=True, fastmath=True, cache=True)
def _plane_stokeslet_matrix(recv_pos, src_pos, src_d, src_grain, src_sign, rpy, out, first_image,
                            wall_y, min_height):
    """The dense W (2N x 2N): out[2i+k, 2j+l] = sum over the sources s of grain j of
    src_sign[s] K_kl(x_i - x_s), so that u = W q for grain strengths q (N,2) flattened;
    sources from first_image on (none if -1) are Blake images about y = wall_y (m)
    (min_height: see _wall_image_block).

    Per row, the kernel is first evaluated into contiguous buffers (a loop that
    vectorises like stokeslet_sum's), then scattered to the grains' columns.
    """
    use_rpy = 1.0 if rpy else 0.0
    n_src = src_pos.shape[0]
    n_plain = n_src if first_image < 0 else first_image
    sx = src_pos[:, 0].copy()
    sy = src_pos[:, 1].copy()
    for i in prange(recv_pos.shape[0]):
        kxx = np.empty(n_src)
        kxy = np.empty(n_src)
        kyx = np.empty(n_src)
        kyy = np.empty(n_src)
        xi = recv_pos[i, 0]
        yi = recv_pos[i, 1]
        for s in range(n_plain):
            dx = xi - sx[s]
            dy = yi - sy[s]
            a, b = _pair_coefficients(dx, dy, src_d[s], use_rpy)
            sign = src_sign[s]
            kxx[s] = sign * (a + b * dx * dx)
            kxy[s] = sign * b * dx * dy
            kyx[s] = kxy[s]
            kyy[s] = sign * (a + b * dy * dy)
        for s in range(n_plain, n_src):
            bxx, bxy, byx, byy = _wall_image_block(xi - sx[s], yi - wall_y, wall_y - sy[s],
                                                   src_d[s], use_rpy, min_height)
            sign = src_sign[s]
            kxx[s] = sign * bxx
            kxy[s] = sign * bxy
            kyx[s] = sign * byx
            kyy[s] = sign * byy
        row_x = out[2 * i]
        row_y = out[2 * i + 1]
        row_x[:] = 0.0
        row_y[:] = 0.0
        for s in range(n_src):
            j = 2 * src_grain[s]
            row_x[j] += kxx[s]
            row_x[j + 1] += kxy[s]
            row_y[j] += kyx[s]
            row_y[j + 1] += kyy[s]


@njit(parallel=True, fastmath=True, cache=True)
def _space_stokeslet_sum(recv_pos, src_pos, src_strength, src_d, rpy, out, first_image, wall_y,
                         min_height):
    """_plane_stokeslet_sum in 3D: receivers and sources (., 3) m, strengths (S, 3) m/s; the
    images from first_image on are Blake's about the plane y = wall_y (_space_wall_image_block)."""
    use_rpy = 1.0 if rpy else 0.0
    n_src = src_pos.shape[0]
    n_plain = n_src if first_image < 0 else first_image
    sx = src_pos[:, 0].copy()
    sy = src_pos[:, 1].copy()
    sz = src_pos[:, 2].copy()
    qxs = src_strength[:, 0].copy()
    qys = src_strength[:, 1].copy()
    qzs = src_strength[:, 2].copy()
    for i in prange(recv_pos.shape[0]):
        xi = recv_pos[i, 0]
        yi = recv_pos[i, 1]
        zi = recv_pos[i, 2]
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for s in range(n_plain):
            dx = xi - sx[s]
            dy = yi - sy[s]
            dz = zi - sz[s]
            a, b = kernel_coefficients(dx * dx + dy * dy + dz * dz, src_d[s], use_rpy)
            qx = qxs[s]
            qy = qys[s]
            qz = qzs[s]
            proj = b * (dx * qx + dy * qy + dz * qz)
            ux += a * qx + proj * dx
            uy += a * qy + proj * dy
            uz += a * qz + proj * dz
        k = np.empty((3, 3))
        for s in range(n_plain, n_src):
            _space_wall_image_block(xi - sx[s], zi - sz[s], yi - wall_y, wall_y - sy[s],
                                    src_d[s], use_rpy, min_height, k)
            qx = qxs[s]
            qy = qys[s]
            qz = qzs[s]
            ux += k[0, 0] * qx + k[0, 1] * qy + k[0, 2] * qz
            uy += k[1, 0] * qx + k[1, 1] * qy + k[1, 2] * qz
            uz += k[2, 0] * qx + k[2, 1] * qy + k[2, 2] * qz
        out[i, 0] = ux
        out[i, 1] = uy
        out[i, 2] = uz


@njit(parallel=True, fastmath=True, cache=True)
def _space_stokeslet_matrix(recv_pos, src_pos, src_d, src_grain, src_sign, rpy, out, first_image,
                            wall_y, min_height):
    """_plane_stokeslet_matrix in 3D: out (3N x 3N), out[3i+m, 3j+l] = sum over the sources s
    of grain j of src_sign[s] K_ml(x_i - x_s); 3 x 3 blocks, Blake's images from first_image on."""
    use_rpy = 1.0 if rpy else 0.0
    n_src = src_pos.shape[0]
    n_plain = n_src if first_image < 0 else first_image
    for i in prange(recv_pos.shape[0]):
        xi = recv_pos[i, 0]
        yi = recv_pos[i, 1]
        zi = recv_pos[i, 2]
        rows = out[3 * i:3 * i + 3]
        rows[:, :] = 0.0
        k = np.empty((3, 3))
        r = np.empty(3)
        for s in range(n_src):
            j = 3 * src_grain[s]
            sign = src_sign[s]
            if s < n_plain:
                r[0] = xi - src_pos[s, 0]
                r[1] = yi - src_pos[s, 1]
                r[2] = zi - src_pos[s, 2]
                a, b = kernel_coefficients(r[0] * r[0] + r[1] * r[1] + r[2] * r[2], src_d[s],
                                            use_rpy)
                for m in range(3):
                    for l in range(3):
                        k[m, l] = b * r[m] * r[l]
                    k[m, m] += a
            else:
                _space_wall_image_block(xi - src_pos[s, 0], zi - src_pos[s, 2], yi - wall_y,
                                        wall_y - src_pos[s, 1], src_d[s], use_rpy, min_height, k)
            for m in range(3):
                for l in range(3):
                    rows[m, j + l] += sign * k[m, l]


@njit(parallel=True, fastmath=True, cache=True)
def dense_products(w, x, out):
    """out[k] = w @ x[k] for each of the k vectors (rows of x): one pass over w (2N x 2N)
    for all of them, rows split over numba's threads.  The products are memory-bound: on
    the 2-core machine this is 0.10 ms for W of the paper bed (0.13 ms for two vectors)
    against 0.22 ms for one single-threaded BLAS gemv."""
    nk = x.shape[0]
    for i in prange(w.shape[0]):
        row = w[i]
        for k in range(nk):
            xk = x[k]
            acc = 0.0
            for j in range(row.shape[0]):
                acc += row[j] * xk[j]
            out[k, i] = acc


class Factors:
    """Single-precision LU factors of A = I + W (LAPACK sgetrf), applied as A^-1 x.

    Single precision halves the triangular solves' memory traffic; the solve keeps the
    accuracy of W because every residual is formed with W itself (mixed-precision
    iterative refinement).
    """

    def __init__(self, lu: np.ndarray, pivots: np.ndarray):
        self.lu, self.pivots = lu, pivots

    @classmethod
    def of(cls, w: np.ndarray) -> "Factors":
        a = w.astype(np.float32)
        a[np.diag_indices_from(a)] += 1.0
        lu, pivots, info = sgetrf(a, overwrite_a=True)
        if info < 0:
            raise ValueError(f"sgetrf: argument {-info} is invalid")
        return cls(lu, pivots)          # info > 0 (an exact zero pivot) gives inf, caught by the solve

    @property
    def shape(self) -> tuple:
        return self.lu.shape

    def solve(self, x: np.ndarray) -> np.ndarray:
        """A^-1 x in double precision, from the single-precision factors."""
        y, _ = sgetrs(self.lu, self.pivots, x.astype(np.float32))
        return y.astype(np.float64)

    def to_state(self) -> list:
        return [self.lu, self.pivots]

    @classmethod
    def from_state(cls, state) -> "Factors":
        return cls(*state)


def smallest_eigenvalue(factors: Factors, seed: int = 0) -> float:
    """Smallest-magnitude eigenvalue of A (-) from its LU factors, by inverse iteration
    (A is I + W: its spectrum lies in the right half-plane for the RPY kernel)."""
    x = np.random.default_rng(seed).standard_normal(factors.shape[0])
    x /= np.linalg.norm(x)
    lam = 1.0
    for _ in range(INVERSE_ITERATIONS):
        y = factors.solve(x)
        lam = float(x @ x / (x @ y)) if x @ y != 0 else 0.0
        x = y / np.linalg.norm(y)
    return lam


class SourceSet:
    """The real and mirror sources of one configuration; applies W to strengths.

    pos (N,D) m (D = 2 or 3), diameter (N,) m of the receiving (= mobile) grains.  With
    ``dense`` W is assembled once as a DN x DN matrix (``single``: stored in single
    precision, products still summed in double) and every product is a
    matrix-vector product (dense_products); otherwise each product re-evaluates the kernel
    over all pairs (no O(N^2) memory), in double precision (stokeslet_sum) or by
    ``approximate`` (a CheckedSum: the FMM or the single-precision sum).  wall: the images are the paper's mirror or Blake's
    (WALLS).  Every receiver sees the images of all mirrored grains, its own included: that
    is the wall's correction to its own mobility (docs/stokeslet.md).
    """

    def __init__(self, pos, diameter, wall_y, zones, rpy, dense: bool = False,
                 single: bool = False, wall: str = "mirror",
                 approximate: CheckedSum | None = None):
        self.zones, self.wall_y, self.wall = zones, wall_y, wall
        self.real, self.mirror = self._zone_members(pos, diameter)
        img = pos[self.mirror].copy()
        img[:, 1] = 2.0 * wall_y - img[:, 1]
        self.src_pos = np.ascontiguousarray(np.concatenate([pos[self.real], img]))
        self.src_d = np.concatenate([diameter[self.real], diameter[self.mirror]])
        self.pos = pos
        self.rpy = rpy
        self.matvecs = 0
        self.matrix = None
        self._assembled_at = np.array(pos, copy=True)
        self._approximate = (None if dense or approximate is None
                             else approximate.bind(pos, self.src_pos, self.src_d, rpy))
        if dense:
            grain = np.concatenate([self.real, self.mirror]).astype(np.int64)
            sign = np.concatenate([np.ones(len(self.real)), -np.ones(len(self.mirror))])
            self.matrix = np.empty((pos.size, pos.size), np.float32 if single else np.float64)
            stokeslet_matrix(pos, self.src_pos, self.src_d, grain, sign, rpy, self.matrix,
                             self.first_image, wall_y)

    @property
    def first_image(self) -> int:
        """Index of the first Blake image among the sources (-1: none, the mirror's are plain)."""
        return len(self.real) if self.wall == "blake" else -1

    def _zone_members(self, pos, diameter):
        """Indices of the grains that are real sources and of those that are mirrored."""
        return zone_members(pos, diameter, self.wall_y, self.zones)

    def still_holds(self, pos, diameter, displacement: float) -> bool:
        """True if this dense W still serves grains now at ``pos``: none has moved more than
        ``displacement`` (m) since it was assembled, and every zone holds the same grains."""
        if self.matrix is None or pos.shape != self._assembled_at.shape:
            return False
        if np.abs(pos - self._assembled_at).max(initial=0.0) > displacement:
            return False
        real, mirror = self._zone_members(pos, diameter)
        return np.array_equal(real, self.real) and np.array_equal(mirror, self.mirror)

    def apply(self, strength: np.ndarray) -> np.ndarray:
        """W q: disturbance (N,D) m/s at every grain for strengths q = v - u (N,D) m/s."""
        return self.apply_many(strength[None])[0]

    def apply_many(self, strengths: np.ndarray) -> np.ndarray:
        """W q for k strengths at once, (k,N,D) m/s -> (k,N,D) m/s (dense: one pass over W)."""
        k = len(strengths)
        self.matvecs += k
        if len(self.src_d) == 0:
            return np.zeros((k,) + self.pos.shape)
        if self.matrix is not None:
            out = np.empty((k, self.pos.size))
            dense_products(self.matrix, np.ascontiguousarray(strengths.reshape(k, -1)), out)
            return out.reshape((k,) + self.pos.shape)
        if self._approximate is not None:
            return self._approximate.apply(np.stack([np.concatenate([q[self.real], -q[self.mirror]])
                                             for q in strengths]))
        out = np.empty((k,) + self.pos.shape)
        for q, o in zip(strengths, out):
            stokeslet_sum(self.pos, self.src_pos, np.concatenate([q[self.real], -q[self.mirror]]),
                          self.src_d, self.rpy, o, self.first_image, self.wall_y)
        return out

    def to_state(self) -> dict:
        """What a dense W kept across updates needs (the matrix, the positions it was
        assembled at, the zones' members), for a checkpoint; rebuilding it from the grains'
        later positions would not give the same bits."""
        return {"matrix": self.matrix, "assembled_at": self._assembled_at, "real": self.real,
                "mirror": self.mirror, "src_pos": self.src_pos, "src_d": self.src_d,
                "wall_y": self.wall_y, "zones": self.zones, "rpy": self.rpy, "wall": self.wall,
                "matvecs": self.matvecs}

    @classmethod
    def from_state(cls, state: dict) -> "SourceSet":
        """The source set of ``to_state()``, its receivers at the assembly positions."""
        self = cls.__new__(cls)
        self.zones, self.wall_y, self.rpy = state["zones"], state["wall_y"], state["rpy"]
        self.wall = state.get("wall", "mirror")          # checkpoints from before the option
        self.real, self.mirror = state["real"], state["mirror"]
        self.src_pos, self.src_d = state["src_pos"], state["src_d"]
        self._assembled_at = state["assembled_at"]
        self._approximate = None
        self.pos = self._assembled_at.copy()
        self.matrix = state["matrix"]
        self.matvecs = state["matvecs"]
        return self

    def spectral_radius(self, iterations: int = 30, seed: int = 0) -> float:
        """Power-iteration estimate of the spectral radius of W (-)."""
        x = np.random.default_rng(seed).standard_normal(self.pos.shape)
        rho = 0.0
        for _ in range(iterations):
            y = self.apply(x)
            norm = np.linalg.norm(y)
            if norm == 0.0:
                return 0.0
            rho = norm / np.linalg.norm(x)
            x = y / norm
        return float(rho)


@FLUID_VELOCITY_SOURCES.register("stokeslet")
@dataclass
class StokesletDisturbance:
    """Stokeslet superposition with mirror particles and zones: a fluid-velocity source.

    kernel: "oseen" (eq. 14) or "rpy"; solve: "lagged" (paper) or
    "self-consistent"; zones: Table 6 setting "i".."v"; wall_y: height of the
    mirror plane (m); wall: its images, the paper's "mirror" or "blake" (Blake's no-slip
    image system, Rotne-Prager-Blake with the RPY kernel).  clock: when u is updated (it is held in between), an
    :class:`UpdateClock` ("fixed": every ``interval`` s; "adaptive": from the
    hold error, aiming at ``hold_tolerance``).  tolerance: relative residual of
    the self-consistent solve, 0 to follow the error budget (SOLVE_SHARE x the
    hold tolerance, or FIXED_CLOCK_TOLERANCE with the fixed clock), relative to the larger
    of |W v| and speed_floor sqrt(N), the scale the hold error is measured on.
    speed_floor (m/s): see :class:`UpdateClock`.  operator:
    "dense" (W assembled once per update, BLAS products: fast for N up to a few
    thousand), "matrix-free" (the kernel re-evaluated in every product), or
    "auto" (dense up to DENSE_MAX_GRAINS grains, unless evaluation = "single" or "fmm").
    evaluation: how the matrix-free sum is made, "direct" (all pairs, double precision),
    "single" (all pairs, single precision: single_sum), "fmm" (fast multipole, stokes_fmm);
    "single" and "fmm" sum the mirror wall's images only and are matrix-free whatever the
    number of grains; "auto": evaluation_for.  fmm_precision: the
    FMM's requested relative precision, 0 for FMM_SHARE x the solve tolerance.
    divergence_factor: the
    lagged update is declared diverged when max |u| > divergence_factor *
    max |v| + 1 mm/s, or when its change between updates has more than doubled
    two updates running (and exceeds 1 mm/s): grains pinned to a runaway u
    would hide the first test.
    """
    kernel: str = "rpy"
    solve: str = "self-consistent"
    zones: str = "i"
    wall_y: float = 0.0
    wall: str = "mirror"
    clock: str = "adaptive"
    interval: float = 2.5e-4
    hold_tolerance: float = 0.03
    tolerance: float = 0.0
    operator: str = "auto"
    evaluation: str = "auto"
    fmm_precision: float = 0.0
    speed_floor: float = 5e-3
    max_iterations: int = 300
    divergence_factor: float = 10.0
    schedule: UpdateClock = field(init=False, repr=False)
    _older: np.ndarray | None = field(default=None, init=False, repr=False)
    _factors: Factors | None = field(default=None, init=False, repr=False)
    _sources: SourceSet | None = field(default=None, init=False, repr=False)
    _fmm: FmmSum | None = field(default=None, init=False, repr=False)
    _single: SingleSum | None = field(default=None, init=False, repr=False)
    _excess_products: int = field(default=0, init=False, repr=False)
    _last_change: float = field(default=0.0, init=False, repr=False)
    _growths: int = field(default=0, init=False, repr=False)
    updates: int = field(default=0, init=False)
    matvecs: int = field(default=0, init=False)
    seconds: float = field(default=0.0, init=False)
    #: relative residual of every self-consistent solve
    residuals: list = field(default_factory=list, init=False, repr=False)
    factorisations: int = field(default=0, init=False)
    #: source sets built (dense: W assembled); fewer than updates where W was kept
    assemblies: int = field(default=0, init=False)
    #: smallest eigenvalue of I + W at the last factorisation (or, matrix-free, that of the
    #: packed paper bed): sets the stability limit of holding u (hold_stability_limit)
    min_eigenvalue: float = field(default=PACKED_BED_MIN_EIGENVALUE, init=False)

    def __post_init__(self):
        for name, options in (("kernel", KERNELS), ("solve", SOLVES), ("zones", ZONE_SETTINGS),
                              ("operator", OPERATORS), ("wall", WALLS),
                              ("evaluation", EVALUATIONS)):
            check_choice(f"Stokeslet disturbance: {name}", getattr(self, name), options)
        if not 0 <= self.tolerance < 1:
            raise ValueError(f"Stokeslet disturbance: tolerance = {self.tolerance} must be in [0, 1)")
        if not 0 <= self.fmm_precision < 1:
            raise ValueError(f"Stokeslet disturbance: fmm_precision = {self.fmm_precision} must "
                             f"be in [0, 1)")
        if self.evaluation in ("single", "fmm") and (self.wall != "mirror" or self.operator == "dense"):
            raise ValueError(f"Stokeslet disturbance: evaluation = \"{self.evaluation}\" sums the "
                             f"mirror wall's images without a dense W; it cannot serve "
                             f"{'wall = ' + repr(self.wall) if self.wall != 'mirror' else 'operator = dense'}:"
                             f" use evaluation = \"direct\" (or \"auto\")")
        self.schedule = UpdateClock(self.clock, self.interval, self.hold_tolerance, self.speed_floor)
        self._fmm = FmmSum(self.fmm_precision or FMM_SHARE * self.solve_tolerance, stokeslet_sum)
        self._single = SingleSum(stokeslet_sum)

    @classmethod
    def from_case(cls, case):
        """The source of a case's [disturbance] section (its keys are fields here); the hold
        error is relative to at least the run's settle speed."""
        return cls(**case.disturbance.to_dict(), speed_floor=case.run.settle_speed)

    @property
    def solve_tolerance(self) -> float:
        """Relative residual the self-consistent solve is converged to (-)."""
        if self.tolerance > 0:
            return self.tolerance
        return SOLVE_SHARE * self.hold_tolerance if self.schedule.adaptive else FIXED_CLOCK_TOLERANCE

    def evaluation_for(self, grains: int) -> str:
        """How the matrix-free sum over ``grains`` grains is made: "direct", "single" or
        "fmm".  "auto" with the mirror wall: single precision where its error
        (SINGLE_SUM_ERROR) is at most FMM_SHARE x the solve's tolerance, as the FMM's is, up
        to its crossover with the FMM (FMM_MIN_GRAINS_SINGLE); else the direct sum up to
        its crossover (FMM_MIN_GRAINS); the FMM above.  Blake's wall: "direct"."""
        if self.evaluation != "auto":
            return self.evaluation
        if self.wall != "mirror":
            return "direct"
        single = SINGLE_SUM_ERROR <= FMM_SHARE * self.solve_tolerance
        if grains >= (FMM_MIN_GRAINS_SINGLE if single else FMM_MIN_GRAINS):
            return "fmm"
        return "single" if single else "direct"

    def fluid_velocity(self, pos, vel, diameter, u_prev, resistance=None, impulse=None):
        """New disturbance u (N,D) m/s at the grains from their state and the held u_prev.

        (``resistance`` and ``impulse``, the grains' drag coefficients and the drag
        impulse since the last call, are part of the fluid-velocity-source
        interface; the superposition does not need them.)
        """
        t0 = time.perf_counter()
        fresh = self._older is None or self._older.shape != u_prev.shape
        dense = self.operator == "dense" or (self.operator == "auto"
                                             and self.evaluation in ("auto", "direct")
                                             and len(pos) <= DENSE_MAX_GRAINS)
        with _BLAS.limit(limits=1, user_api="blas"):
            sources = self._sources
            if not (dense and sources is not None
                    and sources.still_holds(pos, diameter, REUSE_DISPLACEMENT * float(diameter.min()))):
                single = self.solve != "lagged" and self.solve_tolerance >= SINGLE_PRECISION_TOLERANCE
                approximate = None if dense else {"direct": None, "single": self._single,
                                                  "fmm": self._fmm}[self.evaluation_for(len(pos))]
                sources = self._sources = SourceSet(pos, diameter, self.wall_y, self.zones,
                                                    self.kernel == "rpy", dense, single,
                                                    self.wall, approximate)
                self.assemblies += 1
            before = sources.matvecs
            if self.solve == "lagged":
                u = sources.apply(vel - u_prev)                           # eq. 13, literally
                self._check_lagged(sources, u, u_prev, vel)
            else:
                # warm start: linear extrapolation of the last two solutions
                guess = u_prev if fresh else 2.0 * u_prev - self._older
                u = self._solve(sources, pos, vel, guess)
        self._older = u_prev
        self.matvecs += sources.matvecs - before
        self.seconds += time.perf_counter() - t0
        self.updates += 1
        return u

    def mark(self) -> dict:
        """The solver state that a redo of the next interval must start from."""
        return {"older": None if self._older is None else self._older.copy(),
                "last_change": self._last_change, "growths": self._growths}

    def restore(self, mark: dict) -> None:
        self._older, self._last_change, self._growths = mark["older"], mark["last_change"], mark["growths"]

    #: counters and scalars that change as the source runs (to_state)
    _STATE_SCALARS = ("_excess_products", "_last_change", "_growths", "updates", "matvecs",
                      "seconds", "factorisations", "assemblies", "min_eigenvalue")

    def to_state(self) -> dict:
        """Everything that evolves (clock, warm start, LU factors, a kept dense W, counters,
        residuals), for a checkpoint that resumes bit for bit."""
        out = {name.lstrip("_"): getattr(self, name) for name in self._STATE_SCALARS}
        sources = self._sources
        out.update(schedule=self.schedule.to_state(), older=self._older,
                   factors=None if self._factors is None else self._factors.to_state(),
                   sources=None if sources is None or sources.matrix is None else sources.to_state(),
                   residuals=np.asarray(self.residuals, dtype=np.float64),
                   fmm=self._fmm.to_state(), single=self._single.to_state())
        return out

    def from_state(self, state: dict) -> None:
        """Back to ``to_state()`` (this source built from the same case).  A matrix-free
        source set is rebuilt at every update anyway, so it is not stored."""
        for name in self._STATE_SCALARS:
            setattr(self, name, state[name.lstrip("_")])
        self.schedule.from_state(state["schedule"])
        self._older = state["older"]
        self._factors = None if state["factors"] is None else Factors.from_state(state["factors"])
        self._sources = None if state["sources"] is None else SourceSet.from_state(state["sources"])
        self.residuals = np.asarray(state["residuals"], dtype=np.float64).tolist()
        for name, summed in (("fmm", self._fmm), ("single", self._single)):
            if name in state:                            # checkpoints from before the option
                summed.from_state(state[name])

    def report(self) -> dict:
        """Cost and error budget of this source for summary.json."""
        res = np.asarray(self.residuals)
        out = {"source": self.describe(), "updates": self.updates, "matvecs": self.matvecs,
               "factorisations": self.factorisations, "assemblies": self.assemblies,
               "seconds": self.seconds, "solve_tolerance": self.solve_tolerance if self.solve != "lagged" else None,
               "solve_residual_max": float(res.max()) if len(res) else None,
               "solve_residual_median": float(np.median(res)) if len(res) else None}
        out.update(self.schedule.report())
        used = [summed for summed in (self._fmm, self._single) if summed.products]
        out.update(used[0].report() if used else {"evaluation": "direct"})
        return out

    def describe(self) -> str:
        clock = (f"adaptive clock, hold tolerance {self.hold_tolerance:g}" if self.schedule.adaptive
                 else f"fixed clock {self.interval:g} s")
        wall = "" if self.wall == "mirror" else f", {self.wall} wall"
        return f"stokeslet({self.solve}, {self.kernel}, zones {self.zones}{wall}, {clock})"

    def _check_lagged(self, sources, u, u_prev, vel) -> None:
        limit = self.divergence_factor * float(np.abs(vel).max(initial=0.0)) + 1e-3
        change = float(np.abs(u - u_prev).max(initial=0.0))
        self._growths = self._growths + 1 if change > 2.0 * self._last_change > 0.0 else 0
        self._last_change = change
        if (not np.all(np.isfinite(u)) or np.abs(u).max(initial=0.0) > limit
                or (self._growths >= 2 and change > 1e-3)):
            rho = sources.spectral_radius()
            raise DisturbanceDiverged(
                f"the paper's lagged Stokeslet update u <- W (v - u) diverged at update "
                f"{self.updates}: max |u| = "
                f"{np.abs(u).max():.3g} m/s against max |v| = {np.abs(vel).max():.3g} m/s. "
                f"Its error is multiplied by -W every update and the spectral radius of W "
                f"here is about {rho:.1f} (> 1). Use [disturbance] solve = "
                f"\"self-consistent\" with kernel = \"rpy\" instead.")

    def _solve(self, sources, pos, vel, guess):
        before = sources.matvecs
        dense = sources.matrix is not None
        # dense: W v (the right-hand side) and W u0 (the first residual's) in one pass
        products = sources.apply_many(np.stack([vel, guess]) if dense else vel[None])
        rhs = products[0].ravel()
        if not np.any(rhs):
            return np.zeros(pos.shape)
        u = guess.ravel().copy()
        scale = self._residual_scale(rhs, pos.shape[1])
        if dense:
            u, res, converged = self._refine(sources, rhs, u, rhs - u - products[1].ravel(),
                                             self._preconditioner(sources), scale)
        else:
            u, res, converged = self._gmres(sources, rhs, u, None, scale)
        self._excess_products += max(0, sources.matvecs - before - FRESH_PRODUCTS)
        if not (converged and np.all(np.isfinite(u))):
            raise DisturbanceDiverged(
                f"the self-consistent Stokeslet solve (I + W) u = W v did not converge "
                f"(relative residual {res:.2g} after {sources.matvecs} products, kernel "
                f"{self.kernel!r}); with kernel \"oseen\" I + W can be indefinite at contact: "
                f"use kernel = \"rpy\"")
        self.residuals.append(res)
        return u.reshape(pos.shape)

    def _residual_scale(self, rhs, dim: int) -> float:
        """What a residual of the solve with right-hand side ``rhs`` (flat, m/s) is relative
        to: |rhs|, or speed_floor sqrt(N) when that is larger (N = rhs.size / dim grains) -- the hold error's scale
        (UpdateClock.hold_error), so that a pile at rest, whose W v is noise, is not solved
        to a relative residual of that noise."""
        return max(float(np.linalg.norm(rhs)), self.speed_floor * math.sqrt(rhs.size // dim))

    @staticmethod
    def _system(sources, u):
        """(I + W) u, flat (products summed in double precision, W as stored)."""
        return u + sources.apply(u.reshape(sources.pos.shape)).ravel()

    def _refine(self, sources, rhs, u, r, factors, scale):
        """Mixed-precision iterative refinement u <- u + A_f^-1 (rhs - A u) from u and its
        residual r; GMRES (with the same factors as preconditioner) once a step cuts the
        residual by less than REFINEMENT_CONTRACTION.  Returns u, its residual relative to
        ``scale`` (m/s, _residual_scale) and whether it converged."""
        target = self.solve_tolerance * scale
        previous = math.inf
        for step in range(REFINEMENT_STEPS):
            if step:
                r = rhs - self._system(sources, u)
            norm = np.linalg.norm(r)
            if norm <= target:
                return u, float(norm / scale), True
            if norm > REFINEMENT_CONTRACTION * previous or not math.isfinite(norm):
                break
            previous = norm
            u += factors.solve(r)
        return self._gmres(sources, rhs, u, factors, scale)

    def _gmres(self, sources, rhs, guess, factors, scale):
        """Restarted GMRES on (I + W) u = rhs from ``guess``, preconditioned by ``factors``
        (or not), to a residual of solve_tolerance x ``scale`` (m/s); u, its residual relative
        to ``scale`` and whether GMRES converged."""
        n2 = rhs.size
        last = {}

        def system(x):
            last["x"], last["ax"] = x.copy(), self._system(sources, x)
            return last["ax"]

        op = LinearOperator((n2, n2), matvec=system, dtype=np.float64)
        precondition = None if factors is None else LinearOperator((n2, n2), matvec=factors.solve,
                                                                   dtype=np.float64)
        u, info = gmres(op, rhs, x0=guess, rtol=0.0, atol=self.solve_tolerance * scale,
                        restart=GMRES_RESTART, maxiter=max(1, self.max_iterations // GMRES_RESTART),
                        M=precondition)
        # GMRES ends on the true residual rhs - A u of the u it returns: a matrix-free solve
        # reuses that product (one of ~14 an update).  A dense product costs ~0.1 ms, and the
        # factors' rent-or-buy counts products: the dense path keeps its own, so that its
        # runs (the paper's 2D scene) stay as they were, bit for bit
        reuse = sources.matrix is None and "x" in last and np.array_equal(last["x"], u)
        au = last["ax"] if reuse else self._system(sources, u)
        res = float(np.linalg.norm(rhs - au) / scale)
        return u, res, info == 0

    def _preconditioner(self, sources) -> Factors:
        """LU factors of an earlier I + W, renewed when they stopped paying (rent or buy)."""
        w = sources.matrix
        if (self._factors is None or self._factors.shape != w.shape
                or self._excess_products > FACTOR_COST_PER_UNKNOWN * w.shape[0]):
            self._factors = Factors.of(w)
            self.factorisations += 1
            self._excess_products = 0
            self.min_eigenvalue = smallest_eigenvalue(self._factors)
        return self._factors
