"""Velocity-Verlet time integration with per-grain effective mass and implicit resistance.

For each mobile grain, with m* = m + added_mass (eq. 11), c = resistance and
u = ref_velocity from :class:`dem.coupling.Coupling`:

    v^{n+1/2} = v^n + dt/2 [F^n - c (v^n - u)] / m*                 (explicit)
    x^{n+1}   = x^n + dt v^{n+1/2}
    F^{n+1}   = contacts(x^{n+1}, v^{n+1/2}) + m g + force
    v^{n+1}   = [v^{n+1/2} + dt/2 (F^{n+1} + c u) / m*] / (1 + c dt / (2 m*))

The two half-kicks of the resistance together are the trapezoidal rule:
second order and stable for any c dt / m*.  Rotation is plain velocity
Verlet with the sphere's moment of inertia, I dw/dt = T (no fluid torque; a sphere's
inertia is scalar, so in 3D there is no gyroscopic term either).  Every loop runs over the
D = pos.shape[1] components (2 or 3), a constant of the compiled loops.

Each step makes two passes over the grains that move and one over the pair list: the
first half-kick, the drift, the largest displacement since the pair list was
built and the reset of F to the body forces in one pass; the contact forces;
the second half-kick.  The passes stop at the last grain that moves: the resting fixed
grains after it (the base patch) are passed by, and only those the pair list holds are
reset each step.  When, after the drift, a grain has moved more than
skin/2 since the list was built, the list is rebuilt there and then, at the
positions the forces are about to be evaluated at, so no contact is ever
missed, however fast the grains.
"""
from __future__ import annotations

from functools import lru_cache
from typing import Callable, NamedTuple

import numpy as np

from numba import njit, prange

from dem.contacts import SIDES, ContactKernel, body_forces
from dem.kernel_cache import composed
from dem.neighbours import build_pairs, carry_history, split_pairs
from dem.submodels import history_layout


@njit(cache=True)
def _step_factors(h, mass, added_mass, inertia, fixed, resistance, end):
    """Each grain's factors of a call's steps of h = dt/2 (s; the coupling held), for the
    branch-free passes of ``advance``: h / m* (s/kg; m* = m + added mass, eq. 11), h / I
    (s/(kg m^2)), the resistance c (kg/s) and 1 / (1 + c h / m*).  A fixed grain gets zeros
    and 1: the kicks leave its velocity and spin as they are.  Grains 0..end-1 only: those
    after them rest (``_moving_end``)."""
    n = end
    hm = np.zeros(n)
    hi = np.zeros(n)
    c_res = np.zeros(n)
    inv_den = np.ones(n)
    for i in range(n):
        if fixed[i] != 0:
            continue
        m = mass[i] + added_mass[i]
        hm[i] = h / m
        hi[i] = h / inertia[i]
        c_res[i] = resistance[i]
        inv_den[i] = 1.0 / (1.0 + h * resistance[i] / m)
    return hm, hi, c_res, inv_den


@njit(cache=True, inline="always")
def _clear_resting(i, D, R, F, T, n_contacts, n_fixed_contacts):
    """Zero the force, torque and counts of resting fixed grain i (flat F, T of D, R entries a
    grain) before its contacts are summed: it has no body or external force."""
    for k in range(D):
        F[D * i + k] = 0.0
    for k in range(R):
        T[R * i + k] = 0.0
    n_contacts[i] = 0
    n_fixed_contacts[i] = 0


@njit(cache=True)
def _moving_end(fixed, vel):
    """One past the last grain that moves: a mobile one or a fixed one with a velocity (a lid
    driven down, dem.bed).  The fixed grains after it are at rest: each keeps its position to
    the bit (x + dt 0 = x), so the passes over the grains can stop there (the scenes place
    their base patch after the grains)."""
    n, dim = vel.shape
    for i in range(n - 1, -1, -1):
        moves = fixed[i] == 0
        for k in range(dim):
            moves = moves or vel[i, k] != 0.0
        if moves:
            return i + 1
    return 0


@njit(cache=True)
def _touched_beyond(pair_i, pair_j, end):
    """Indices (ascending) of the grains from ``end`` on that the pair list holds: the resting
    fixed grains whose force, torque and contact counts a step changes."""
    n_pairs = pair_i.shape[0]
    top = end
    for k in range(n_pairs):
        top = max(top, pair_j[k] + 1)
    mark = np.zeros(top - end, np.uint8)
    for k in range(n_pairs):
        if pair_i[k] >= end:
            mark[pair_i[k] - end] = 1
        if pair_j[k] >= end:
            mark[pair_j[k] - end] = 1
    return np.flatnonzero(mark) + end


class Integrator(NamedTuple):
    """The stepping loops of one contact law (see :func:`integrator`)."""
    refresh_pairs: Callable
    advance: Callable
    split: Callable


@lru_cache(maxsize=None)
def integrator(kernel: ContactKernel, dimension: int = 2, threaded: bool = False) -> Integrator:
    """The stepping loops built on the contact loops of ``kernel`` (dem.contacts.contact_kernel,
    of the same ``dimension``), once per process, cached on disk by numba:

    refresh_pairs(pos, radius, mass, fixed, skin, law, old_keys, old_hist) -> (pair_i,
    pair_j, keys, pair_coef, hist): a new pair list at ``pos`` with the contact history
    carried over (dem.neighbours.build_pairs, the kernel's pair_coefficients);

    advance(n_steps, dt, ...): see its docstring.

    threaded: the grain passes in dem.contacts.SIDES runs and the pair loop in SIDES sides
    (dem.neighbours.split_pairs), each on its own thread; the arithmetic of every grain is
    the same whatever the number of threads, so one thread gives the same bits.
    split(pair_i, pair_j, pos_at_build, fixed) -> (order, bounds): the split of a pair list
    (empty arrays when not threaded).
    """
    pair_coefficients = kernel.pair_coefficients
    add_contact_forces = kernel.add_contact_forces
    add_contact_forces_split = kernel.add_contact_forces_split
    SPLIT = bool(threaded)
    reset_grain = kernel.reset_grain
    D = int(dimension)
    HIST = history_layout(D)[3]
    R = 3 if D == 3 else 1              # components of a spin: about z in 2D, a vector in 3D

    @composed
    def refresh_pairs(pos, radius, mass, fixed, skin, law, old_keys, old_hist):
        pair_i, pair_j, keys = build_pairs(pos, radius, fixed, skin)
        hist = carry_history(old_keys, old_hist, keys, HIST)
        return pair_i, pair_j, keys, pair_coefficients(pair_i, pair_j, radius, mass, fixed,
                                                       law), hist

    @composed(parallel=SPLIT)
    def advance(n_steps, dt, pos, vel, omega, radius, mass, inertia, fixed, gravity,
                ext_force, resistance, ref_velocity, added_mass,
                pair_i, pair_j, keys, pair_coef, hist, order, bounds, pos_at_build, skin,
                wall_point, wall_normal, wall_motion, wall_hist, law,
                force, torque, n_contacts, n_fixed_contacts, resistance_impulse):
        """Advance ``n_steps`` steps of ``dt`` (s), rebuilding the pair list when needed.

        ``force``/``torque`` must hold F^n, T^n on entry and hold them on exit.
        ``resistance_impulse`` (N s) accumulates what the resistance term gave
        each grain, so that a coupled fluid can take exactly the opposite.
        ``pos_at_build`` (m) is updated in place at a rebuild.  ``order``, ``bounds``: the
        pair list's split (dem.neighbours.split_pairs) when the loops are threaded, made
        anew at a rebuild (unused, and returned as given, when not).  Returns (rebuilds,
        pair_i, pair_j, keys, pair_coef, hist, order, bounds): the number of rebuilds and
        the pair list in use at the end (the arrays passed in when there was no rebuild).
        """
        n = radius.shape[0]
        UD, UR = np.uint64(D), np.uint64(R)
        h = 0.5 * dt
        limit = (0.5 * skin) ** 2
        rebuilds = 0
        # flat views of the (N, D) arrays: numba indexes a 1-D array 2.3x faster than a 2-D
        # one in these loops (measured on the grain passes, 450 grains)
        P = pos.reshape(pos.size)
        V = vel.reshape(vel.size)
        W = omega.reshape(omega.size)
        F = force.reshape(force.size)
        T = torque.reshape(torque.size)
        E = ext_force.reshape(ext_force.size)
        U = ref_velocity.reshape(ref_velocity.size)
        J = resistance_impulse.reshape(resistance_impulse.size)
        B = pos_at_build.reshape(pos_at_build.size)
        PC = pair_coef.reshape(pair_coef.size)
        # the coupling is held during the call, so each grain's factors are made once per call:
        # h / m* and h / I (zero for a fixed grain, which the kicks then leave as it is: the
        # passes have no branch), the resistance c, 1 / (1 + c dt / (2 m*)), the body force
        # m g (zero for a fixed grain) and whether the external force acts (1 or 0).  A
        # division costs about what the rest of a grain's pass does (measured on the paper bed
        # in free fall: 8.9 -> 5.7 us a step without them)
        end = _moving_end(fixed, vel)
        hm, hi, c_res, inv_den = _step_factors(h, mass, added_mass, inertia, fixed, resistance,
                                               end)
        body, acts = body_forces(mass, fixed, gravity, end)
        # the passes stop at the last grain that moves, ``end``; the resting fixed grains after
        # it (a base patch) have zero force, torque and counts unless the pair list holds them
        # (a fixed grain's F^n moves nothing): those with a count are cleared here, once, and
        # those the list holds every step, so a base patch of tens of thousands of grains costs
        # nothing a step and a call reads only their counts (resetting each of the 3D
        # experiment's 63 001 base grains cost 0.7 ms a call, measured)
        for i in range(end, n):
            if n_contacts[i] != 0:
                _clear_resting(i, D, R, F, T, n_contacts, n_fixed_contacts)
        touched = _touched_beyond(pair_i, pair_j, end)
        moved = np.zeros(SIDES)                 # each run's largest squared displacement
        for step in range(n_steps):
            for i in touched:
                _clear_resting(i, D, R, F, T, n_contacts, n_fixed_contacts)
            for c in prange(SIDES):             # the grains in SIDES runs, one thread each
                d2c = 0.0
                for i in range((c * end) // SIDES, ((c + 1) * end) // SIDES):
                    ui = np.uint64(i)           # unsigned: no wraparound check (dem.contacts)
                    for k in range(D):
                        q = UD * ui + np.uint64(k)
                        f_res = -c_res[ui] * (V[q] - U[q])
                        J[q] += h * f_res
                        V[q] += (F[q] + f_res) * hm[ui]
                    for k in range(R):
                        W[UR * ui + np.uint64(k)] += T[UR * ui + np.uint64(k)] * hi[ui]
                    d2 = 0.0
                    for k in range(D):
                        q = UD * ui + np.uint64(k)
                        P[q] += dt * V[q]
                        d = P[q] - B[q]
                        d2 += d * d
                    if d2 > d2c:        # not max(): its NaN rule keeps the loop from pipelining
                        d2c = d2
                    reset_grain(i, body, acts, E, F, T, n_contacts, n_fixed_contacts)
                moved[c] = d2c
            d2max = moved.max()
            for w in range(wall_motion.shape[0]):          # a panel's edge moves with it
                for k in range(D):
                    wall_motion[w, 0, k] += dt * wall_motion[w, 2, k]
            if d2max > limit:
                pair_i, pair_j, keys, pair_coef, hist = refresh_pairs(pos, radius, mass, fixed,
                                                                      skin, law, keys, hist)
                PC = pair_coef.reshape(pair_coef.size)
                pos_at_build[:] = pos
                rebuilds += 1
                touched = _touched_beyond(pair_i, pair_j, end)
                if SPLIT:
                    order, bounds = split_pairs(pair_i, pair_j, pos_at_build, fixed, SIDES)

            if SPLIT:
                add_contact_forces_split(P, V, W, radius, mass, fixed, pair_i, pair_j, PC, hist,
                                         wall_point, wall_normal, wall_motion, wall_hist, dt,
                                         law, F, T, n_contacts, n_fixed_contacts, order, bounds)
            else:
                add_contact_forces(P, V, W, radius, mass, fixed, pair_i, pair_j, PC, hist,
                                   wall_point, wall_normal, wall_motion, wall_hist, dt, law, F,
                                   T, n_contacts, n_fixed_contacts)

            for c in prange(SIDES):
                for i in range((c * end) // SIDES, ((c + 1) * end) // SIDES):
                    ui = np.uint64(i)
                    for k in range(D):
                        q = UD * ui + np.uint64(k)
                        V[q] = (V[q] + (F[q] + c_res[ui] * U[q]) * hm[ui]) * inv_den[ui]
                        J[q] -= h * c_res[ui] * (V[q] - U[q])
                    for k in range(R):
                        W[UR * ui + np.uint64(k)] += T[UR * ui + np.uint64(k)] * hi[ui]
        return rebuilds, pair_i, pair_j, keys, pair_coef, hist, order, bounds

    @composed
    def split(pair_i, pair_j, pos_at_build, fixed):
        if SPLIT:
            return split_pairs(pair_i, pair_j, pos_at_build, fixed, SIDES)
        return np.zeros(0, np.int64), np.zeros(SIDES + 1, np.int64)

    return Integrator(refresh_pairs, advance, split)
