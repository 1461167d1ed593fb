"""Neighbour disturbance at finite Reynolds number: the Oseenlet superposition.

Each source grain j moving through its fluid with slip q_j = v_j - u_j acts on the fluid
with the force F_j = 3 pi mu d q_j (the strength of eq. 13).  At a grain Reynolds number of
~120 the far field of such a force is not the Stokeslet but Oseen's (1910) linearisation
about the slip: the Oseen tensor (the "Oseenlet").  With the free stream past the grain
e_j = -q_j/|q_j| (the fluid relative to it), k_j = |q_j| / (2 nu) and, for a receiver at
r = x_i - x_j, s = k_j (|r| - r.e_j) (zero on the wake axis, trailing the grain), it is

    u_i = (1/mu) (delta chi - grad grad psi) F_j,
    chi = exp(-s) / (4 pi r),   psi = Ein(s) / (8 pi k),   Ein(s) = int_0^s (1 - e^-t)/t dt

(Oseen 1910; Lamb, Hydrodynamics 6th ed. 1932, sect. 342; Pozrikidis, Introduction to
Theoretical and Computational Fluid Dynamics, 2nd ed. 2011, sect. 6.17): chi solves
(lap - 2k d/dx) chi = -delta and lap psi = chi, so that u is divergence-free and satisfies
Oseen's equation with the Stokeslet's pressure.  Worked out, with E = 1 - exp(-s),
n = r/|r| - e and the scaled kernel K = 3 pi mu d x (the above)/|F| of eq. 13:

    K = (3d/8) [ (2 e^-s - E/s)/r I + (E/s)/r^3 r r^T + k C(s) n n^T ],
    C(s) = (1 - (1 + s) e^-s) / s^2                                            (eq. O1)

Its limits: k -> 0 gives eq. 14's Stokeslet 3d/(8r) (I + r_hat r_hat) (the error is
O(k r)); on the wake axis (s = 0) it equals the Stokeslet at any k, 3d/(4r) along the
slip; outside the wake (s >> 1) it is the potential flow of a point source of volume flux
F/(rho |q|) = 3 pi nu d, |K| -> 3d/(2 r s), plus the wake's inflow of the same flux
(tests/test_oseenlet.py checks both fluxes, the divergence and the limits).

Short range ([disturbance] kernel): "oseen" is the bare point-force tensor (eq. O1), "rpy"
adds the Rotne-Prager-Yamakawa kernel's finite-size part, K_rpy - K_stokeslet (the Faxen
terms, d^3/(8 r^3) at most for r >= d), which keeps K finite for overlapping grains
(K -> I + O(k d) at r -> 0) and makes the Re -> 0 limit the project's RPY kernel exactly.
At the scene's Re ~ 120 neither is the real near wake (docs/oseenlet.md).

The plane scene evaluates the 3D tensor in the plane (dz = 0), as eq. 14 is.  Mirror
images (appendix A, the zones of Table 6: disturbance.zone_members) have the strength
-q_j at the reflected position with the reflected stream, so that their wakes are the
reflection of the grains'.

Coupling ([disturbance] solve): "self-consistent" (default) solves (I + W) u = W v by GMRES
over the cut-off sum; with each kernel following its grain's velocity ([drag]
reynolds_velocity = "particle", eq. 7's convention) W does not depend on u and the system is
linear.  "lagged" is eq. 13 literally, u <- sum_j K(v_j) (v_j - u_j) of the held u: one sum
an update, but W's wake chains are far from normal and it went unstable on the 10^4-grain
bed (docs/oseenlet.md).  Each kernel's Reynolds number is floored at min_reynolds: near rest
the kernel would turn Stokes-long (W's spectral radius 40 at Re 0.1, 0.45 at Re 60).

Cut-off: the pairs whose kernel is below ``cutoff_tolerance`` x (the self term 1) are
dropped, tolerance_j = cutoff_tolerance x max(1, speed_floor/|U_j|) for a slow source (U_j
the velocity that sets the source's stream, so that W does not depend on the strengths).
From |K_oseenlet| <= 3d/(8r) min(2, 4/s) (|K| <= (3d/8r) G(s), G <= min(2, 4/s)) and
|K_rpy - K_stokeslet| <= d^3/(8 r^3) (r >= d), every pair outside the rectangle

    -w <= r.e <= L,  |r x e| <= w,   L = 3d/(4 tau),  w = sqrt(3d/(k tau)),
    and the square |r| <= R_F = d (1/(8 tau_F))^(1/3) (kernel "rpy": tau = tau_F = tol_j/2)

has |K| <= tol_j, so that dropping it errs by at most tol_j |q_j| at the receiver.  The
rectangle (the wake and the upstream disc of radius sqrt(3d/(2 k tau)) < w) is rasterised
over a cell list of the receivers; every pair in a visited cell is summed exactly.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

from dem.registry import check_choice
from scipy.sparse.linalg import LinearOperator, gmres

from hybrid.forces.disturbance import (GMRES_RESTART, KERNELS, SOLVES, ZONE_SETTINGS,
                                       DisturbanceDiverged, zone_members)
from hybrid.forces.drag import REYNOLDS_VELOCITIES
from hybrid.forces.rpy import far_excess, near_excess
from hybrid.forces.source import FLUID_VELOCITY_SOURCES
from hybrid.forces.update_clock import UpdateClock

#: below this s the wake functions E/s and C(s) are summed as series (their direct forms
#: lose digits to cancellation, C's as eps/s^2: 6e-13 here); the series' first neglected
#: terms are s^5/720 and s^5/840, below 5e-12 here
SERIES_BELOW = 2e-2
#: _exp_neg's argument is clamped here: exp(-40) = 4e-18
EXP_CLAMP = 40.0
#: n! for n = 0..11 (_exp_neg's Taylor coefficients)
_FACTORIALS = np.array([math.factorial(n) for n in range(12)], dtype=np.float64)
#: default cut-off tolerance: the largest kernel of a dropped pair, relative to the self
#: term (docs/oseenlet.md: its measured error on the released wide bed and its cost)
CUTOFF_TOLERANCE = 1e-2
#: the cut-off's tolerance above which the finite-size square R_F would be inside a grain
#: (R_F >= d needs tau_F <= 1/8)
MAX_CUTOFF_TOLERANCE = 0.25
#: the floor of each kernel's Reynolds number |v| d / nu in a run ([oseenlet] min_reynolds).
#: Near rest (the release instant, grains stopped in the pile) the kernel tends to the
#: Stokeslet, whose lagged update diverges on a packed bed (docs/stokeslet.md); the spectral
#: radius of the lagged update's W on the 600 central grains of the wide bed, kernel frozen at
#: a uniform fall (benchmarks/bench_oseenlet.py): Re 20: 1.40, 30: 0.98, 40: 0.73, 60: 0.45,
#: 124: 0.46.  60 keeps it below half; the paper's grains fall at Re ~ 120, so only grains
#: slower than half the terminal speed feel the floor (docs/oseenlet.md)
MIN_REYNOLDS = 60.0
#: the self-consistent solve's relative residual, as a share of the hold tolerance (1e-3 at the
#: 3 % default).  I + W is well conditioned here (eigenvalues within 0.5 of 1): on the wide bed
#: the error of u is 2-3 x the residual (residual 9e-5: error 2e-4, 8 warm-started products;
#: 1e-3: 2e-3, 5 products; 3e-3: 9e-3, 4), a tenth of the hold tolerance at this share.  (The
#: Stokeslet's share is 3e-3, for its kappa of ~260.)
SOLVE_SHARE = 0.033
#: GMRES restarts of the self-consistent solve (of GMRES_RESTART steps each) before it fails
MAX_RESTARTS = 5
#: cell size of the receivers' cell list, in (smallest) grain diameters
CELL_DIAMETERS = 2.0
#: the sources are summed in this many fixed chunks, each into its own buffer, summed in
#: order: parallel, and the same bits whatever the number of threads
CHUNKS = 16
#: a median slip this much above the largest seen renews the validity numbers (a k-d tree
#: of the grains: ~5 ms at 10^4)
VALIDITY_RENEWAL = 1.05


@njit(cache=True, fastmath=True, inline="always")
def _exp_neg(s):
    """exp(-s) for s >= 0 (-), in arithmetic that vectorises (numba's math.exp here is a scalar
    libm call, ~10 x the rest of a pair's cost): the Taylor polynomial of degree 12 of
    exp(-s/64) (error < 3e-12 for s <= EXP_CLAMP) squared six times (x 64 of the relative
    error: < 2e-10); s is clamped at EXP_CLAMP, where exp(-s) < 1e-17 is nothing beside the
    kernel's other terms (1/s)."""
    x = min(s, EXP_CLAMP) * (1.0 / 64.0)
    p = 1.0 / 479001600.0
    for n in range(11, -1, -1):
        p = 1.0 / _FACTORIALS[n] - x * p
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, fastmath=True, inline="always")
def _oseenlet_coefficients(r2, r_e, k, d, use_rpy):
    """K = a I + b r r^T + c n n^T of a source of diameter d (m) with Oseen parameter k
    (1/m) at squared distance r2 (m^2) from the receiver, r_e = r . e (m) along the source's
    free stream e, n = r/|r| - e (eq. O1; use_rpy 1.0 adds K_rpy - K_stokeslet, the
    kernels of hybrid.forces.rpy).  Returns (a (-), b (1/m^2),
    c (-), 1/|r| (1/m)); a source at the receiver (r = 0) gives zeros.  Branch-free
    (selects only), one exponential."""
    live = r2 > 0.0
    r2 = r2 if live else 1.0
    inv_r = 1.0 / math.sqrt(r2)
    r = r2 * inv_r
    s = max(k * (r - r_e), 0.0)
    es = _exp_neg(s)
    ss = max(s, SERIES_BELOW)
    small = s < SERIES_BELOW
    e_s = (1.0 - s * (0.5 - s * (1.0 / 6.0 - s * (1.0 / 24.0 - s / 120.0)))) if small else \
        (1.0 - es) / ss
    cs = (0.5 - s * (1.0 / 3.0 - s * (0.125 - s * (1.0 / 30.0 - s / 144.0)))) if small else \
        (1.0 - es - ss * es) / (ss * ss)
    f = 0.375 * d * inv_r                      # the Stokeslet's 3d/(8r)
    a = f * (2.0 * es - e_s)
    b = f * e_s * inv_r * inv_r
    c = 0.375 * d * k * cs
    # RPY - Stokeslet: r >= d: 3d/(8r) (d^2/(6 r^2), -d^2/(2 r^2)); r < d: RPY's near form - 3d/(8r)
    dd = d * d * inv_r * inv_r
    da, db = near_excess(r, d, f) if r < d else far_excess(f, dd)
    a += use_rpy * da
    b += use_rpy * db * inv_r * inv_r
    a = a if live else 0.0
    b = b if live else 0.0
    c = c if live else 0.0
    return a, b, c, inv_r


@njit(cache=True)
def oseenlet_tensor(r, e, k, d, rpy=False):
    """The scaled Oseenlet K (M, 3, 3) (-) at separations r (M, 3) m from a source of diameter
    d (m), free stream e (3,) (unit) and Oseen parameter k = |q|/(2 nu) (1/m): u = K q for
    the strength q = -|q| e (eq. O1; ``rpy``: with the RPY finite-size part)."""
    out = np.zeros((r.shape[0], 3, 3))
    use_rpy = 1.0 if rpy else 0.0
    for m in range(r.shape[0]):
        r2 = r[m, 0] ** 2 + r[m, 1] ** 2 + r[m, 2] ** 2
        r_e = r[m, 0] * e[0] + r[m, 1] * e[1] + r[m, 2] * e[2]
        a, b, c, inv_r = _oseenlet_coefficients(r2, r_e, k, d, use_rpy)
        if r2 == 0.0:
            continue
        for i in range(3):
            ni = r[m, i] * inv_r - e[i]
            for j in range(3):
                nj = r[m, j] * inv_r - e[j]
                out[m, i, j] = b * r[m, i] * r[m, j] + c * ni * nj
            out[m, i, i] += a
    return out


def reach(k, tol, d, rpy: bool):
    """The rectangle that holds every pair with |K| > tol of sources with Oseen parameters
    k (S,) 1/m, tolerances tol (S,) and diameters d (S,) m (see the module docstring):
    (back, front, half_width) (S,) m along and across each source's free stream."""
    tau = 0.5 * tol if rpy else tol
    length = 0.75 * d / tau
    with np.errstate(divide="ignore"):
        width = np.minimum(np.sqrt(3.0 * d / (np.maximum(k, 0.0) * tau)), length)
    finite = d * np.cbrt(1.0 / (8.0 * tau)) if rpy else np.zeros_like(d)
    half = np.maximum(width, finite)
    return half, np.maximum(length, finite), half


@njit(cache=True)
def _cell_list(pos, origin, h, nx, ny):
    """Receivers sorted by cell: (start (nx*ny + 1,), order (N,)), cell (cx, cy) holding
    order[start[c]:start[c + 1]], c = cy * nx + cx."""
    n = pos.shape[0]
    cell = np.empty(n, np.int64)
    start = np.zeros(nx * ny + 1, np.int64)
    for i in range(n):
        cx = min(max(int((pos[i, 0] - origin[0]) / h), 0), nx - 1)
        cy = min(max(int((pos[i, 1] - origin[1]) / h), 0), ny - 1)
        cell[i] = cy * nx + cx
        start[cell[i] + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return start, order


@njit(parallel=True, fastmath=True, cache=True)
def _plane_oseenlet_sum(rx, ry, src_pos, src_q, src_e, src_k, src_d, back, front, half,
                        use_rpy, origin, h, nx, ny, start, out, pairs, mode, offsets, blk_t,
                        blk_s, blk_k):
    """out (CHUNKS, 2, N) += each source's K q at the receivers (rx, ry (N,) m, sorted by
    cell: _cell_list) in the cells its rectangle (back, front, half: m, see reach) crosses;
    pairs (CHUNKS,) counts the pair terms.  mode 1: only count them; mode 2: write each pair's
    (sorted receiver, source, (K_xx, K_xy, K_yy)) into blk_t, blk_s, blk_k from offsets[chunk]
    on (the symmetric block of K, for OseenletOperator; src_q is not read).

    Sources are split into CHUNKS fixed ranges, each summed serially into its own buffer
    (prange over the chunks), so the bits do not depend on the number of threads.  The
    rectangle is rasterised along its major axis (the coordinate e leans on most): band by
    band of cells, the minor-axis cells its strip of half-width ``half`` crosses there.
    """
    n_src = src_pos.shape[0]
    per = (n_src + CHUNKS - 1) // CHUNKS
    for chunk in prange(CHUNKS):
        acc_x = out[chunk, 0]
        acc_y = out[chunk, 1]
        count = 0
        for s in range(chunk * per, min(n_src, (chunk + 1) * per)):
            qx = src_q[s, 0]
            qy = src_q[s, 1]
            if mode == 0 and qx == 0.0 and qy == 0.0:
                continue
            ex = src_e[s, 0]
            ey = src_e[s, 1]
            k = src_k[s]
            d = src_d[s]
            w = half[s]
            sx = src_pos[s, 0]
            sy = src_pos[s, 1]
            major = 1 if abs(ey) >= abs(ex) else 0
            em = ey if major == 1 else ex
            en = ex if major == 1 else ey
            pm = sy if major == 1 else sx
            pn = sx if major == 1 else sy
            om = origin[1] if major == 1 else origin[0]
            on = origin[0] if major == 1 else origin[1]
            ncm = ny if major == 1 else nx
            ncn = nx if major == 1 else ny
            # the axis from p - back e to p + front e
            am0 = pm - back[s] * em
            am1 = pm + front[s] * em
            an0 = pn - back[s] * en
            an1 = pn + front[s] * en
            lo = min(am0, am1) - w * abs(en)
            hi = max(am0, am1) + w * abs(en)
            b0 = max(0, int(math.floor((lo - om) / h)))
            b1 = min(ncm - 1, int(math.floor((hi - om) / h)))
            nlo = min(an0, an1) - w * abs(em)
            nhi = max(an0, an1) + w * abs(em)
            slope = en / em
            spread = w / abs(em)
            for bm in range(b0, b1 + 1):
                yl = om + bm * h
                xl = an0 + (yl - am0) * slope
                xh = xl + h * slope
                a_lo = max(min(xl, xh) - spread, nlo)
                a_hi = min(max(xl, xh) + spread, nhi)
                c0 = max(0, int(math.floor((a_lo - on) / h)))
                c1 = min(ncn - 1, int(math.floor((a_hi - on) / h)))
                if c0 > c1:
                    continue
                # cells of a row are contiguous in the sorted order: one run; a column's not
                runs = 1 if major == 1 else c1 - c0 + 1
                for run in range(runs):
                    if major == 1:
                        t0 = start[bm * nx + c0]
                        t1 = start[bm * nx + c1 + 1]
                    else:
                        t0 = start[(c0 + run) * nx + bm]
                        t1 = start[(c0 + run) * nx + bm + 1]
                    if mode == 1:
                        count += t1 - t0
                        continue
                    for t in range(t0, t1):
                        dx = rx[t] - sx
                        dy = ry[t] - sy
                        a, b, cc, inv_r = _oseenlet_coefficients(dx * dx + dy * dy,
                                                                 dx * ex + dy * ey, k, d, use_rpy)
                        nxr = dx * inv_r - ex
                        nyr = dy * inv_r - ey
                        if mode == 2:
                            p = offsets[chunk] + count + t - t0
                            blk_t[p] = t
                            blk_s[p] = s
                            blk_k[p, 0] = a + b * dx * dx + cc * nxr * nxr
                            blk_k[p, 1] = b * dx * dy + cc * nxr * nyr
                            blk_k[p, 2] = a + b * dy * dy + cc * nyr * nyr
                            continue
                        proj = b * (dx * qx + dy * qy)
                        wake = cc * (nxr * qx + nyr * qy)
                        acc_x[t] += a * qx + proj * dx + wake * nxr
                        acc_y[t] += a * qy + proj * dy + wake * nyr
                    count += t1 - t0
        pairs[chunk] += count


@njit(parallel=True, fastmath=True, cache=True)
def _plane_oseenlet_all_pairs(recv_pos, src_pos, src_q, src_e, src_k, src_d, use_rpy, out):
    """out (N, 2) = sum over every source of K q: the uncut sum (cutoff_tolerance = 0)."""
    for i in prange(recv_pos.shape[0]):
        ux = 0.0
        uy = 0.0
        for s in range(src_pos.shape[0]):
            dx = recv_pos[i, 0] - src_pos[s, 0]
            dy = recv_pos[i, 1] - src_pos[s, 1]
            ex = src_e[s, 0]
            ey = src_e[s, 1]
            a, b, cc, inv_r = _oseenlet_coefficients(dx * dx + dy * dy, dx * ex + dy * ey,
                                                     src_k[s], src_d[s], use_rpy)
            qx = src_q[s, 0]
            qy = src_q[s, 1]
            nxr = dx * inv_r - ex
            nyr = dy * inv_r - ey
            proj = b * (dx * qx + dy * qy)
            wake = cc * (nxr * qx + nyr * qy)
            ux += a * qx + proj * dx + wake * nxr
            uy += a * qy + proj * dy + wake * nyr
        out[i, 0] = ux
        out[i, 1] = uy


def oseenlet_sum(pos, diameter, strength, nu, wall_y=0.0, zones="v", rpy=True,
                 tolerance=CUTOFF_TOLERANCE, speed_floor=0.0, motion=None, min_reynolds=0.0):
    """The disturbance u (N, 2) m/s at grains pos (N, 2) m of diameters (N,) m from their
    strengths q = v - u (N, 2) m/s in a fluid of kinematic viscosity nu (m^2/s): the sources
    and mirror images of Table 6 ``zones`` about y = wall_y (m), the kernel with the RPY
    finite-size part (``rpy``) or bare, pairs below ``tolerance`` (x max(1,
    speed_floor/|motion|), speed_floor m/s) dropped; tolerance 0: every pair.  motion (N, 2) m/s: each grain's
    velocity through the fluid that sets its free stream e = -motion/|motion| and its Oseen
    parameter k = |motion|/(2 nu) (default: the strength), at least min_reynolds/(2 d) (the
    kernel's Reynolds number |motion| d/nu floored: MIN_REYNOLDS).  Returns (u, pair terms
    summed)."""
    real, mirror = zone_members(pos, diameter, wall_y, zones)
    img = pos[mirror].copy()
    img[:, 1] = 2.0 * wall_y - img[:, 1]
    src_pos = np.ascontiguousarray(np.concatenate([pos[real], img]))
    q = np.concatenate([strength[real], -strength[mirror]])
    motion = strength if motion is None else motion
    through = np.linalg.norm(motion, axis=1)
    stream = -motion / np.where(through > 0.0, through, 1.0)[:, None]
    reflected = stream[mirror] * np.array([1.0, -1.0])
    src_e = np.ascontiguousarray(np.concatenate([stream[real], reflected]))
    speed = np.linalg.norm(strength, axis=1)
    src_speed = np.concatenate([speed[real], speed[mirror]])
    src_through = np.concatenate([through[real], through[mirror]])
    src_d = np.concatenate([diameter[real], diameter[mirror]])
    src_k = np.maximum(np.concatenate([through[real], through[mirror]]) / (2.0 * nu),
                       0.5 * min_reynolds / src_d)
    live = np.flatnonzero(src_speed > 0.0)                  # a grain at rest induces nothing
    src_pos, q, src_e, src_through, src_k, src_d = (a[live] for a in (src_pos, q, src_e, src_through,
                                                                       src_k, src_d))
    out = np.zeros(pos.shape)
    if len(src_d) == 0:
        return out, 0
    if tolerance == 0:
        _plane_oseenlet_all_pairs(pos, src_pos, q, src_e, src_k, src_d, float(rpy), out)
        return out, len(pos) * len(src_d)
    tol = tolerance * np.maximum(1.0, speed_floor / np.maximum(src_through, np.finfo(float).tiny))
    back, front, half = reach(src_k, tol, src_d, rpy)
    h = CELL_DIAMETERS * float(diameter.min())
    origin = pos.min(axis=0)
    nx, ny = (int(v) + 1 for v in (pos.max(axis=0) - origin) // h)
    start, order = _cell_list(pos, origin, h, nx, ny)
    acc = np.zeros((CHUNKS, 2, len(pos)))
    pairs = np.zeros(CHUNKS, np.int64)
    _plane_oseenlet_sum(pos[order, 0].copy(), pos[order, 1].copy(), src_pos, q, src_e, src_k,
                        src_d, back, front, half, float(rpy), origin, h, nx, ny, start, acc, pairs,
                        *_NO_BLOCKS)
    total = acc[0]
    for chunk in acc[1:]:
        total += chunk
    out[order] = total.T
    return out, int(pairs.sum())


#: _plane_oseenlet_sum's arguments for the modes that store no blocks (0: sum, 1: count)
_NO_BLOCKS = (0, np.zeros(CHUNKS + 1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64),
              np.zeros((0, 3)))


@njit(parallel=True, cache=True)
def _block_products(blk_t, blk_s, blk_k, offsets, q, out):
    """out (CHUNKS, 2, N) += K q over the stored pairs of each source chunk (q (S, 2) m/s the
    sources' strengths; receivers in the cell-sorted order), a chunk a thread."""
    for chunk in prange(CHUNKS):
        acc = out[chunk]
        for p in range(offsets[chunk], offsets[chunk + 1]):
            s = blk_s[p]
            t = blk_t[p]
            qx = q[s, 0]
            qy = q[s, 1]
            acc[0, t] += blk_k[p, 0] * qx + blk_k[p, 1] * qy
            acc[1, t] += blk_k[p, 1] * qx + blk_k[p, 2] * qy


class OseenletOperator:
    """W of one update: the cut-off Oseenlet sum with every kernel fixed by the grains'
    motion (N, 2) m/s, assembled once (each pair's symmetric 2 x 2 block and its indices, 40
    bytes) and applied to any strengths, for the self-consistent solve's products: a product
    then reads the stored blocks instead of evaluating the kernels again.  The arguments are
    oseenlet_sum's (a source at rest, |motion| = 0, is left out; tolerance 0: every pair)."""

    def __init__(self, pos, diameter, motion, nu, wall_y, zones, rpy, tolerance, speed_floor,
                 min_reynolds):
        real, mirror = zone_members(pos, diameter, wall_y, zones)
        through = np.linalg.norm(motion, axis=1)
        grain = np.concatenate([real, mirror])
        sign = np.concatenate([np.ones(len(real)), -np.ones(len(mirror))])
        live = np.flatnonzero(through[grain] > 0.0)
        self.grain, self.sign = grain[live], sign[live]
        img = pos[mirror].copy()
        img[:, 1] = 2.0 * wall_y - img[:, 1]
        src_pos = np.ascontiguousarray(np.concatenate([pos[real], img])[live])
        stream = -motion / np.where(through > 0.0, through, 1.0)[:, None]
        src_e = np.concatenate([stream[real], stream[mirror] * np.array([1.0, -1.0])])[live]
        src_e = np.ascontiguousarray(src_e)
        src_d = diameter[self.grain]
        src_through = through[self.grain]
        src_k = np.maximum(src_through / (2.0 * nu), 0.5 * min_reynolds / src_d)
        if tolerance > 0:
            tol = tolerance * np.maximum(1.0, speed_floor / np.maximum(src_through, np.finfo(float).tiny))
            back, front, half = reach(src_k, tol, src_d, rpy)
        else:                                    # every pair: rectangles over everything
            every = np.concatenate([pos, src_pos])
            back = front = half = np.full(len(src_d), float(np.linalg.norm(np.ptp(every, axis=0))) + 1.0)
        h = CELL_DIAMETERS * float(diameter.min())
        origin = pos.min(axis=0)
        nx, ny = (int(v) + 1 for v in (pos.max(axis=0) - origin) // h)
        start, self.order = _cell_list(pos, origin, h, nx, ny)
        rx, ry = pos[self.order, 0].copy(), pos[self.order, 1].copy()
        dummy = np.zeros((CHUNKS, 2, 0))
        counts = np.zeros(CHUNKS, np.int64)
        args = (rx, ry, src_pos, src_e, src_e, src_k, src_d, back, front, half, float(rpy),
                origin, h, nx, ny, start)
        _plane_oseenlet_sum(*args, dummy, counts, 1, *_NO_BLOCKS[1:])
        self.offsets = np.concatenate([[0], np.cumsum(counts)])
        self.blk_t = np.empty(self.offsets[-1], np.int64)
        self.blk_s = np.empty(self.offsets[-1], np.int64)
        self.blk_k = np.empty((self.offsets[-1], 2 + 1))
        _plane_oseenlet_sum(*args, dummy, np.zeros(CHUNKS, np.int64), 2, self.offsets,
                            self.blk_t, self.blk_s, self.blk_k)
        self.shape = pos.shape

    @property
    def pairs(self) -> int:
        return int(self.offsets[-1])

    def apply(self, strength):
        """W q (N, 2) m/s for the grains' strengths q (N, 2) m/s."""
        acc = np.zeros((CHUNKS, 2, self.shape[0]))
        _block_products(self.blk_t, self.blk_s, self.blk_k, self.offsets,
                        np.ascontiguousarray(self.sign[:, None] * strength[self.grain]), acc)
        total = acc[0]
        for chunk in acc[1:]:
            total += chunk
        out = np.empty(self.shape)
        out[self.order] = total.T
        return out


@FLUID_VELOCITY_SOURCES.register("oseenlet")
@dataclass
class OseenletDisturbance:
    """The Oseenlet superposition (module docstring): a fluid-velocity source, plane scene.

    nu: kinematic viscosity of the fluid (m^2/s); kernel: "rpy" (with the RPY finite-size
    part) or "oseen" (the bare Oseen tensor); reynolds_velocity: the velocity of a grain
    through the fluid that sets its stream and Reynolds number, "particle" (its velocity
    v_j: the paper's eq. 7 convention, the case's [drag] reynolds_velocity) or "relative"
    (its slip v_j - u_j); solve: "self-consistent" (GMRES on (I + W) u = W v to a relative
    residual ``tolerance``, 0: SOLVE_SHARE x hold_tolerance) or "lagged";
    zones, wall_y: the mirror images of Table 6
    (the paper's mirror wall only); clock, interval, hold_tolerance, speed_floor: the
    :class:`UpdateClock` (as the Stokeslet's); cutoff_tolerance: the largest kernel of a
    dropped pair relative to the self term (0: every pair summed); min_reynolds: the floor
    of each kernel's Reynolds number (from_case: MIN_REYNOLDS; 0: none).  divergence_factor:
    the update is declared diverged when max |u| > divergence_factor * max |v| + 1 mm/s (or
    u is not finite).
    """
    nu: float
    kernel: str = "rpy"
    reynolds_velocity: str = "particle"
    solve: str = "self-consistent"
    tolerance: float = 0.0
    zones: str = "i"
    wall_y: float = 0.0
    clock: str = "adaptive"
    interval: float = 2.5e-4
    hold_tolerance: float = 0.03
    speed_floor: float = 5e-3
    cutoff_tolerance: float = CUTOFF_TOLERANCE
    min_reynolds: float = 0.0
    divergence_factor: float = 10.0
    schedule: UpdateClock = field(init=False, repr=False)
    updates: int = field(default=0, init=False)
    seconds: float = field(default=0.0, init=False)
    #: pair terms summed, and sums made (products of W), over all updates
    pairs: int = field(default=0, init=False)
    matvecs: int = field(default=0, init=False)
    #: the validity numbers at the update with the largest median slip (validity())
    validity: dict = field(default_factory=dict, init=False)

    def __post_init__(self):
        for name, options in (("kernel", KERNELS), ("zones", ZONE_SETTINGS),
                              ("reynolds_velocity", REYNOLDS_VELOCITIES), ("solve", SOLVES)):
            check_choice(f"Oseenlet disturbance: {name}", getattr(self, name), options)
        if not self.nu > 0:
            raise ValueError(f"Oseenlet disturbance: nu = {self.nu} m^2/s must be positive")
        if not 0 <= self.cutoff_tolerance <= MAX_CUTOFF_TOLERANCE:
            raise ValueError(f"Oseenlet disturbance: cutoff_tolerance = {self.cutoff_tolerance} "
                             f"must be in [0, {MAX_CUTOFF_TOLERANCE}]")
        if self.solve == "self-consistent" and self.reynolds_velocity != "particle":
            raise ValueError("Oseenlet disturbance: solve = \"self-consistent\" needs "
                             "reynolds_velocity = \"particle\" (with the slip the kernel "
                             "depends on u and the system is not linear)")
        self.schedule = UpdateClock(self.clock, self.interval, self.hold_tolerance, self.speed_floor)

    @classmethod
    def from_case(cls, case):
        """The source of a validated case: [disturbance] kernel, zones and the clock, the
        [fluid]'s kinematic viscosity, [oseenlet] cutoff_tolerance, the run's settle speed."""
        ds, fl = case.disturbance, case.fluid
        return cls(fl.viscosity / fl.density, ds.kernel, case.drag.reynolds_velocity,
                   ds.solve, ds.tolerance, ds.zones,
                   clock=ds.clock, interval=ds.interval, hold_tolerance=ds.hold_tolerance,
                   speed_floor=case.run.settle_speed,
                   cutoff_tolerance=case.oseenlet.cutoff_tolerance,
                   min_reynolds=case.oseenlet.min_reynolds)

    def fluid_velocity(self, pos, vel, diameter, u_prev, resistance=None, impulse=None):
        """New disturbance u (N, 2) m/s from the grains' velocities and the held u_prev:
        lagged, the sum over the strengths v - u_prev; self-consistent, (I + W) u = W v with
        W the cut-off Oseenlet sum of the grains' streams (linear in u: the kernel follows v),
        by GMRES from u_prev.  (The other arguments are the fluid-velocity-source interface's.)"""
        if pos.shape[1] != 2:
            raise ValueError("the Oseenlet disturbance is written for the plane scene "
                             "([scene] dimension = 2)")
        t0 = time.perf_counter()
        motion = vel if self.reynolds_velocity == "particle" else vel - u_prev
        pairs = [0]

        def apply(q):
            out, summed = oseenlet_sum(pos, diameter, q, self.nu, self.wall_y, self.zones,
                                       self.kernel == "rpy", self.cutoff_tolerance,
                                       self.speed_floor, motion, self.min_reynolds)
            pairs[0] += summed
            self.matvecs += 1
            return out

        if self.solve == "lagged":
            u = apply(vel - u_prev)
        else:
            w = OseenletOperator(pos, diameter, motion, self.nu, self.wall_y, self.zones,
                                 self.kernel == "rpy", self.cutoff_tolerance,
                                 self.speed_floor, self.min_reynolds)

            def apply(q):                        # the stored blocks of this update's W
                self.matvecs += 1
                pairs[0] += w.pairs
                return w.apply(q)

            u = self._solve(apply, vel, u_prev)
        self._note_validity(pos, diameter, motion)
        limit = self.divergence_factor * float(np.abs(vel).max(initial=0.0)) + 1e-3
        if not np.all(np.isfinite(u)) or np.abs(u).max(initial=0.0) > limit:
            raise DisturbanceDiverged(
                f"the {self.solve} Oseenlet update diverged at update {self.updates}: max |u| = "
                f"{np.abs(u).max():.3g} m/s against max |v| = {np.abs(vel).max():.3g} m/s. "
                f"Use [disturbance] solve = \"self-consistent\" (the lagged update amplifies "
                f"the wakes' chains), or a shorter update interval.")
        self.pairs += pairs[0]
        self.updates += 1
        self.seconds += time.perf_counter() - t0
        return u

    @property
    def solve_tolerance(self) -> float:
        """Relative residual of the self-consistent solve (-): ``tolerance``, or SOLVE_SHARE x
        hold_tolerance."""
        return self.tolerance if self.tolerance > 0 else SOLVE_SHARE * self.hold_tolerance

    def _solve(self, apply, vel, guess):
        """(I + W) u = W v by restarted GMRES from ``guess``, to a residual of
        solve_tolerance x max(|W v|, speed_floor sqrt(N)) (the hold error's scale)."""
        shape = vel.shape
        rhs = apply(vel).ravel()
        scale = max(float(np.linalg.norm(rhs)), self.speed_floor * math.sqrt(shape[0]))
        op = LinearOperator((rhs.size, rhs.size), dtype=np.float64,
                            matvec=lambda x: x + apply(x.reshape(shape)).ravel())
        u, info = gmres(op, rhs, x0=guess.ravel(), rtol=0.0, atol=self.solve_tolerance * scale,
                        restart=GMRES_RESTART, maxiter=MAX_RESTARTS)
        if info != 0:
            raise DisturbanceDiverged(
                f"the self-consistent Oseenlet solve (I + W) u = W v did not converge in "
                f"{GMRES_RESTART * MAX_RESTARTS} GMRES steps at update {self.updates}")
        return u.reshape(shape)

    def _note_validity(self, pos, diameter, motion) -> None:
        """Keep the Oseen length against the spacing and the cloud (``validity``) at the
        update whose median speed through the fluid (``motion``, m/s: what sets k) of the
        moving grains is the largest so far."""
        speed = np.linalg.norm(motion, axis=1)
        moving = speed > self.speed_floor
        if moving.sum() < 2:
            return
        slip = float(np.median(speed[moving]))
        if slip <= VALIDITY_RENEWAL * self.validity.get("slip_median", 0.0):
            return
        cloud = pos[moving]
        spacing, _ = cKDTree(cloud).query(cloud, k=2)
        d = float(np.median(diameter[moving]))
        self.validity = {
            "slip_median": slip, "grain_reynolds_median": slip * d / self.nu,
            "oseen_length": self.nu / slip, "oseen_length_min": self.nu / float(speed.max()),
            "grain_spacing": float(np.median(spacing[:, 1])),
            "cloud_size": float(np.ptp(cloud, axis=0).max()),
            "diameter": d, "moving_grains": int(moving.sum()),
        }

    def mark(self) -> dict:
        """Nothing of the lagged sum's carries over a redone interval."""
        return {}

    def restore(self, mark: dict) -> None:
        pass

    _STATE_SCALARS = ("updates", "seconds", "pairs", "matvecs")

    def to_state(self) -> dict:
        """The clock, the counters and the validity numbers, for a checkpoint."""
        out = {name: getattr(self, name) for name in self._STATE_SCALARS}
        out.update(schedule=self.schedule.to_state(), validity=dict(self.validity))
        return out

    def from_state(self, state: dict) -> None:
        for name in self._STATE_SCALARS:
            setattr(self, name, state[name])
        self.schedule.from_state(state["schedule"])
        self.validity = dict(state["validity"])

    def report(self) -> dict:
        """Cost, error budget and validity of this source for summary.json: the Oseen length
        nu/|U| (m) against the grain spacing and the cloud size at the most inertial update."""
        v = dict(self.validity)
        if v:
            v["spacing_over_oseen_length"] = v["grain_spacing"] / v["oseen_length"]
            v["cloud_over_oseen_length"] = v["cloud_size"] / v["oseen_length"]
        out = {"source": self.describe(), "updates": self.updates, "seconds": self.seconds,
               "matvecs": self.matvecs, "pairs_per_update": self.pairs / max(self.updates, 1),
               "cutoff_tolerance": self.cutoff_tolerance, "validity": v}
        out.update(self.schedule.report())
        return out

    def describe(self) -> str:
        clock = (f"adaptive clock, hold tolerance {self.hold_tolerance:g}" if self.schedule.adaptive
                 else f"fixed clock {self.interval:g} s")
        return (f"oseenlet({self.solve}, {self.kernel}, Re of the {self.reynolds_velocity} velocity, "
                f"zones {self.zones}, cut-off "
                f"{self.cutoff_tolerance:g}, {clock})")
