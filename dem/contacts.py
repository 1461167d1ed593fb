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
from numba import njit

from dem.kernel_cache import composed
from dem.submodels import history_layout, slider, slider3

#: columns of the per-pair coefficient table of ``pair_coefficients``: R_eff (m), m_eff (kg),
#: the normal and tangential stiffness (the normal and tangential models' ``stiffness``) and
#: dashpots (the damping model's ``coefficient`` of each)
REFF, MEFF, KN, KT, GN, GT = range(6)
PAIR_COLUMNS = 6


class ContactKernel(NamedTuple):
    """The compiled loops of one contact law (see :func:`contact_kernel`).

    pair_coefficients(pair_i, pair_j, radius, mass, fixed, law) -> (M, PAIR_COLUMNS): the
    coefficients of every listed pair, which depend only on the pair (a fixed partner has
    infinite mass, so m_eff is the mobile grain's mass); computed once per pair-list build.
    add_contact_forces(pos, vel, omega, radius, mass, fixed, pair_i, pair_j, pair_coef, hist,
    wall_point, wall_normal, wall_hist, dt, law, force, torque, n_contacts, n_fixed_contacts):
    add every contact's force (N) and torque (N m) and count it (see compute_forces).
    reset_grain(i, mass, fixed, gravity, ext_force, force, torque, n_contacts,
    n_fixed_contacts): start grain i's force from its body forces, zero its torque and counts.
    normal_forces(pos, vel, radius, pair_i, pair_j, pair_coef, hist, law) -> (touching (M,)
    bool, F_n (M,) N): which listed pairs touch now and the normal force of each (zero where
    apart), the force along n (from j to i) that add_contact_forces applies: positive pushes
    the grains apart, negative only while the damping of a fast separation outweighs the
    elastic part.  Reads the state only.
    compute_forces(pos, vel, omega, radius, mass, fixed, gravity, ext_force, pair_i, pair_j,
    pair_coef, hist, wall_point, wall_normal, wall_hist, dt, law, force, torque, n_contacts,
    n_fixed_contacts): gravity + external force + all contact forces into ``force`` and
    ``torque``, and each grain's contact counts (all, and those with fixed grains or walls).
    """
    pair_coefficients: Callable
    add_contact_forces: Callable
    normal_forces: Callable
    compute_forces: Callable
    reset_grain: Callable


@njit(cache=True, inline="always")
def _zero_torque_2d(torque, i):
    torque[i] = 0.0


@njit(cache=True, inline="always")
def _zero_torque_3d(torque, i):
    torque[i, 0] = 0.0
    torque[i, 1] = 0.0
    torque[i, 2] = 0.0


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
    zero_torque = _zero_torque_3d if D == 3 else _zero_torque_2d

    @composed(inline=True)
    def reset_grain(i, mass, fixed, gravity, ext_force, force, torque, n_contacts,
                    n_fixed_contacts):
        n_contacts[i] = 0
        n_fixed_contacts[i] = 0
        zero_torque(torque, i)
        if fixed[i] != 0:
            for c in range(D):
                force[i, c] = 0.0
        else:
            for c in range(D):
                force[i, c] = mass[i] * gravity[c] + ext_force[i, c]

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
    def friction_2d(hist, h, omega, i, j, ri, rj, r_eff, nx, ny, nz, rvx, rvy, rvz, vn, k_t,
                    g_t, dt, fn, ct, cr, torque):
        """The tangential force (eq. 2) and the rolling torque of a 2D contact of grain i with
        grain j (j < 0: a wall, ri, r_eff the grain's radius, rj 0): adds the torques, returns
        the tangential force on i (x, y, 0)."""
        s = ri * omega[i]
        wr = omega[i]
        if j >= 0:
            s = s + rj * omega[j]
            wr = wr - omega[j]
        vt = -rvx * ny + rvy * nx - s
        ft, xi = slider(vt, hist[h + HT], k_t, g_t, dt, tangential_cap(fn, ct))
        if keeps_t:
            hist[h + HT] = xi
        torque[i] -= ri * ft
        if j >= 0:
            torque[j] -= rj * ft
        if rolls:
            fr, xr = slider(r_eff * wr, hist[h + HR], k_t, g_t, dt, rolling_cap(fn, cr))
            if keeps_r:
                hist[h + HR] = xr
            torque[i] += r_eff * fr
            if j >= 0:
                torque[j] -= r_eff * fr
        return -ft * ny, ft * nx, 0.0

    @composed(inline=True)
    def friction_3d(hist, h, omega, i, j, ri, rj, r_eff, nx, ny, nz, rvx, rvy, rvz, vn, k_t,
                    g_t, dt, fn, ct, cr, torque):
        """As friction_2d in 3D: v_t = v_rel - v_n n - (r_i w_i + r_j w_j) x n, the
        tangential and rolling displacements 3-vectors (dem.submodels.slider3); returns the
        tangential force on i (x, y, z)."""
        sx = ri * omega[i, 0]
        sy = ri * omega[i, 1]
        sz = ri * omega[i, 2]
        wx = omega[i, 0]
        wy = omega[i, 1]
        wz = omega[i, 2]
        if j >= 0:
            sx += rj * omega[j, 0]
            sy += rj * omega[j, 1]
            sz += rj * omega[j, 2]
            wx -= omega[j, 0]
            wy -= omega[j, 1]
            wz -= omega[j, 2]
        vtx = rvx - vn * nx - (sy * nz - sz * ny)
        vty = rvy - vn * ny - (sz * nx - sx * nz)
        vtz = rvz - vn * nz - (sx * ny - sy * nx)
        xx, xy, xz = 0.0, 0.0, 0.0
        if keeps_t:
            xx, xy, xz = hist[h + HT], hist[h + HT + 1], hist[h + HT + 2]
        fx, fy, fz, xx, xy, xz = slider3(vtx, vty, vtz, xx, xy, xz, nx, ny, nz, k_t, g_t, dt,
                                         tangential_cap(fn, ct))
        if keeps_t:
            hist[h + HT], hist[h + HT + 1], hist[h + HT + 2] = xx, xy, xz
        tx = ny * fz - nz * fy           # n x F_t
        ty = nz * fx - nx * fz
        tz = nx * fy - ny * fx
        torque[i, 0] -= ri * tx
        torque[i, 1] -= ri * ty
        torque[i, 2] -= ri * tz
        if j >= 0:
            torque[j, 0] -= rj * tx
            torque[j, 1] -= rj * ty
            torque[j, 2] -= rj * tz
        if rolls:
            vrx = r_eff * (wy * nz - wz * ny)          # R_eff (w_i - w_j) x n
            vry = r_eff * (wz * nx - wx * nz)
            vrz = r_eff * (wx * ny - wy * nx)
            rx, ry, rz = 0.0, 0.0, 0.0
            if keeps_r:
                rx, ry, rz = hist[h + HR], hist[h + HR + 1], hist[h + HR + 2]
            gx, gy, gz, rx, ry, rz = slider3(vrx, vry, vrz, rx, ry, rz, nx, ny, nz, k_t, g_t,
                                             dt, rolling_cap(fn, cr))
            if keeps_r:
                hist[h + HR], hist[h + HR + 1], hist[h + HR + 2] = rx, ry, rz
            qx = r_eff * (ny * gz - nz * gy)           # R_eff n x F_r
            qy = r_eff * (nz * gx - nx * gz)
            qz = r_eff * (nx * gy - ny * gx)
            torque[i, 0] += qx
            torque[i, 1] += qy
            torque[i, 2] += qz
            if j >= 0:
                torque[j, 0] -= qx
                torque[j, 1] -= qy
                torque[j, 2] -= qz
        return fx, fy, fz

    friction = friction_3d if D == 3 else friction_2d

    @composed
    def add_contact_forces(pos, vel, omega, radius, mass, fixed, pair_i, pair_j, pair_coef,
                           hist, wall_point, wall_normal, wall_hist, dt, law, force, torque,
                           n_contacts, n_fixed_contacts):
        n = radius.shape[0]
        cn, cd, ct, cr = law
        for k in range(pair_i.shape[0]):
            i = pair_i[k]
            j = pair_j[k]
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            dz = 0.0
            rs = radius[i] + radius[j]
            r2 = dx * dx + dy * dy
            if D == 3:
                dz = pos[i, 2] - pos[j, 2]
                r2 += dz * dz
            h = HIST * k
            if r2 >= rs * rs:
                clear(hist, h)
                continue
            r = math.sqrt(r2)
            nx = dx / r
            ny = dy / r
            nz = dz / r
            rvx = vel[i, 0] - vel[j, 0]
            rvy = vel[i, 1] - vel[j, 1]
            rvz = 0.0
            vn = rvx * nx + rvy * ny
            if D == 3:
                rvz = vel[i, 2] - vel[j, 2]
                vn += rvz * nz
            fe, sk, sg = normal_force(rs - r, pair_coef[k, KN], cn)
            gn, hv = damping_normal(vn, hist[h + HV], pair_coef[k, GN], pair_coef[k, REFF],
                                    pair_coef[k, MEFF], pair_coef[k, KN], cd)
            if keeps_d:
                hist[h + HV] = hv
            fn = fe - gn * sg * vn                                           # eq. 1
            ftx, fty, ftz = friction(hist, h, omega, i, j, radius[i], radius[j],
                                     pair_coef[k, REFF], nx, ny, nz, rvx, rvy, rvz, vn,
                                     pair_coef[k, KT] * sk, pair_coef[k, GT] * sg, dt, fn, ct,
                                     cr, torque)                             # eq. 2
            fx = fn * nx + ftx
            fy = fn * ny + fty
            force[i, 0] += fx
            force[i, 1] += fy
            force[j, 0] -= fx
            force[j, 1] -= fy
            if D == 3:
                fz = fn * nz + ftz
                force[i, 2] += fz
                force[j, 2] -= fz
            n_contacts[i] += 1
            n_contacts[j] += 1
            if fixed[j] != 0:
                n_fixed_contacts[i] += 1
            if fixed[i] != 0:
                n_fixed_contacts[j] += 1

        if wall_point.shape[0] == 0:
            return
        for i in range(n):
            if fixed[i] != 0:
                continue
            for w in range(wall_point.shape[0]):
                nx = wall_normal[w, 0]
                ny = wall_normal[w, 1]
                nz = 0.0
                dist = (pos[i, 0] - wall_point[w, 0]) * nx + (pos[i, 1] - wall_point[w, 1]) * ny
                if D == 3:
                    nz = wall_normal[w, 2]
                    dist += (pos[i, 2] - wall_point[w, 2]) * nz
                delta = radius[i] - dist
                h = HIST * w
                row = wall_hist[i]
                if delta <= 0.0:
                    clear(row, h)
                    continue
                vn = vel[i, 0] * nx + vel[i, 1] * ny
                rvz = 0.0
                if D == 3:
                    rvz = vel[i, 2]
                    vn += rvz * nz
                # a wall is a plane of infinite mass: R_eff = r, m_eff = m
                kn, kt, gn, gt = coefficients(radius[i], mass[i], law)
                fe, sk, sg = normal_force(delta, kn, cn)
                gn, hv = damping_normal(vn, row[h + HV], gn, radius[i], mass[i], kn, cd)
                if keeps_d:
                    row[h + HV] = hv
                fn = fe - gn * sg * vn
                ftx, fty, ftz = friction(row, h, omega, i, -1, radius[i], 0.0, radius[i], nx,
                                         ny, nz, vel[i, 0], vel[i, 1], rvz, vn, kt * sk,
                                         gt * sg, dt, fn, ct, cr, torque)
                force[i, 0] += fn * nx + ftx
                force[i, 1] += fn * ny + fty
                if D == 3:
                    force[i, 2] += fn * nz + ftz
                n_contacts[i] += 1
                n_fixed_contacts[i] += 1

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
                       pair_j, pair_coef, hist, wall_point, wall_normal, wall_hist, dt, law,
                       force, torque, n_contacts, n_fixed_contacts):
        for i in range(radius.shape[0]):
            reset_grain(i, mass, fixed, gravity, ext_force, force, torque, n_contacts,
                        n_fixed_contacts)
        add_contact_forces(pos, vel, omega, radius, mass, fixed, pair_i, pair_j, pair_coef,
                           hist, wall_point, wall_normal, wall_hist, dt, law, force, torque,
                           n_contacts, n_fixed_contacts)

    return ContactKernel(pair_coefficients, add_contact_forces, normal_forces, compute_forces,
                         reset_grain)
