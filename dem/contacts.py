"""Contact forces of a contact law composed of sub-models (dem.submodels): the compiled loops
over the pair list and the walls, built once per composition and dimension by
:func:`contact_kernel`.

Sign conventions: n points from j to i; the relative velocity at the contact is
v_rel = v_i - v_j - (r_i w_i + r_j w_j) x n and v_t its part in the tangent plane; the
tangential force on i is F_t (on j -F_t), the torque on both grains -r n x F_t; the rolling
pseudo-force F_r gives the torque R_eff n x F_r to i and its opposite to j.  In 2D (D = 2:
pos (N, 2), omega and torque (N,) about z) t = z x n, v_t = v_rel . t - (r_i w_i + r_j w_j)
and the tangential history xi (m) are scalars along t, F_t = F_t t and the torque on both
grains is -r F_t: the scalar slider (dem.submodels.slider).  In 3D (pos (N, 3), omega and
torque (N, 3)) xi and xi_r are 3-vectors kept in the tangent plane
(dem.submodels.slider3).  The dimension is D = pos.shape[1], a constant of the compiled loops.

Each contact (a listed pair, or a grain and a wall) keeps HIST history entries, all zero
while the two are apart (dem.submodels.history_layout(D): at HT the tangential displacement,
at HR the rolling displacement, at HV the damping's entry).  Pair k's are hist[HIST k + HT ..]
of a flat (HIST M,) array, grain i's with wall w wall_hist[i, HIST w + HT ..] of an
(N, HIST W) one (flat rather than a (M, HIST) array: the stepping loop of dem.integrate ran
1.6 times slower with the 2-D one).

The loops never see a name: :func:`contact_kernel` captures the sub-models' compiled
functions (and whether the law has a rolling model, whether each keeps history, the
dimension) as constants of closures, which numba inlines and caches on disk per composition
and dimension (dem.kernel_cache).  The law's coefficients are the ``law`` argument, the tuple
of the four sub-models' coefficient vectors (dem.submodels.ContactModel.coefficients).
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Callable, NamedTuple

import numpy as np
from numba import njit, prange

from dem.kernel_cache import composed
from dem.submodels import history_layout, slider, slider3

#: columns of the per-pair coefficient table of ``pair_coefficients``: R_eff (m), m_eff (kg),
#: the normal and tangential stiffness (the normal and tangential models' ``stiffness``) and
#: dashpots (the damping model's ``coefficient`` of each)
REFF, MEFF, KN, KT, GN, GT = range(6)
PAIR_COLUMNS = 6
#: the sides of the split pair loop (``add_contact_forces_split``), one thread each
SIDES = 2


class ContactKernel(NamedTuple):
    """The compiled loops of one contact law (see :func:`contact_kernel`).

    pair_coefficients(pair_i, pair_j, radius, mass, fixed, law) -> (M, PAIR_COLUMNS): the
    coefficients of every listed pair, which depend only on the pair (a fixed partner has
    infinite mass, so m_eff is the mobile grain's mass); computed once per pair-list build.
    add_contact_forces(P, V, W, radius, mass, fixed, pair_i, pair_j, PC, hist, wall_point,
    wall_normal, wall_motion, wall_hist, dt, law, F, T, n_contacts, n_fixed_contacts): add
    every contact's force (N) and torque (N m) and count it (see compute_forces).  P, V, W, PC,
    F, T are flat views (``a.reshape(a.size)``) of pos, vel, omega, pair_coef, force, torque:
    numba indexes a 1-D array faster than a 2-D one (dem.integrate).
    add_contact_forces_split(..., order, bounds): the same forces with the pairs taken in the
    order of dem.neighbours.split_pairs: the pairs of each of the SIDES sides at once, one
    thread each (a side's pairs touch only its own grains, so no two threads write one
    grain), then the pairs across; each grain sums its pairs in the same order whatever the
    number of threads, so the result is bit for bit that of one thread.
    reset_grain(i, body, acts, E, F, T, n_contacts, n_fixed_contacts): start grain i's force
    from its body force and external force E (``body_forces``), zero its torque and counts.
    normal_forces(pos, vel, radius, pair_i, pair_j, pair_coef, hist, law) -> (touching (M,)
    bool, F_n (M,) N): which listed pairs touch now and the normal force of each (zero where
    apart), the force along n (from j to i) that add_contact_forces applies: positive pushes
    the grains apart, negative only while the damping of a fast separation outweighs the
    elastic part.  Reads the state only.
    compute_forces(pos, vel, omega, radius, mass, fixed, gravity, ext_force, pair_i, pair_j,
    pair_coef, hist, wall_point, wall_normal, wall_motion, wall_hist, dt, law, force, torque, n_contacts,
    n_fixed_contacts): gravity + external force + all contact forces into ``force`` and
    ``torque``, and each grain's contact counts (all, and those with fixed grains or walls;
    a panel, dem.walls.Walls.motion, counts in the first only).
    """
    pair_coefficients: Callable
    add_contact_forces: Callable
    add_contact_forces_split: Callable
    normal_forces: Callable
    compute_forces: Callable
    reset_grain: Callable


@njit(cache=True)
def body_forces(mass, fixed, gravity, end):
    """Grain i's body force m g (N, flat (end D,): zero for a fixed grain) and 1.0 where an
    external force acts on it (a mobile grain), 0.0 where not, for i < end: what a step's force
    starts from (``reset_grain``)."""
    n = end
    D = gravity.shape[0]
    body = np.zeros(n * D)
    acts = np.zeros(n)
    for i in range(n):
        if fixed[i] == 0:
            acts[i] = 1.0
            for k in range(D):
                body[D * i + k] = mass[i] * gravity[k]
    return body, acts


@njit(cache=True, inline="always")
def _no_cap(fn, c):
    return 0.0


@lru_cache(maxsize=None)
def contact_kernel(composition: tuple, dimension: int = 2) -> ContactKernel:
    """The compiled loops of the law of ``composition``, the classes of its normal, damping,
    tangential and rolling model (None: no rolling resistance), for positions (N, dimension),
    built once per process and cached on disk by numba."""
    normal, damping, tangential, rolling = composition
    normal_stiffness, normal_force = normal.stiffness, normal.force
    damping_coefficient, damping_normal = damping.coefficient, damping.normal
    tangential_stiffness, tangential_cap = tangential.stiffness, tangential.cap
    rolls = rolling is not None
    rolling_cap = rolling.cap if rolls else _no_cap
    keeps_t = tangential.history > 0
    keeps_r = rolls and rolling.history > 0
    keeps_d = damping.history > 0
    HT, HR, HV, HIST = history_layout(dimension)
    D = int(dimension)
    R = 3 if D == 3 else 1              # components of a spin: about z in 2D, a vector in 3D

    @composed(inline=True)
    def reset_grain(i, body, acts, E, F, T, n_contacts, n_fixed_contacts):
        n_contacts[i] = 0
        n_fixed_contacts[i] = 0
        for c in range(R):
            T[R * i + c] = 0.0
        for c in range(D):
            F[D * i + c] = body[D * i + c] + E[D * i + c] * acts[i]

    @composed(inline=True)
    def coefficients(r_eff, m_eff, law):
        """(k_n, k_t, gamma_n, gamma_t) of a contact of effective radius and mass."""
        kn = normal_stiffness(r_eff, law[0])
        kt = tangential_stiffness(r_eff, law[2])
        return kn, kt, damping_coefficient(m_eff, kn, law[1]), damping_coefficient(m_eff, kt,
                                                                                   law[1])

    @composed
    def pair_coefficients(pair_i, pair_j, radius, mass, fixed, law):
        coef = np.empty((pair_i.shape[0], PAIR_COLUMNS))
        for k in range(pair_i.shape[0]):
            i = pair_i[k]
            j = pair_j[k]
            if fixed[j] != 0:
                m_eff = mass[i]
            elif fixed[i] != 0:
                m_eff = mass[j]
            else:
                m_eff = mass[i] * mass[j] / (mass[i] + mass[j])
            r_eff = radius[i] * radius[j] / (radius[i] + radius[j])
            coef[k, REFF] = r_eff
            coef[k, MEFF] = m_eff
            coef[k, KN], coef[k, KT], coef[k, GN], coef[k, GT] = coefficients(r_eff, m_eff, law)
        return coef

    @composed(inline=True)
    def clear(hist, h):
        """The history of a contact whose bodies are apart: zero in the slots in use."""
        if keeps_t:
            for c in range(HR - HT):
                hist[h + HT + c] = 0.0
        if keeps_r:
            for c in range(HV - HR):
                hist[h + HR + c] = 0.0
        if keeps_d:
            hist[h + HV] = 0.0

    @composed(inline=True)
    def friction_3d(sx, sy, sz, wx, wy, wz, xx, xy, xz, rx, ry, rz, nx, ny, nz, rvx, rvy, rvz,
                    vn, k_t, g_t, dt, fn, ct, cr, r_eff):
        """The tangential force (eq. 2) and the rolling torque of a 3D contact of normal n,
        relative velocity rv (v_n = rv . n), s = r_i w_i + r_j w_j, w = w_i - w_j, tangential
        and rolling displacements x and r: v_t = rv - v_n n - s x n, v_r = R_eff w x n, each
        through dem.submodels.slider3.  Returns (F_t (3), n x F_t (3), the rolling torque on i
        R_eff n x F_r (3; zero without rolling), the new x (3) and r (3)).  Scalars only: a
        compiled helper that takes the arrays made the loops 3 times slower (measured)."""
        vtx = rvx - vn * nx - (sy * nz - sz * ny)
        vty = rvy - vn * ny - (sz * nx - sx * nz)
        vtz = rvz - vn * nz - (sx * ny - sy * nx)
        fx, fy, fz, xx, xy, xz = slider3(vtx, vty, vtz, xx, xy, xz, nx, ny, nz, k_t, g_t, dt,
                                         tangential_cap(fn, ct))
        qx, qy, qz = 0.0, 0.0, 0.0
        if rolls:
            gx, gy, gz, rx, ry, rz = slider3(r_eff * (wy * nz - wz * ny),
                                             r_eff * (wz * nx - wx * nz),
                                             r_eff * (wx * ny - wy * nx), rx, ry, rz, nx, ny, nz,
                                             k_t, g_t, dt, rolling_cap(fn, cr))
            qx = r_eff * (ny * gz - nz * gy)
            qy = r_eff * (nz * gx - nx * gz)
            qz = r_eff * (nx * gy - ny * gx)
        return (fx, fy, fz, ny * fz - nz * fy, nz * fx - nx * fz, nx * fy - ny * fx, qx, qy, qz,
                xx, xy, xz, rx, ry, rz)

    @composed(inline=True)
    def keep(hist, h, xx, xy, xz, rx, ry, rz):
        """Store a 3D contact's new tangential and rolling displacements (the slots in use)."""
        if keeps_t:
            hist[h + HT] = xx
            hist[h + HT + 1] = xy
            hist[h + HT + 2] = xz
        if keeps_r:
            hist[h + HR] = rx
            hist[h + HR + 1] = ry
            hist[h + HR + 2] = rz

    @composed
    def pair_forces(P, V, W, radius, fixed, pair_i, pair_j, PC, hist, dt, law, F, T,
                    n_contacts, n_fixed_contacts, order, lo, hi):
        """Add the contact force and torque of listed pairs order[lo:hi] (order empty: pairs
        lo..hi-1) to both grains of each and count them (a pair apart: its history cleared)."""
        cn, cd, ct, cr = law
        ordered = order.shape[0] > 0
        # unsigned indices: numba checks a signed index for a negative value at every access
        # (wraparound), an unsigned one not; 23 % of the loop's time (measured, 2D)
        U1, U2, UD, U3 = np.uint64(1), np.uint64(2), np.uint64(D), np.uint64(3)
        UREFF, UMEFF, UKN, UKT, UGN, UGT = (np.uint64(REFF), np.uint64(MEFF), np.uint64(KN),
                                            np.uint64(KT), np.uint64(GN), np.uint64(GT))
        UCOLUMNS = np.uint64(PAIR_COLUMNS)
        for s in range(lo, hi):
            k = order[s] if ordered else s
            ui = np.uint64(pair_i[k])
            uj = np.uint64(pair_j[k])
            ai, aj = UD * ui, UD * uj          # the grains' first entries in P, V, F
            wi, wj = U3 * ui, U3 * uj          # and in W, T in 3D
            pk = UCOLUMNS * np.uint64(k)       # the pair's row of PC
            dx = P[ai] - P[aj]
            dy = P[ai + U1] - P[aj + U1]
            dz = 0.0
            rs = radius[ui] + radius[uj]
            r2 = dx * dx + dy * dy
            if D == 3:
                dz = P[ai + U2] - P[aj + U2]
                r2 += dz * dz
            h = HIST * k
            if r2 >= rs * rs:
                clear(hist, h)
            else:
                r = math.sqrt(r2)
                inv_r = 1.0 / r                 # one division, not D (a division costs ~ a pair)
                nx = dx * inv_r
                ny = dy * inv_r
                nz = 0.0
                rvx = V[ai] - V[aj]
                rvy = V[ai + U1] - V[aj + U1]
                rvz = 0.0
                vn = rvx * nx + rvy * ny
                if D == 3:
                    nz = dz * inv_r
                    rvz = V[ai + U2] - V[aj + U2]
                    vn += rvz * nz
                fe, sk, sg = normal_force(rs - r, PC[pk + UKN], cn)
                gn, hv = damping_normal(vn, hist[h + HV], PC[pk + UGN], PC[pk + UREFF],
                                        PC[pk + UMEFF], PC[pk + UKN], cd)
                if keeps_d:
                    hist[h + HV] = hv
                fn = fe - gn * sg * vn                                           # eq. 1
                k_t = PC[pk + UKT] * sk
                g_t = PC[pk + UGT] * sg
                if D == 3:              # a branch on a constant: numba compiles only one
                    ri = radius[ui]
                    rj = radius[uj]
                    (ftx, fty, ftz, tx, ty, tz, qx, qy, qz, xx, xy, xz, rx, ry, rz) = friction_3d(
                        ri * W[wi] + rj * W[wj], ri * W[wi + U1] + rj * W[wj + U1],
                        ri * W[wi + U2] + rj * W[wj + U2], W[wi] - W[wj],
                        W[wi + U1] - W[wj + U1], W[wi + U2] - W[wj + U2], hist[h + HT],
                        hist[h + HT + 1], hist[h + HT + 2], hist[h + HR], hist[h + HR + 1],
                        hist[h + HR + 2], nx, ny, nz, rvx, rvy, rvz, vn, k_t, g_t, dt, fn, ct, cr,
                        PC[pk + UREFF])                                      # eq. 2
                    keep(hist, h, xx, xy, xz, rx, ry, rz)
                    fx = fn * nx + ftx
                    fy = fn * ny + fty
                    fz = fn * nz + ftz
                    F[ai] += fx
                    F[ai + U1] += fy
                    F[ai + U2] += fz
                    F[aj] -= fx
                    F[aj + U1] -= fy
                    F[aj + U2] -= fz
                    T[wi] += qx - ri * tx
                    T[wi + U1] += qy - ri * ty
                    T[wi + U2] += qz - ri * tz
                    T[wj] -= qx + rj * tx
                    T[wj + U1] -= qy + rj * ty
                    T[wj + U2] -= qz + rj * tz
                else:
                    vt = -rvx * ny + rvy * nx - (radius[ui] * W[ui] + radius[uj] * W[uj])
                    ft, xi = slider(vt, hist[h + HT], k_t, g_t, dt, tangential_cap(fn, ct))  # eq. 2
                    if keeps_t:
                        hist[h + HT] = xi
                    fx = fn * nx - ft * ny
                    fy = fn * ny + ft * nx
                    F[ai] += fx
                    F[ai + U1] += fy
                    F[aj] -= fx
                    F[aj + U1] -= fy
                    T[ui] -= radius[ui] * ft
                    T[uj] -= radius[uj] * ft
                    if rolls:
                        r_eff = PC[pk + UREFF]
                        fr, xr = slider(r_eff * (W[ui] - W[uj]), hist[h + HR], k_t, g_t, dt,
                                        rolling_cap(fn, cr))
                        if keeps_r:
                            hist[h + HR] = xr
                        T[ui] += r_eff * fr
                        T[uj] -= r_eff * fr
                n_contacts[ui] += 1
                n_contacts[uj] += 1
                if fixed[uj] != 0:
                    n_fixed_contacts[ui] += 1
                if fixed[ui] != 0:
                    n_fixed_contacts[uj] += 1

    @composed
    def wall_forces(P, V, W, radius, mass, fixed, wall_point, wall_normal, wall_motion,
                    wall_hist, dt, law, F, T, n_contacts, n_fixed_contacts):
        """Add every mobile grain's contact force and torque with the walls and count them."""
        n = radius.shape[0]
        cn, cd, ct, cr = law
        for i in range(n):
            if fixed[i] != 0:
                continue
            for w in range(wall_point.shape[0]):
                nx = wall_normal[w, 0]
                ny = wall_normal[w, 1]
                nz = 0.0
                dist = (P[D * i + 0] - wall_point[w, 0]) * nx + (P[D * i + 1] - wall_point[w, 1]) * ny
                if D == 3:
                    nz = wall_normal[w, 2]
                    dist += (P[D * i + 2] - wall_point[w, 2]) * nz
                delta = radius[i] - dist
                h = HIST * w
                row = wall_hist[i]
                # a panel (dem.walls.Walls): only a grain whose centre is above it and over it
                ex = wall_motion[w, 1, 0]
                ey = wall_motion[w, 1, 1]
                ez = wall_motion[w, 1, 2] if D == 3 else 0.0
                panel = ex != 0.0 or ey != 0.0 or ez != 0.0
                if panel:
                    side = ((P[D * i + 0] - wall_motion[w, 0, 0]) * ex
                            + (P[D * i + 1] - wall_motion[w, 0, 1]) * ey)
                    if D == 3:
                        side += (P[D * i + 2] - wall_motion[w, 0, 2]) * ez
                    if side < 0.0 or dist <= 0.0:
                        delta = 0.0
                if delta <= 0.0:
                    clear(row, h)
                    continue
                # the grain's velocity relative to the wall (a panel slides along itself)
                rvx = V[D * i + 0] - wall_motion[w, 2, 0]
                rvy = V[D * i + 1] - wall_motion[w, 2, 1]
                vn = rvx * nx + rvy * ny
                rvz = 0.0
                if D == 3:
                    rvz = V[D * i + 2] - wall_motion[w, 2, 2]
                    vn += rvz * nz
                # a wall is a plane of infinite mass: R_eff = r, m_eff = m
                kn, kt, gn, gt = coefficients(radius[i], mass[i], law)
                fe, sk, sg = normal_force(delta, kn, cn)
                gn, hv = damping_normal(vn, row[h + HV], gn, radius[i], mass[i], kn, cd)
                if keeps_d:
                    row[h + HV] = hv
                fn = fe - gn * sg * vn
                k_t = kt * sk
                g_t = gt * sg
                ri = radius[i]
                if D == 3:
                    (ftx, fty, ftz, tx, ty, tz, qx, qy, qz, xx, xy, xz, rx, ry, rz) = friction_3d(
                        ri * W[3 * i + 0], ri * W[3 * i + 1], ri * W[3 * i + 2], W[3 * i + 0],
                        W[3 * i + 1], W[3 * i + 2], row[h + HT], row[h + HT + 1], row[h + HT + 2],
                        row[h + HR], row[h + HR + 1], row[h + HR + 2], nx, ny, nz, rvx,
                        rvy, rvz, vn, k_t, g_t, dt, fn, ct, cr, ri)
                    keep(row, h, xx, xy, xz, rx, ry, rz)
                    F[D * i + 0] += fn * nx + ftx
                    F[D * i + 1] += fn * ny + fty
                    F[D * i + 2] += fn * nz + ftz
                    T[3 * i + 0] += qx - ri * tx
                    T[3 * i + 1] += qy - ri * ty
                    T[3 * i + 2] += qz - ri * tz
                else:
                    vt = -rvx * ny + rvy * nx - ri * W[i]
                    ft, xi = slider(vt, row[h + HT], k_t, g_t, dt, tangential_cap(fn, ct))
                    if keeps_t:
                        row[h + HT] = xi
                    F[D * i + 0] += fn * nx - ft * ny
                    F[D * i + 1] += fn * ny + ft * nx
                    T[i] -= ri * ft
                    if rolls:
                        fr, xr = slider(ri * W[i], row[h + HR], k_t, g_t, dt,
                                        rolling_cap(fn, cr))
                        if keeps_r:
                            row[h + HR] = xr
                        T[i] += ri * fr
                n_contacts[i] += 1
                if not panel:               # a panel is not where a grain lands (T1)
                    n_fixed_contacts[i] += 1

    @composed
    def add_contact_forces(P, V, W, radius, mass, fixed, pair_i, pair_j, PC, hist, wall_point,
                           wall_normal, wall_motion, wall_hist, dt, law, F, T, n_contacts,
                           n_fixed_contacts):
        pair_forces(P, V, W, radius, fixed, pair_i, pair_j, PC, hist, dt, law, F, T, n_contacts,
                    n_fixed_contacts, pair_i[:0], 0, pair_i.shape[0])
        if wall_point.shape[0] != 0:
            wall_forces(P, V, W, radius, mass, fixed, wall_point, wall_normal, wall_motion,
                        wall_hist, dt, law, F, T, n_contacts, n_fixed_contacts)

    @composed(parallel=True)
    def add_contact_forces_split(P, V, W, radius, mass, fixed, pair_i, pair_j, PC, hist,
                                 wall_point, wall_normal, wall_motion, wall_hist, dt, law, F,
                                 T, n_contacts, n_fixed_contacts, order, bounds):
        for c in prange(SIDES):                  # each side's pairs touch its grains only
            pair_forces(P, V, W, radius, fixed, pair_i, pair_j, PC, hist, dt, law, F, T,
                        n_contacts, n_fixed_contacts, order, bounds[c], bounds[c + 1])
        pair_forces(P, V, W, radius, fixed, pair_i, pair_j, PC, hist, dt, law, F, T,
                    n_contacts, n_fixed_contacts, order, bounds[SIDES], order.shape[0])
        if wall_point.shape[0] != 0:
            wall_forces(P, V, W, radius, mass, fixed, wall_point, wall_normal, wall_motion,
                        wall_hist, dt, law, F, T, n_contacts, n_fixed_contacts)

    @composed
    def normal_forces(pos, vel, radius, pair_i, pair_j, pair_coef, hist, law):
        m = pair_i.shape[0]
        touching = np.zeros(m, np.bool_)
        fn = np.zeros(m)
        for k in range(m):
            i = pair_i[k]
            j = pair_j[k]
            r2 = 0.0
            for c in range(D):
                d = pos[i, c] - pos[j, c]
                r2 += d * d
            rs = radius[i] + radius[j]
            if r2 >= rs * rs:
                continue
            r = math.sqrt(r2)
            vn = 0.0
            for c in range(D):
                vn += (vel[i, c] - vel[j, c]) * ((pos[i, c] - pos[j, c]) / r)
            gn = damping_normal(vn, hist[HIST * k + HV], pair_coef[k, GN], pair_coef[k, REFF],
                                pair_coef[k, MEFF], pair_coef[k, KN], law[1])[0]
            fe, sk, sg = normal_force(rs - r, pair_coef[k, KN], law[0])
            fn[k] = fe - gn * sg * vn
            touching[k] = True
        return touching, fn

    @composed
    def compute_forces(pos, vel, omega, radius, mass, fixed, gravity, ext_force, pair_i,
                       pair_j, pair_coef, hist, wall_point, wall_normal, wall_motion, wall_hist, dt, law,
                       force, torque, n_contacts, n_fixed_contacts):
        F = force.reshape(force.size)
        T = torque.reshape(torque.size)
        body, acts = body_forces(mass, fixed, gravity, radius.shape[0])
        for i in range(radius.shape[0]):
            reset_grain(i, body, acts, ext_force.reshape(ext_force.size), F, T, n_contacts,
                        n_fixed_contacts)
        add_contact_forces(pos.reshape(pos.size), vel.reshape(vel.size),
                           omega.reshape(omega.size), radius, mass, fixed, pair_i, pair_j,
                           pair_coef.reshape(pair_coef.size), hist, wall_point, wall_normal,
                           wall_motion, wall_hist, dt, law, F, T, n_contacts, n_fixed_contacts)

    return ContactKernel(pair_coefficients, add_contact_forces, add_contact_forces_split,
                         normal_forces, compute_forces, reset_grain)
