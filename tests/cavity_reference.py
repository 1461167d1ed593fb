"""The lid-driven square cavity against Ghia, Ghia & Shin 1982 (shared by the test and the benchmark).

Reference: U. Ghia, K. N. Ghia, C. T. Shin, "High-Re solutions for incompressible flow using
the Navier-Stokes equations and a multigrid method", J. Comput. Phys. 48 (1982) 387-411:
Table I, u along the vertical line through the geometric centre; Table II, v along the
horizontal line through it (129 x 129 grid, vorticity-stream function, second order; the
lid moves in +x at speed 1, the cavity is the unit square).
"""
import numpy as np

from fluid_ref import NavierStokes, UniformGrid

#: Ghia et al. 1982 Table I: y, and u at x = 0.5 for Re = 100 and 1000
GHIA_Y = np.array([1.0000, 0.9766, 0.9688, 0.9609, 0.9531, 0.8516, 0.7344, 0.6172, 0.5000,
                   0.4531, 0.2813, 0.1719, 0.1016, 0.0703, 0.0625, 0.0547, 0.0000])
GHIA_U = {100: np.array([1.00000, 0.84123, 0.78871, 0.73722, 0.68717, 0.23151, 0.00332,
                         -0.13641, -0.20581, -0.21090, -0.15662, -0.10150, -0.06434,
                         -0.04775, -0.04192, -0.03717, 0.00000]),
          1000: np.array([1.00000, 0.65928, 0.57492, 0.51117, 0.46604, 0.33304, 0.18719,
                          0.05702, -0.06080, -0.10648, -0.27805, -0.38289, -0.29730,
                          -0.22220, -0.20196, -0.18109, 0.00000])}
#: Ghia et al. 1982 Table II: x, and v at y = 0.5 for Re = 100 and 1000
GHIA_X = np.array([1.0000, 0.9688, 0.9609, 0.9531, 0.9453, 0.9063, 0.8594, 0.8047, 0.5000,
                   0.2344, 0.2266, 0.1563, 0.0938, 0.0781, 0.0703, 0.0625, 0.0000])
GHIA_V = {100: np.array([0.00000, -0.05906, -0.07391, -0.08864, -0.10313, -0.16914, -0.22445,
                         -0.24533, 0.05454, 0.17527, 0.17507, 0.16077, 0.12317, 0.10890,
                         0.10091, 0.09233, 0.00000]),
          1000: np.array([0.00000, -0.21388, -0.27669, -0.33714, -0.39188, -0.51550, -0.42665,
                          -0.31966, 0.02526, 0.32235, 0.33075, 0.37095, 0.32627, 0.30353,
                          0.29012, 0.27485, 0.00000])}


def run_cavity(n: int, reynolds: float, t_end: float, cfl: float = 0.5, steady: float = 1e-4):
    """March the n x n cavity (rho = 1, lid speed 1, nu = 1/Re) to steady state.

    Stops at t_end or when max|u^{n+1} - u^n| / dt (checked every 100 steps) falls below
    ``steady`` (1/s).
    Returns (fluid, u on x = 0.5 at GHIA_Y, v on y = 0.5 at GHIA_X, steps).
    """
    grid = UniformGrid((0.0, 0.0), (1.0, 1.0), (n, n))
    fluid = NavierStokes(grid, density=1.0, viscosity=1.0 / reynolds,
                         walls={"top": "lid"}, lid_velocity=1.0)
    steps = 0
    while fluid.time < t_end:
        before = fluid.velocity[0].copy() if steps % 100 == 99 else None
        dt = min(fluid.stable_dt(cfl), t_end - fluid.time + 1e-12)
        fluid.step(dt)
        steps += 1
        # the one-step rate: a difference over many steps would miss a period-2 oscillation
        if before is not None and np.abs(fluid.velocity[0] - before).max() / dt < steady:
            break
    u, v = fluid.velocity
    # u faces on x = 0.5 (n even), at the cell-centre heights; the walls give u(0) = 0, u(1) = 1
    y = np.concatenate([[0.0], grid.centres(1), [1.0]])
    u_line = np.concatenate([[0.0], u[n // 2, :], [1.0]])
    x = np.concatenate([[0.0], grid.centres(0), [1.0]])
    v_line = np.concatenate([[0.0], v[:, n // 2], [0.0]])
    return fluid, np.interp(GHIA_Y, y, u_line), np.interp(GHIA_X, x, v_line), steps


def cavity_errors(n: int, reynolds: int, t_end: float, **kwargs):
    """(max |u - Ghia| on x = 0.5, max |v - Ghia| on y = 0.5, steps, simulated time)."""
    fluid, u, v, steps = run_cavity(n, reynolds, t_end, **kwargs)
    return (float(np.abs(u - GHIA_U[reynolds]).max()), float(np.abs(v - GHIA_V[reynolds]).max()),
            steps, fluid.time)
