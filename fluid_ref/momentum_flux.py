"""The explicit momentum terms of the volume-averaged Navier–Stokes equations on a MAC grid (numba).

For every interior face of component a (wall faces stay zero) the kernel returns

    E_a = -div(m u_a) + div(eps nu (grad u + grad u^T - 2/3 div(u) I))_a        (m s^-2)

in conservative flux form over the face's control volume (the half cells either side):
m = eps_f u is the volume flux on the faces (m/s), nu the kinematic viscosity (m^2/s).

* Advection: the volume flux through a control-volume face is the mean of the two m that
  meet there (so the control volume's own continuity is the mean of its two cells'); the
  advected u_a is the upwind MUSCL value with the van Leer limiter (van Leer 1974,
  J. Comput. Phys. 14, 361): q = q_U + (1/2) psi(r) (q_D - q_U), psi(r) = (r + |r|)/(1 + |r|),
  i.e. half the harmonic mean of the two one-sided differences, zero at an extremum; second
  order where the field is smooth, no new extrema (TVD).
* Viscous stress: the full symmetric deviatoric stress, tau_aa at the cell centres,
  tau_ab on the cell edges with eps averaged over the cells that meet there.
* Values beyond a wall: the normal component is odd about its wall face, u(-1) = -u(1);
  a tangential component is mirrored half a cell beyond the wall, u_g = -u + 2 U_wall
  (no-slip; U_wall the lid velocity) or u_g = u (free slip: zero shear stress).  The normal
  velocity and so the volume flux through every wall are zero.

Arrays are flat: every component of a face field stored one after another (component c
from ``offset[c]``, C order over its face shape n + e_c); 2D runs as 3D with one cell in z
(n[2] = 1, dim = 2: no z component, no z fluxes).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def _flat(offset, n, c, i, j, k):
    """Index in a flat face field of the component-c face (i, j, k)."""
    s1 = n[1] + (1 if c == 1 else 0)
    s2 = n[2] + (1 if c == 2 else 0)
    return offset[c] + (i * s1 + j) * s2 + k


@njit(cache=True)
def _limited(q_uu, q_u, q_d):
    """The van Leer MUSCL face value from the far-upwind, upwind and downwind values."""
    d_u, d_d = q_u - q_uu, q_d - q_u
    if d_u * d_d <= 0.0:
        return q_u
    return q_u + d_u * d_d / (d_u + d_d)


@njit(cache=True)
def _normal(vel, offset, n, a, i, j, k, t):
    """u_a at the face (i, j, k) + t e_a; odd about the wall faces beyond them."""
    p = (i if a == 0 else (j if a == 1 else k)) + t
    sign = 1.0
    if p < 0:
        p, sign = -p, -1.0
    elif p > n[a]:
        p, sign = 2 * n[a] - p, -1.0
    if a == 0:
        return sign * vel[_flat(offset, n, a, p, j, k)]
    if a == 1:
        return sign * vel[_flat(offset, n, a, i, p, k)]
    return sign * vel[_flat(offset, n, a, i, j, p)]


@njit(cache=True)
def _tangential(vel, offset, n, a, b, i, j, k, t, wall_sign, wall_velocity):
    """u_a at the face (i, j, k) + t e_b (b != a); mirrored half a cell beyond a wall normal to b."""
    p = (i if b == 0 else (j if b == 1 else k)) + t
    side = -1
    if p < 0:
        p, side = -1 - p, 0
    elif p >= n[b]:
        p, side = 2 * n[b] - 1 - p, 1
    if b == 0:
        value = vel[_flat(offset, n, a, p, j, k)]
    elif b == 1:
        value = vel[_flat(offset, n, a, i, p, k)]
    else:
        value = vel[_flat(offset, n, a, i, j, p)]
    if side < 0:
        return value
    s = wall_sign[b, side]
    return s * value + (1.0 - s) * wall_velocity[b, side, a]


@njit(cache=True, parallel=True)
def explicit_terms(vel, flux, eps, div_u, n, h, dim, nu, offset, wall_sign, wall_velocity, out):
    """out <- E (see the module docstring) on every face; zero on the wall faces.

    vel, flux, out: flat face fields (m/s, m/s, m/s^2); eps, div_u: (n0, n1, n2) cell arrays
    (-, 1/s); n: cells per axis, h: spacing (m) (3 entries); nu (m^2/s); wall_sign[b, side]:
    -1 no-slip / lid, +1 free slip; wall_velocity[b, side, a]: the wall's velocity (m/s).
    """
    for a in range(dim):
        fa0 = n[0] + (1 if a == 0 else 0)
        fa1 = n[1] + (1 if a == 1 else 0)
        fa2 = n[2] + (1 if a == 2 else 0)
        ea0, ea1, ea2 = (1 if a == 0 else 0), (1 if a == 1 else 0), (1 if a == 2 else 0)
        for i_parallel in prange(fa0):
            i = np.int64(i_parallel)     # a signed index (uint64 + int64 would be float)
            for j in range(fa1):
                for k in range(fa2):
                    f = _flat(offset, n, a, i, j, k)
                    pa = i if a == 0 else (j if a == 1 else k)
                    if pa == 0 or pa == n[a]:
                        out[f] = 0.0
                        continue
                    total = 0.0
                    for b in range(dim):
                        hb = h[b]
                        if b == a:
                            for side in range(2):     # the cell between faces pa-1+side, pa+side
                                t0 = side - 1
                                u_lo = _normal(vel, offset, n, a, i, j, k, t0)
                                u_hi = _normal(vel, offset, n, a, i, j, k, t0 + 1)
                                m = 0.5 * (_normal(flux, offset, n, a, i, j, k, t0)
                                           + _normal(flux, offset, n, a, i, j, k, t0 + 1))
                                if m >= 0.0:
                                    q = _limited(_normal(vel, offset, n, a, i, j, k, t0 - 1), u_lo, u_hi)
                                else:
                                    q = _limited(_normal(vel, offset, n, a, i, j, k, t0 + 2), u_hi, u_lo)
                                ci, cj, ck = i + t0 * ea0, j + t0 * ea1, k + t0 * ea2
                                stress = nu * eps[ci, cj, ck] * (2.0 * (u_hi - u_lo) / hb
                                                                 - (2.0 / 3.0) * div_u[ci, cj, ck])
                                total += (2 * side - 1) * (m * q - stress) / hb
                        else:
                            eb0, eb1, eb2 = (1 if b == 0 else 0), (1 if b == 1 else 0), (1 if b == 2 else 0)
                            pb = i if b == 0 else (j if b == 1 else k)
                            for side in range(2):     # the edge between faces pb-1+side, pb+side
                                t0 = side - 1
                                u_lo = _tangential(vel, offset, n, a, b, i, j, k, t0, wall_sign, wall_velocity)
                                u_hi = _tangential(vel, offset, n, a, b, i, j, k, t0 + 1, wall_sign, wall_velocity)
                                # the two b faces on the edge: b-index pb + side, a-index pa-1, pa
                                bi, bj, bk = i + side * eb0, j + side * eb1, k + side * eb2
                                g_hi = _flat(offset, n, b, bi, bj, bk)
                                g_lo = _flat(offset, n, b, bi - ea0, bj - ea1, bk - ea2)
                                m = 0.5 * (flux[g_lo] + flux[g_hi])
                                q = 0.0
                                if m > 0.0:
                                    q = _limited(_tangential(vel, offset, n, a, b, i, j, k, t0 - 1,
                                                             wall_sign, wall_velocity), u_lo, u_hi)
                                elif m < 0.0:
                                    q = _limited(_tangential(vel, offset, n, a, b, i, j, k, t0 + 2,
                                                             wall_sign, wall_velocity), u_hi, u_lo)
                                # eps on the edge: the mean over the (up to) four cells around it
                                e_sum, e_count = 0.0, 0
                                for sb in range(2):
                                    cb = pb + t0 + sb
                                    if cb < 0 or cb >= n[b]:
                                        continue
                                    for sa in range(2):
                                        ci = i + (cb - pb) * eb0 - sa * ea0
                                        cj = j + (cb - pb) * eb1 - sa * ea1
                                        ck = k + (cb - pb) * eb2 - sa * ea2
                                        e_sum += eps[ci, cj, ck]
                                        e_count += 1
                                shear = (u_hi - u_lo) / hb + (vel[g_hi] - vel[g_lo]) / h[a]
                                stress = nu * (e_sum / e_count) * shear
                                total += (2 * side - 1) * (m * q - stress) / hb
                    out[f] = -total
