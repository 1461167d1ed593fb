"""Resolved-fluid reference: a coarse 2D unsteady Stokes/Brinkman solver on a MAC grid.

    from fluid_ref import StaggeredGrid, StokesBrinkman
    grid = StaggeredGrid((-0.4, 0.4), (0.0, 0.145), (320, 58))
    fluid = StokesBrinkman(grid, density=1030.0, viscosity=1.08e-3, dt=1e-3)
    fluid.step(force=fluid.spread(points, forces / depth))

The volume-averaged Navier–Stokes solver (2D and 3D, for unresolved CFD-DEM):

    from fluid_ref import UniformGrid, NavierStokes
    fluid = NavierStokes(UniformGrid((0, 0, 0), (0.43, 0.145, 0.195), (143, 48, 65)), 1000.0, 1e-3)
    fluid.step(fluid.stable_dt(0.5), fraction=eps, force=f, resistance=beta, target=u_grains)

See docs/fluid_ref.md and docs/navier_stokes.md for the discretisations and their validation.
"""
from .grid import StaggeredGrid
from .solver import StokesBrinkman
from .uniform_grid import UniformGrid
from .navier_stokes import NavierStokes

__all__ = ["StaggeredGrid", "StokesBrinkman", "UniformGrid", "NavierStokes"]
