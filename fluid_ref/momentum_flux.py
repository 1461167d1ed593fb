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

Serial kernels: ``parallel=True`` measured 0.16 s against 0.20 s wall per call on the 3D
tank (143 x 48 x 65) on the shared 2-core machine, and doubled the compile (21 s against
13 s wall, fresh cache), which the test suite pays on every CI run.
"""
from __future__ import annotations

import numpy as np
from numba import njit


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


@njit(cache=True)
def _face_strides(n):
    """strides[c, b]: the step in the flat field of component c along axis b."""
    strides = np.zeros((3, 3), dtype=np.int64)
    for c in range(3):
        s1 = n[1] + (1 if c == 1 else 0)
        s2 = n[2] + (1 if c == 2 else 0)
        strides[c, 0], strides[c, 1], strides[c, 2] = s1 * s2, s2, 1
    return strides


@njit(cache=True)
def _control_volume_fluxes(vel, flux, eps, div_u, n, h, nu, offset, wall_sign, wall_velocity,
                           a, b, strides, work):
    """work <- F = m q - nu eps (stress) on the control-volume faces of component a normal to b:
    the cell centres (b == a; node index = cell index) or the cell edges (b != a; node index
    along a = the face index, along b = the edge index 0 .. n_b), in the node layout
    (n0 + 1, n1 + 1, n2 + 1)."""
    cell = np.array([n[1] * n[2], n[2], 1], dtype=np.int64)
    node = np.array([(n[1] + 1) * (n[2] + 1), n[2] + 1, 1], dtype=np.int64)
    lo = np.zeros(3, dtype=np.int64)
    hi = n.copy()                          # node ranges [lo, hi) per axis
    if b == a:
        pass                               # the cells
    else:
        lo[a], hi[a] = 1, n[a]             # the interior faces of a
        hi[b] = n[b] + 1                   # every edge along b
    sa, sb = strides[a, a], strides[a, b]
    s_lo, s_hi = wall_sign[b, 0], wall_sign[b, 1]
    w_lo, w_hi = wall_velocity[b, 0, a], wall_velocity[b, 1, a]
    for i in range(lo[0], hi[0]):
        for j in range(lo[1], hi[1]):
            for k in range(lo[2], hi[2]):
                w = i * node[0] + j * node[1] + k
                # the component-a face with the node's indices (along b possibly one past the last)
                f = offset[a] + i * strides[a, 0] + j * strides[a, 1] + k * strides[a, 2]
                if b == a:                 # the cell between faces f and f + e_a
                    pa = i if a == 0 else (j if a == 1 else k)
                    u_lo, u_hi = vel[f], vel[f + sa]
                    m = 0.5 * (flux[f] + flux[f + sa])
                    if m >= 0.0:
                        q = _limited(_normal(vel, f, pa, -1, sa, n[a]), u_lo, u_hi)
                    else:
                        q = _limited(_normal(vel, f, pa, 2, sa, n[a]), u_hi, u_lo)
                    cc = i * cell[0] + j * cell[1] + k
                    stress = nu * eps[cc] * (2.0 * (u_hi - u_lo) / h[a] - (2.0 / 3.0) * div_u[cc])
                    work[w] = m * q - stress
                else:                      # the edge between faces f - e_b and f
                    e = i if b == 0 else (j if b == 1 else k)
                    u_lo = _tangential(vel, f, e, -1, sb, n[b], s_lo, s_hi, w_lo, w_hi)
                    u_hi = _tangential(vel, f, e, 0, sb, n[b], s_lo, s_hi, w_lo, w_hi)
                    # the two b faces on the edge: b-index e, a-index pa - 1 and pa
                    g_hi = offset[b] + i * strides[b, 0] + j * strides[b, 1] + k * strides[b, 2]
                    g_lo = g_hi - strides[b, a]
                    m = 0.5 * (flux[g_lo] + flux[g_hi])
                    q = 0.0
                    if m > 0.0:
                        q = _limited(_tangential(vel, f, e, -2, sb, n[b], s_lo, s_hi, w_lo, w_hi),
                                     u_lo, u_hi)
                    elif m < 0.0:
                        q = _limited(_tangential(vel, f, e, 1, sb, n[b], s_lo, s_hi, w_lo, w_hi),
                                     u_hi, u_lo)
                    # eps on the edge: the mean over the (up to) four cells around it
                    e_sum, e_count = 0.0, 0
                    for cb in range(e - 1, e + 1):
                        if cb < 0 or cb >= n[b]:
                            continue
                        cc = (i * cell[0] + j * cell[1] + k) + (cb - e) * cell[b]
                        e_sum += eps[cc] + eps[cc - cell[a]]
                        e_count += 2
                    shear = (u_hi - u_lo) / h[b] + (vel[g_hi] - vel[g_lo]) / h[a]
                    work[w] = m * q - nu * (e_sum / e_count) * shear


@njit(cache=True)
def _add_divergence(n, h, offset, a, b, strides, work, out):
    """out_a -= (F_hi - F_lo) / h_b on the interior faces of component a."""
    node = np.array([(n[1] + 1) * (n[2] + 1), n[2] + 1, 1], dtype=np.int64)
    shape = n.copy()
    shape[a] += 1
    # F_hi of face f: the cell above (b == a: node index pa) or the edge above (node pb + 1);
    # F_lo: the cell below (node pa - 1) or the edge below (node pb)
    step_hi = node[b] if b != a else 0
    step_lo = -node[a] if b == a else 0
    lo = np.zeros(3, dtype=np.int64)
    lo[a] = 1
    hi = shape.copy()
    hi[a] = n[a]
    for i in range(lo[0], hi[0]):
        for j in range(lo[1], hi[1]):
            for k in range(lo[2], hi[2]):
                w = i * node[0] + j * node[1] + k
                f = offset[a] + i * strides[a, 0] + j * strides[a, 1] + k * strides[a, 2]
                out[f] -= (work[w + step_hi] - work[w + step_lo]) / h[b]


def explicit_terms(vel, flux, eps, div_u, n, h, dim, nu, offset, wall_sign, wall_velocity, out):
    """out <- E (see the module docstring) on every face; zero on the wall faces.

    vel, flux, out: flat face fields (m/s, m/s, m/s^2); eps, div_u: flat cell fields in C
    order over n (-, 1/s); n: cells per axis, h: spacing (m) (3 entries, int64 / float);
    nu (m^2/s); offset[c]: where component c starts; wall_sign[b, side]: -1 no-slip / lid,
    +1 free slip; wall_velocity[b, side, a]: the wall's velocity (m/s).  Each control-volume
    face flux is computed once (``_control_volume_fluxes``) and differenced onto the faces.
    """
    strides = _face_strides(n)
    work = np.empty(int(np.prod(n + 1)))
    out[:] = 0.0
    for a in range(dim):
        for b in range(dim):
            _control_volume_fluxes(vel, flux, eps, div_u, n, h, nu, offset, wall_sign,
                                   wall_velocity, a, b, strides, work)
            _add_divergence(n, h, offset, a, b, strides, work, out)
