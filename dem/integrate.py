"""Velocity-Verlet time integration with per-grain effective mass and implicit resistance.

For each mobile grain, with m* = m + added_mass (eq. 11), c = resistance and
u = ref_velocity from :class:`dem.coupling.Coupling`:

    v^{n+1/2} = v^n + dt/2 [F^n - c (v^n - u)] / m*                 (explicit)
    x^{n+1}   = x^n + dt v^{n+1/2}
    F^{n+1}   = contacts(x^{n+1}, v^{n+1/2}) + m g + force
    v^{n+1}   = [v^{n+1/2} + dt/2 (F^{n+1} + c u) / m*] / (1 + c dt / (2 m*))

The two half-kicks of the resistance together are the trapezoidal rule:
second order and stable for any c dt / m*.  Rotation is plain velocity
Verlet with the sphere's moment of inertia (no fluid torque).
"""
from __future__ import annotations

import math

from numba import njit

from dem.contacts import compute_forces


@njit(cache=True)
def advance(n_steps, dt, pos, vel, omega, radius, mass, inertia, fixed, gravity,
            ext_force, resistance, ref_velocity, added_mass,
            pair_i, pair_j, pair_coef, hist, pos_at_build, skin,
            wall_point, wall_normal, wall_hist, mat,
            force, torque, n_contacts, n_fixed_contacts, resistance_impulse):
    """Advance up to ``n_steps`` steps of ``dt`` (s); returns the number of steps taken.

    Stops early (before a step) when a grain could move more than skin/2 from
    where the pair list was built, so that the caller rebuilds the list.
    ``force``/``torque`` must hold F^n, T^n on entry and hold them on exit.
    ``resistance_impulse`` (N s) accumulates what the resistance term gave
    each grain, so that a coupled fluid can take exactly the opposite.
    """
    n = radius.shape[0]
    h = 0.5 * dt
    for step in range(n_steps):
        d2max = 0.0
        v2max = 0.0
        for i in range(n):
            dx = pos[i, 0] - pos_at_build[i, 0]
            dy = pos[i, 1] - pos_at_build[i, 1]
            d2max = max(d2max, dx * dx + dy * dy)
            v2max = max(v2max, vel[i, 0] ** 2 + vel[i, 1] ** 2)
        # (a list just built is always used for one step, however fast the grains)
        if d2max > 0.0 and math.sqrt(d2max) + 2.0 * dt * math.sqrt(v2max) > 0.5 * skin:
            return step

        for i in range(n):
            if fixed[i] != 0:
                pos[i, 0] += dt * vel[i, 0]
                pos[i, 1] += dt * vel[i, 1]
                continue
            m = mass[i] + added_mass[i]
            c = resistance[i]
            for k in range(2):
                f_res = -c * (vel[i, k] - ref_velocity[i, k])
                resistance_impulse[i, k] += h * f_res
                vel[i, k] += h * (force[i, k] + f_res) / m
                pos[i, k] += dt * vel[i, k]
            omega[i] += h * torque[i] / inertia[i]

        compute_forces(pos, vel, omega, radius, mass, fixed, gravity, ext_force,
                       pair_i, pair_j, pair_coef, hist, wall_point, wall_normal, wall_hist, dt, mat,
                       force, torque, n_contacts, n_fixed_contacts)

        for i in range(n):
            if fixed[i] != 0:
                continue
            m = mass[i] + added_mass[i]
            c = resistance[i]
            for k in range(2):
                vel[i, k] = (vel[i, k] + h * (force[i, k] + c * ref_velocity[i, k]) / m) \
                    / (1.0 + h * c / m)
                resistance_impulse[i, k] -= h * c * (vel[i, k] - ref_velocity[i, k])
            omega[i] += h * torque[i] / inertia[i]
    return n_steps
