"""The Oseen (eq. 14) and Rotne-Prager-Yamakawa kernels of the Stokeslet sum (eq. 13), once.

K = a I + b r r^T for a source of diameter d (m) at separation r (m) from the receiver:

* Oseen (eq. 14):         a = b r^2 = f = 3d/(8r);
* RPY (a = d/2), r >= d:  a = f (1 + d^2/(6 r^2)),  b r^2 = f (1 - d^2/(2 r^2));
* RPY, r < d:             a = 1 - 9r/(16d),          b r^2 = 3r/(16d).

The double-precision direct sum and matrix (disturbance), the FMM's near-field correction
(stokes_fmm) and the Oseenlet's finite-size part (oseenlet) call these compiled functions, so
the formulas have one home.  They are inline, so that the loops calling them vectorise, and
evaluate the expressions those three copies did in the same order, so results are bit for
bit what they were: computing both RPY forms before selecting one changes the last bits,
hence the conditional of tuples.

The single-precision sum (single_sum) keeps its own float32 form, with per-source 3d/8, 1/d
and d^2: numba types a Python float literal as float64, and this kernel built in float32
rounds differently in the last bits, which moves the 3D experiment's model-4 results (its
"auto" evaluation is the single sum).  Measured on 3000 grains: the float32 build of this
kernel takes 0.78x the time at the same checked error (5.1e-7 against 4.8e-7 of the largest
velocity); it is left for the speed work (issue 19), where the last bits may move.
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, fastmath=True, inline="always")
def near(r, d):
    """RPY's (a, b r^2) (-) for r < d (m)."""
    return 1.0 - 0.5625 * r / d, 0.1875 * r / d


@njit(cache=True, fastmath=True, inline="always")
def far(f, dd):
    """RPY's (a, b r^2) (-) for r >= d, of f = 3d/(8r) and dd = d^2/r^2 (-)."""
    return f * (1.0 + dd / 6.0), f * (1.0 - 0.5 * dd)


@njit(cache=True, fastmath=True, inline="always")
def near_excess(r, d, f):
    """RPY's near form less the Oseen tensor's (f, f), as the Oseenlet adds it (-)."""
    a, b = near(r, d)
    return a - f, b - f


@njit(cache=True, fastmath=True, inline="always")
def far_excess(f, dd):
    """RPY's far form less the Oseen tensor's (f, f), as the Oseenlet adds it (-)."""
    return f * dd / 6.0, -0.5 * f * dd


@njit(cache=True, fastmath=True, inline="always")
def coefficients(r2, d, use_rpy):
    """K = a I + b r r^T of a source of diameter d (m) at squared distance r2 (m^2) from the
    receiver, in the plane (r = (dx, dy)) or in space (r = (dx, dy, dz)): the kernels are the
    3D tensors either way.  As (a (-), b (1/m^2)); use_rpy 1.0 (RPY) or 0.0 (Oseen).

    Branch-free (selects only); a source at the receiver itself (r2 = 0) gives (0, 0).
    """
    live = r2 > 0.0
    r2 = r2 if live else 1.0
    inv_r = 1.0 / math.sqrt(r2)
    f = 0.375 * d * inv_r                       # Oseen, eq. 14: a = b r^2 = 3d/(8r)
    r = r2 * inv_r
    dd = d * d * inv_r * inv_r
    a_rpy, b_rpy = near(r, d) if r < d else far(f, dd)
    a = f + use_rpy * (a_rpy - f)
    b = f + use_rpy * (b_rpy - f)
    a = a if live else 0.0
    b = b * inv_r * inv_r if live else 0.0
    return a, b
