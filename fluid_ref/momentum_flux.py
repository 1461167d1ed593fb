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
def _limited(q_uu, q_u, q_d):
    """The van Leer MUSCL face value from the far-upwind, upwind and downwind values."""
    d_u, d_d = q_u - q_uu, q_d - q_u
    if d_u * d_d <= 0.0:
        return q_u
    return q_u + d_u * d_d / (d_u + d_d)


@njit(cache=True)
def _normal(vel, f, p, t, stride, n_a):
    """u_a at the face f + t e_a (p its index along a), odd about the wall faces beyond them."""
    q = p + t
    if q < 0:
        return -vel[f + (-q - p) * stride]
    if q > n_a:
        return -vel[f + (2 * n_a - q - p) * stride]
    return vel[f + t * stride]


@njit(cache=True)
def _tangential(vel, f, p, t, stride, n_b, sign_lo, sign_hi, wall_lo, wall_hi):
    """u_a at the face f + t e_b (b != a; p its index along b), mirrored half a cell beyond
    a wall normal to b: s u + (1 - s) U_wall."""
    q = p + t
    if q < 0:
        return sign_lo * vel[f + (-1 - q - p) * stride] + (1.0 - sign_lo) * wall_lo
    if q >= n_b:
        return sign_hi * vel[f + (2 * n_b - 1 - q - p) * stride] + (1.0 - sign_hi) * wall_hi
    return vel[f + t * stride]


@njit(cache=True, parallel=True)
def explicit_terms(vel, flux, eps, div_u, n, h, dim, nu, offset, wall_sign, wall_velocity, out):
    """out <- E (see the module docstring) on every face; zero on the wall faces.

    vel, flux, out: flat face fields (m/s, m/s, m/s^2); eps, div_u: flat cell fields in C
    order over n (-, 1/s); n: cells per axis, h: spacing (m) (3 entries); nu (m^2/s);
    offset[c]: where component c starts; wall_sign[b, side]: -1 no-slip / lid, +1 free slip;
    wall_velocity[b, side, a]: the wall's velocity (m/s).
    """
    # strides[c, b]: the step in the flat field of component c along axis b; cells likewise
    strides = np.zeros((3, 3), dtype=np.int64)
    for c in range(3):
        s1 = n[1] + (1 if c == 1 else 0)
        s2 = n[2] + (1 if c == 2 else 0)
        strides[c, 0], strides[c, 1], strides[c, 2] = s1 * s2, s2, 1
    cell = np.array([n[1] * n[2], n[2], 1], dtype=np.int64)
    for a in range(dim):
        fa0 = n[0] + (1 if a == 0 else 0)
        fa1 = n[1] + (1 if a == 1 else 0)
        fa2 = n[2] + (1 if a == 2 else 0)
        sa = strides[a, a]
        for i_parallel in prange(fa0):
            i = np.int64(i_parallel)     # a signed index (uint64 + int64 would be float)
            for j in range(fa1):
                for k in range(fa2):
                    f = offset[a] + i * strides[a, 0] + j * strides[a, 1] + k
                    pa = i if a == 0 else (j if a == 1 else k)
                    if pa == 0 or pa == n[a]:
                        out[f] = 0.0
                        continue
                    c0 = i * cell[0] + j * cell[1] + k          # the cell above the face along a
                    total = 0.0
                    for b in range(dim):
                        hb = h[b]
                        if b == a:
                            for side in range(2):     # the cell between faces pa-1+side, pa+side
                                t0 = side - 1
                                u_lo = vel[f + t0 * sa]
                                u_hi = vel[f + (t0 + 1) * sa]
                                m = 0.5 * (flux[f + t0 * sa] + flux[f + (t0 + 1) * sa])
                                if m >= 0.0:
                                    q = _limited(_normal(vel, f, pa, t0 - 1, sa, n[a]), u_lo, u_hi)
                                else:
                                    q = _limited(_normal(vel, f, pa, t0 + 2, sa, n[a]), u_hi, u_lo)
                                cc = c0 + t0 * cell[a]
                                stress = nu * eps[cc] * (2.0 * (u_hi - u_lo) / hb
                                                         - (2.0 / 3.0) * div_u[cc])
                                total += (2 * side - 1) * (m * q - stress) / hb
                        else:
                            pb = i if b == 0 else (j if b == 1 else k)
                            sb = strides[a, b]
                            s_lo, s_hi = wall_sign[b, 0], wall_sign[b, 1]
                            w_lo, w_hi = wall_velocity[b, 0, a], wall_velocity[b, 1, a]
                            # component b at the face's own (i, j, k): its cell index along a is pa
                            g0 = offset[b] + i * strides[b, 0] + j * strides[b, 1] + k
                            for side in range(2):     # the edge between faces pb-1+side, pb+side
                                t0 = side - 1
                                u_lo = _tangential(vel, f, pb, t0, sb, n[b], s_lo, s_hi, w_lo, w_hi)
                                u_hi = _tangential(vel, f, pb, t0 + 1, sb, n[b], s_lo, s_hi, w_lo, w_hi)
                                # the two b faces on the edge: b-index pb + side, a-index pa-1, pa
                                g_hi = g0 + side * strides[b, b]
                                g_lo = g_hi - strides[b, a]
                                m = 0.5 * (flux[g_lo] + flux[g_hi])
                                q = 0.0
                                if m > 0.0:
                                    q = _limited(_tangential(vel, f, pb, t0 - 1, sb, n[b], s_lo, s_hi,
                                                             w_lo, w_hi), u_lo, u_hi)
                                elif m < 0.0:
                                    q = _limited(_tangential(vel, f, pb, t0 + 2, sb, n[b], s_lo, s_hi,
                                                             w_lo, w_hi), u_hi, u_lo)
                                # eps on the edge: the mean over the (up to) four cells around it
                                e_sum, e_count = 0.0, 0
                                for sbb in range(2):
                                    cb = pb + t0 + sbb
                                    if cb < 0 or cb >= n[b]:
                                        continue
                                    cc = c0 + (cb - pb) * cell[b]
                                    e_sum += eps[cc] + eps[cc - cell[a]]
                                    e_count += 2
                                shear = (u_hi - u_lo) / hb + (vel[g_hi] - vel[g_lo]) / h[a]
                                stress = nu * (e_sum / e_count) * shear
                                total += (2 * side - 1) * (m * q - stress) / hb
                    out[f] = -total
