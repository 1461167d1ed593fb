"""Contact forces: Hertz normal + Mindlin tangential with history and Coulomb cap (eqs. 1-2),
and the options of dem.material: wet restitution and rolling resistance.

Sign conventions (2D): n points from j to i, t = z x n.  The tangential
history xi (m) is a scalar along t; the tangential force on i is F_t t and
the torque on both grains is -r F_t.

Each contact (a listed pair, or a grain and a wall) keeps HIST history entries, all zero
while the two are apart: HT the tangential displacement xi (m), HR the rolling
displacement xi_r (m), HV the normal approach speed at first touch (m/s; the wet
restitution model only).  Pair k's are hist[HIST k + HT ..] of a flat (HIST M,) array,
grain i's with wall w wall_hist[i, HIST w + HT ..] of an (N, HIST W) one (flat rather
than a (M, HIST) array: the stepping loop of dem.integrate ran 1.6 times slower with the
2-D one).

Rolling resistance (LAMMPS ``granular`` ``rolling sds``, Luding 2008) in 2D: the
relative rolling velocity v_r = R_eff (omega_i - omega_j) (m/s, along t), a scalar, so
the rolling displacement xi_r = int v_r dt needs no frame correction; the pseudo-force
F_r = -k_r xi_r - gamma_r v_r, capped at mu_r |F_n| (xi_r rescaled to the cap), gives
the torque R_eff F_r to i and -R_eff F_r to j and no force.  k_r and gamma_r are the
contact's tangential stiffness k_t delta^{1/2} and damping gamma_t delta^{1/4} (our
choice, LAMMPS leaves them to the user): the rolling mode is then no stiffer than the
sliding one, so the time step of the Hertz law is stable for it too.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from dem.material import (DAMPING_TABLE_POINTS, MAT_ALPHA, MAT_E_DRY, MAT_MU, MAT_MU_ROLL,
                          MAT_ST_C, MAT_TABLE, MAT_VISCOSITY, MAT_WET, WET_STOKES_SCALE)

#: columns of the per-pair coefficient table of :func:`pair_coefficients`: the Table 1
#: coefficients, SQN = sqrt(m_eff k_n) (gamma_n = alpha SQN), STV = the impact Stokes
#: number per m/s of approach speed (s/m), REFF = R_eff (m)
KN, KT, GN, GT, SQN, STV, REFF = range(7)

#: entries of a contact's history row (see the module docstring)
HT, HR, HV = 0, 1, 2
HIST = 3

#: approach speed (m/s) recorded for a contact that starts with no approach (St ~ 0)
TINY_APPROACH = 1e-30


@njit(cache=True, inline="always")
def contact_coefficients(r_eff, m_eff, mat):
    """Stiffness and damping of a contact of effective radius r_eff (m) and mass m_eff (kg).

    mat: :meth:`dem.material.Material.kernel_params`.  Returns (k_n, k_t, gamma_n, gamma_t)
    of Table 1: k in N m^-3/2, gamma = alpha sqrt(m_eff k) in kg s^-1 m^-1/4.
    """
    sqrt_r = math.sqrt(r_eff)
    kn = 4.0 / 3.0 * sqrt_r * mat[0]                     # Table 1
    kt = 8.0 * sqrt_r * mat[1]                           # Table 1
    alpha = mat[MAT_ALPHA]
    return kn, kt, alpha * math.sqrt(m_eff * kn), alpha * math.sqrt(m_eff * kt)


@njit(cache=True, inline="always")
def stokes_per_speed(r_eff, m_eff, mat):
    """Impact Stokes number per m/s of approach, m_eff / (6 pi mu R_eff^2) (s/m); 0 if dry."""
    mu = mat[MAT_VISCOSITY]
    return m_eff / (6.0 * math.pi * mu * r_eff * r_eff) if mu > 0.0 else 0.0


@njit(cache=True)
def pair_coefficients(pair_i, pair_j, radius, mass, fixed, mat):
    """The coefficients (columns KN .. REFF) of every listed pair, (M, 7): they depend only
    on the pair.

    Computed once per pair-list build instead of per contact and step (three
    square roots and two divisions fewer per contact).  A fixed partner has
    infinite mass, so m_eff is the mobile grain's mass.
    """
    coef = np.empty((pair_i.shape[0], 7))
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
        coef[k, SQN] = math.sqrt(m_eff * coef[k, KN])
        coef[k, STV] = stokes_per_speed(r_eff, m_eff, mat)
        coef[k, REFF] = r_eff
    return coef


@njit(cache=True, inline="always")
def wet_damping(stokes, mat):
    """Damping ratio alpha of a wet collision of impact Stokes number ``stokes``: that of
    e = e_dry exp(-WET_STOKES_SCALE / St), from the e -> alpha table of mat; at St < St_c
    (no rebound) the table's alpha at e = 0, the critical damping."""
    table = mat[MAT_TABLE:]
    if stokes < mat[MAT_ST_C] or stokes <= 0.0:
        return table[0]
    x = mat[MAT_E_DRY] * math.exp(-WET_STOKES_SCALE / stokes) * (DAMPING_TABLE_POINTS - 1)
    s = min(int(x), DAMPING_TABLE_POINTS - 2)
    f = x - s
    return table[s] * (1.0 - f) + table[s + 1] * f


@njit(cache=True, inline="always")
def normal_damping(vn, v_imp, gn, sqn, stv, mat):
    """gamma_n of a contact and its recorded approach speed v_imp (m/s, 0 before first touch,
    when it is recorded as -vn): ``gn`` with the dry law; with the wet law the alpha of its
    impact St times ``sqn``.  Returns (gamma_n, v_imp)."""
    if mat[MAT_WET] == 0.0:
        return gn, v_imp
    if v_imp == 0.0:
        v_imp = max(-vn, TINY_APPROACH)
    return wet_damping(v_imp * stv, mat) * sqn, v_imp


@njit(cache=True, inline="always")
def slider(v, xi, k, g, dt, cap):
    """Spring-dashpot-slider: force -k xi - g v with xi advanced by v dt, capped at ``cap``
    (xi then rescaled so that the spring gives the capped force).  Returns (F, new xi)."""
    xi = xi + v * dt
    f = -k * xi - g * v
    if abs(f) > cap:
        f = math.copysign(cap, f)
        xi = -(f + g * v) / k
    return f, xi


@njit(cache=True, inline="always")
def hertz_mindlin(delta, vn, vt, hist, kn, kt, gn, gt, dt, mu):
    """Normal and tangential force of one contact and its new tangential history.

    delta: overlap (m) > 0; vn, vt: normal and tangential relative velocity (m/s);
    hist: tangential displacement xi (m); kn, kt, gn, gt: the contact's
    :func:`contact_coefficients` (gn: its :func:`normal_damping`); dt (s); mu: Coulomb
    friction (-).  Returns (F_n, F_t, new_hist, k_t delta^{1/2}, gamma_t delta^{1/4}) in
    N, N, m, N/m, N s/m (the last two: the tangential spring and dashpot, which rolling
    reuses).
    """
    sd = math.sqrt(delta)
    qd = math.sqrt(sd)
    fn = kn * delta * sd - gn * qd * vn                                 # eq. 1
    k = kt * sd
    g = gt * qd
    ft, hist = slider(vt, hist, k, g, dt, mu * abs(fn))                 # eq. 2
    return fn, ft, hist, k, g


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
    mu = mat[MAT_MU]
    mu_r = mat[MAT_MU_ROLL]
    for k in range(pair_i.shape[0]):
        i = pair_i[k]
        j = pair_j[k]
        dx = pos[i, 0] - pos[j, 0]
        dy = pos[i, 1] - pos[j, 1]
        rs = radius[i] + radius[j]
        r2 = dx * dx + dy * dy
        h = HIST * k
        if r2 >= rs * rs:
            hist[h + HT] = 0.0
            hist[h + HR] = 0.0
            hist[h + HV] = 0.0
            continue
        r = math.sqrt(r2)
        nx = dx / r
        ny = dy / r
        rvx = vel[i, 0] - vel[j, 0]
        rvy = vel[i, 1] - vel[j, 1]
        vn = rvx * nx + rvy * ny
        vt = -rvx * ny + rvy * nx - (radius[i] * omega[i] + radius[j] * omega[j])
        gn, hist[h + HV] = normal_damping(vn, hist[h + HV], pair_coef[k, GN], pair_coef[k, SQN],
                                          pair_coef[k, STV], mat)
        fn, ft, hist[h + HT], k_t, g_t = hertz_mindlin(rs - r, vn, vt, hist[h + HT],
                                                       pair_coef[k, KN], pair_coef[k, KT], gn,
                                                       pair_coef[k, GT], dt, mu)
        fx = fn * nx - ft * ny
        fy = fn * ny + ft * nx
        force[i, 0] += fx
        force[i, 1] += fy
        force[j, 0] -= fx
        force[j, 1] -= fy
        torque[i] -= radius[i] * ft
        torque[j] -= radius[j] * ft
        if mu_r > 0.0:
            r_eff = pair_coef[k, REFF]
            fr, hist[h + HR] = slider(r_eff * (omega[i] - omega[j]), hist[h + HR], k_t, g_t,
                                      dt, mu_r * abs(fn))
            torque[i] += r_eff * fr
            torque[j] -= r_eff * fr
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
            h = HIST * w
            if delta <= 0.0:
                wall_hist[i, h + HT] = 0.0
                wall_hist[i, h + HR] = 0.0
                wall_hist[i, h + HV] = 0.0
                continue
            vn = vel[i, 0] * nx + vel[i, 1] * ny
            vt = -vel[i, 0] * ny + vel[i, 1] * nx - radius[i] * omega[i]
            kn, kt, gn, gt = contact_coefficients(radius[i], mass[i], mat)
            if mat[MAT_WET] != 0.0:     # a wall is a plane: R_eff = r, m_eff = m
                gn, wall_hist[i, h + HV] = normal_damping(
                    vn, wall_hist[i, h + HV], gn, math.sqrt(mass[i] * kn),
                    stokes_per_speed(radius[i], mass[i], mat), mat)
            fn, ft, wall_hist[i, h + HT], k_t, g_t = hertz_mindlin(
                delta, vn, vt, wall_hist[i, h + HT], kn, kt, gn, gt, dt, mu)
            force[i, 0] += fn * nx - ft * ny
            force[i, 1] += fn * ny + ft * nx
            torque[i] -= radius[i] * ft
            if mu_r > 0.0:
                fr, wall_hist[i, h + HR] = slider(radius[i] * omega[i], wall_hist[i, h + HR],
                                                  k_t, g_t, dt, mu_r * abs(fn))
                torque[i] += radius[i] * fr
            n_contacts[i] += 1
            n_fixed_contacts[i] += 1


@njit(cache=True)
def normal_forces(pos, vel, radius, pair_i, pair_j, pair_coef, hist, dt, mat):
    """Which listed pairs touch now, and the normal force F_n (N) of eq. 1 of each.

    Returns (touching (M,) bool, F_n (M,), zero where apart).  F_n is the force along n
    (from j to i) that add_contact_forces applies: positive pushes the grains apart; it is
    negative only while the damping of a fast separation outweighs the elastic part.
    Reads the state only (of the history, only the wet model's impact speed enters F_n).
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
        gn = normal_damping(vn, hist[HIST * k + HV], pair_coef[k, GN], pair_coef[k, SQN],
                            pair_coef[k, STV], mat)[0]
        fn[k] = hertz_mindlin(rs - r, vn, 0.0, 0.0, pair_coef[k, KN], pair_coef[k, KT], gn,
                              pair_coef[k, GT], dt, mat[MAT_MU])[0]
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
