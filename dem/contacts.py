"""Contact forces: Hertz normal + Mindlin tangential with history and Coulomb cap (eqs. 1-2).

Sign conventions (2D): n points from j to i, t = z x n.  The tangential
history xi (m) is a scalar along t; the tangential force on i is F_t t and
the torque on both grains is -r F_t.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


#: columns of the per-pair coefficient table of :func:`pair_coefficients`
KN, KT, GN, GT = 0, 1, 2, 3


@njit(cache=True, inline="always")
def contact_coefficients(r_eff, m_eff, mat):
    """Stiffness and damping of a contact of effective radius r_eff (m) and mass m_eff (kg).

    mat = [E_eff, G_eff, alpha, mu].  Returns (k_n, k_t, gamma_n, gamma_t) of
    Table 1: k in N m^-3/2, gamma = alpha sqrt(m_eff k) in kg s^-1 m^-1/4.
    """
    sqrt_r = math.sqrt(r_eff)
    kn = 4.0 / 3.0 * sqrt_r * mat[0]                     # Table 1
    kt = 8.0 * sqrt_r * mat[1]                           # Table 1
    return kn, kt, mat[2] * math.sqrt(m_eff * kn), mat[2] * math.sqrt(m_eff * kt)


@njit(cache=True)
def pair_coefficients(pair_i, pair_j, radius, mass, fixed, mat):
    """(k_n, k_t, gamma_n, gamma_t) of every listed pair, (M, 4): they depend only on the pair.

    Computed once per pair-list build instead of per contact and step (three
    square roots and two divisions fewer per contact).  A fixed partner has
    infinite mass, so m_eff is the mobile grain's mass.
    """
    coef = np.empty((pair_i.shape[0], 4))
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
        coef[k, KN], coef[k, KT], coef[k, GN], coef[k, GT] = contact_coefficients(r_eff, m_eff, mat)
    return coef


@njit(cache=True, inline="always")
def hertz_mindlin(delta, vn, vt, hist, kn, kt, gn, gt, dt, mu):
    """Normal and tangential force of one contact and its new history.

    delta: overlap (m) > 0; vn, vt: normal and tangential relative velocity (m/s);
    hist: tangential displacement xi (m); kn, kt, gn, gt: the contact's
    :func:`contact_coefficients`; dt (s); mu: Coulomb friction (-).
    Returns (F_n, F_t, new_hist) in N, N, m.
    """
    sd = math.sqrt(delta)
    qd = math.sqrt(sd)
    fn = kn * delta * sd - gn * qd * vn                                 # eq. 1
    hist = hist + vt * dt
    gt = gt * qd
    ft = -kt * sd * hist - gt * vt                                      # eq. 2
    cap = mu * abs(fn)
    if abs(ft) > cap:
        ft = math.copysign(cap, ft)
        hist = -(ft + gt * vt) / (kt * sd)
    return fn, ft, hist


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


@njit(cache=True)
def add_contact_forces(pos, vel, omega, radius, mass, fixed, pair_i, pair_j, pair_coef, hist,
                       wall_point, wall_normal, wall_hist, dt, mat, force, torque, n_contacts,
                       n_fixed_contacts):
    """Add every contact's force (N) and torque (N m) and count it (see compute_forces)."""
    n = radius.shape[0]
    for k in range(pair_i.shape[0]):
        i = pair_i[k]
        j = pair_j[k]
        dx = pos[i, 0] - pos[j, 0]
        dy = pos[i, 1] - pos[j, 1]
        rs = radius[i] + radius[j]
        r2 = dx * dx + dy * dy
        if r2 >= rs * rs:
            hist[k] = 0.0
            continue
        r = math.sqrt(r2)
        nx = dx / r
        ny = dy / r
        rvx = vel[i, 0] - vel[j, 0]
        rvy = vel[i, 1] - vel[j, 1]
        vn = rvx * nx + rvy * ny
        vt = -rvx * ny + rvy * nx - (radius[i] * omega[i] + radius[j] * omega[j])
        fn, ft, hist[k] = hertz_mindlin(rs - r, vn, vt, hist[k], pair_coef[k, KN],
                                        pair_coef[k, KT], pair_coef[k, GN], pair_coef[k, GT],
                                        dt, mat[3])
        fx = fn * nx - ft * ny
        fy = fn * ny + ft * nx
        force[i, 0] += fx
        force[i, 1] += fy
        force[j, 0] -= fx
        force[j, 1] -= fy
        torque[i] -= radius[i] * ft
        torque[j] -= radius[j] * ft
        n_contacts[i] += 1
        n_contacts[j] += 1
        if fixed[j] != 0:
            n_fixed_contacts[i] += 1
        if fixed[i] != 0:
            n_fixed_contacts[j] += 1

    for i in range(n):
        if fixed[i] != 0:
            continue
        for w in range(wall_point.shape[0]):
            nx = wall_normal[w, 0]
            ny = wall_normal[w, 1]
            dist = (pos[i, 0] - wall_point[w, 0]) * nx + (pos[i, 1] - wall_point[w, 1]) * ny
            delta = radius[i] - dist
            if delta <= 0.0:
                wall_hist[i, w] = 0.0
                continue
            vn = vel[i, 0] * nx + vel[i, 1] * ny
            vt = -vel[i, 0] * ny + vel[i, 1] * nx - radius[i] * omega[i]
            kn, kt, gn, gt = contact_coefficients(radius[i], mass[i], mat)
            fn, ft, wall_hist[i, w] = hertz_mindlin(delta, vn, vt, wall_hist[i, w], kn, kt, gn, gt,
                                                    dt, mat[3])
            force[i, 0] += fn * nx - ft * ny
            force[i, 1] += fn * ny + ft * nx
            torque[i] -= radius[i] * ft
            n_contacts[i] += 1
            n_fixed_contacts[i] += 1


@njit(cache=True)
def normal_forces(pos, vel, radius, pair_i, pair_j, pair_coef, dt, mat):
    """Which listed pairs touch now, and the normal force F_n (N) of eq. 1 of each.

    Returns (touching (M,) bool, F_n (M,), zero where apart).  F_n is the force along n
    (from j to i) that add_contact_forces applies: positive pushes the grains apart; it is
    negative only while the damping of a fast separation outweighs the elastic part.
    Reads the state only (the tangential history does not enter F_n).
    """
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
        fn[k] = hertz_mindlin(rs - r, vn, 0.0, 0.0, pair_coef[k, KN], pair_coef[k, KT],
                              pair_coef[k, GN], pair_coef[k, GT], dt, mat[3])[0]
        touching[k] = True
    return touching, fn


@njit(cache=True)
def compute_forces(pos, vel, omega, radius, mass, fixed, gravity, ext_force,
                   pair_i, pair_j, pair_coef, hist, wall_point, wall_normal, wall_hist, dt, mat,
                   force, torque, n_contacts, n_fixed_contacts):
    """Gravity + external force + all contact forces into ``force`` (N) and ``torque`` (N m).

    ``pair_coef`` is :func:`pair_coefficients` of the pair list.  Also counts
    each grain's contacts (all, and those with fixed grains or walls).
    """
    for i in range(radius.shape[0]):
        reset_grain(i, mass, fixed, gravity, ext_force, force, torque, n_contacts,
                    n_fixed_contacts)
    add_contact_forces(pos, vel, omega, radius, mass, fixed, pair_i, pair_j, pair_coef, hist,
                       wall_point, wall_normal, wall_hist, dt, mat, force, torque, n_contacts,
                       n_fixed_contacts)
