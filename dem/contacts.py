"""Contact forces of a contact law composed of sub-models (dem.submodels): the compiled loops
over the pair list and the walls, built once per composition by :func:`contact_kernel`.

Sign conventions (2D): n points from j to i, t = z x n.  The tangential history xi (m) is a
scalar along t; the tangential force on i is F_t t and the torque on both grains is -r F_t.

Each contact (a listed pair, or a grain and a wall) keeps HIST history entries, all zero
while the two are apart, one slot per kind of sub-model that keeps one
(dem.submodels.HISTORY_SLOTS: HT the tangential displacement, HR the rolling displacement,
HV the damping's entry).  Pair k's are hist[HIST k + HT ..] of a flat (HIST M,) array, grain
i's with wall w wall_hist[i, HIST w + HT ..] of an (N, HIST W) one (flat rather than a
(M, HIST) array: the stepping loop of dem.integrate ran 1.6 times slower with the 2-D one).

The loops never see a name: :func:`contact_kernel` captures the sub-models' compiled
functions (and whether the law has a rolling model, whether each keeps history) as
constants of closures, which numba inlines and caches on disk per composition
(dem.kernel_cache).  The law's coefficients are the ``law`` argument, the tuple of the four
sub-models' coefficient vectors (dem.submodels.ContactModel.coefficients).
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Callable, NamedTuple

import numpy as np
from numba import njit

from dem.kernel_cache import composed
from dem.submodels import HIST, HISTORY_SLOTS

#: columns of the per-pair coefficient table of ``pair_coefficients``: R_eff (m), m_eff (kg),
#: the normal and tangential stiffness (the normal and tangential models' ``stiffness``) and
#: dashpots (the damping model's ``coefficient`` of each)
REFF, MEFF, KN, KT, GN, GT = range(6)
PAIR_COLUMNS = 6

#: entries of a contact's history row
HT, HR, HV = HISTORY_SLOTS["tangential"], HISTORY_SLOTS["rolling"], HISTORY_SLOTS["damping"]


class ContactKernel(NamedTuple):
    """The compiled loops of one contact law (see :func:`contact_kernel`).

    pair_coefficients(pair_i, pair_j, radius, mass, fixed, law) -> (M, PAIR_COLUMNS): the
    coefficients of every listed pair, which depend only on the pair (a fixed partner has
    infinite mass, so m_eff is the mobile grain's mass); computed once per pair-list build.
    add_contact_forces(pos, vel, omega, radius, mass, fixed, pair_i, pair_j, pair_coef, hist,
    wall_point, wall_normal, wall_hist, dt, law, force, torque, n_contacts, n_fixed_contacts):
    add every contact's force (N) and torque (N m) and count it (see compute_forces).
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


@njit(cache=True, inline="always")
def reset_grain(i, mass, fixed, gravity, ext_force, force, torque, n_contacts, n_fixed_contacts):
    """Start grain i's force (N) from gravity + external force (none on a fixed grain), zero
    its torque and contact counts."""
    n_contacts[i] = 0
    n_fixed_contacts[i] = 0
    torque[i] = 0.0
    if fixed[i] != 0:
        force[i, 0] = 0.0
        force[i, 1] = 0.0
    else:
        force[i, 0] = mass[i] * gravity[0] + ext_force[i, 0]
        force[i, 1] = mass[i] * gravity[1] + ext_force[i, 1]


@njit(cache=True, inline="always")
def _no_torque(vr, xi, k, g, dt, fn, c):
    return 0.0, xi


@lru_cache(maxsize=None)
def contact_kernel(composition: tuple) -> ContactKernel:
    """The compiled loops of the law of ``composition``, the classes of its normal, damping,
    tangential and rolling model (None: no rolling resistance), built once per process and
    cached on disk by numba."""
    normal, damping, tangential, rolling = composition
    normal_stiffness, normal_force = normal.stiffness, normal.force
    damping_coefficient, damping_normal = damping.coefficient, damping.normal
    tangential_stiffness, tangential_force = tangential.stiffness, tangential.force
    rolls = rolling is not None
    rolling_torque = rolling.torque if rolls else _no_torque
    keeps_t = tangential.history > 0
    keeps_r = rolls and rolling.history > 0
    keeps_d = damping.history > 0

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
            hist[h + HT] = 0.0
        if keeps_r:
            hist[h + HR] = 0.0
        if keeps_d:
            hist[h + HV] = 0.0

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
            rs = radius[i] + radius[j]
            r2 = dx * dx + dy * dy
            h = HIST * k
            if r2 >= rs * rs:
                clear(hist, h)
                continue
            r = math.sqrt(r2)
            nx = dx / r
            ny = dy / r
            rvx = vel[i, 0] - vel[j, 0]
            rvy = vel[i, 1] - vel[j, 1]
            vn = rvx * nx + rvy * ny
            vt = -rvx * ny + rvy * nx - (radius[i] * omega[i] + radius[j] * omega[j])
            fe, sk, sg = normal_force(rs - r, pair_coef[k, KN], cn)
            gn, hv = damping_normal(vn, hist[h + HV], pair_coef[k, GN], pair_coef[k, REFF],
                                    pair_coef[k, MEFF], pair_coef[k, KN], cd)
            if keeps_d:
                hist[h + HV] = hv
            fn = fe - gn * sg * vn                                           # eq. 1
            k_t = pair_coef[k, KT] * sk
            g_t = pair_coef[k, GT] * sg
            ft, xi = tangential_force(vt, hist[h + HT], k_t, g_t, dt, fn, ct)   # eq. 2
            if keeps_t:
                hist[h + HT] = xi
            fx = fn * nx - ft * ny
            fy = fn * ny + ft * nx
            force[i, 0] += fx
            force[i, 1] += fy
            force[j, 0] -= fx
            force[j, 1] -= fy
            torque[i] -= radius[i] * ft
            torque[j] -= radius[j] * ft
            if rolls:
                r_eff = pair_coef[k, REFF]
                fr, xr = rolling_torque(r_eff * (omega[i] - omega[j]), hist[h + HR], k_t, g_t,
                                        dt, fn, cr)
                if keeps_r:
                    hist[h + HR] = xr
                torque[i] += r_eff * fr
                torque[j] -= r_eff * fr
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
                dist = (pos[i, 0] - wall_point[w, 0]) * nx + (pos[i, 1] - wall_point[w, 1]) * ny
                delta = radius[i] - dist
                h = HIST * w
                row = wall_hist[i]
                if delta <= 0.0:
                    clear(row, h)
                    continue
                vn = vel[i, 0] * nx + vel[i, 1] * ny
                vt = -vel[i, 0] * ny + vel[i, 1] * nx - radius[i] * omega[i]
                # a wall is a plane of infinite mass: R_eff = r, m_eff = m
                kn, kt, gn, gt = coefficients(radius[i], mass[i], law)
                fe, sk, sg = normal_force(delta, kn, cn)
                gn, hv = damping_normal(vn, row[h + HV], gn, radius[i], mass[i], kn, cd)
                if keeps_d:
                    row[h + HV] = hv
                fn = fe - gn * sg * vn
                k_t = kt * sk
                g_t = gt * sg
                ft, xi = tangential_force(vt, row[h + HT], k_t, g_t, dt, fn, ct)
                if keeps_t:
                    row[h + HT] = xi
                force[i, 0] += fn * nx - ft * ny
                force[i, 1] += fn * ny + ft * nx
                torque[i] -= radius[i] * ft
                if rolls:
                    fr, xr = rolling_torque(radius[i] * omega[i], row[h + HR], k_t, g_t, dt, fn,
                                            cr)
                    if keeps_r:
                        row[h + HR] = xr
                    torque[i] += radius[i] * fr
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
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            rs = radius[i] + radius[j]
            r2 = dx * dx + dy * dy
            if r2 >= rs * rs:
                continue
            r = math.sqrt(r2)
            vn = (vel[i, 0] - vel[j, 0]) * (dx / r) + (vel[i, 1] - vel[j, 1]) * (dy / r)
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

    return ContactKernel(pair_coefficients, add_contact_forces, normal_forces, compute_forces)
