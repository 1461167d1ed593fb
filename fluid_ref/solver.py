"""Unsteady 2D Stokes/Brinkman flow on a MAC grid: the resolved-fluid reference.

Equations (per unit depth; SI units)::

    rho du/dt = -grad p + mu lap u - beta(x) (u - U(x)) + f(x),    div u = 0

rho density (kg/m^3), mu viscosity (Pa s), beta a resistance density
(kg m^-3 s^-1, carries the grains' drag), U its target velocity (m/s), f a
body-force density (N/m^3).  Walls: no-slip at the bottom and the sides; the
top is "free-slip" (the water surface: v = 0, du/dy = 0), "lid" (u = U_lid)
or "no-slip".

Why a hand-built MAC grid: py-pde (used for the grid geometry and the output
fields) has collocated grids only and no incompressible solver.  On a
collocated grid the pressure decouples into a checkerboard and the discrete
divergence of a projected field is only approximately zero; the staggered
grid has neither problem (D = -G^T, and div u = 0 holds to the precision of
one sparse direct solve).

Time step (backward Euler, incremental pressure correction, Goda 1979 /
van Kan 1986), with a = rho/dt:

1. (a + beta - mu lap) u* = a u^n - G p^n + beta U + f       (two Helmholtz solves)
2. D G phi = D u*                                            (Neumann Poisson, LU once)
3. u^{n+1} = u* - G phi,   p^{n+1} = p^n + a phi

Viscosity and resistance are implicit, so the step is stable for any dt and
any beta dt / rho.  Step 1 uses conjugate gradients with a Jacobi
preconditioner, warm-started from u^n: the matrix changes with beta every
step, and a + beta dominates its diagonal for the paper scene's dt
(mu dt / (rho dx^2) ~ 2e-4), so a few iterations suffice; step 2's matrix
never changes and is factorised once (SuperLU).  Errors: first order in time;
the splitting error is O(dt) in the velocity (the projection uses a instead
of a + beta, and the Neumann condition on phi leaves an O(dt) pressure
boundary layer); second order in space.  At a steady state phi = 0, so u, p
satisfy the discrete steady equations exactly (to the CG tolerance);
``solve_steady`` solves them directly.  Marching to that steady state with
a huge dt is slow (the pressure-correction iteration contracts poorly when
nu dt / dx^2 >> 1: measured 5e-4 left after 400 steps at nu dt/dx^2 = 64, vs
1e-13 after 200 steps at 0.64), so use ``solve_steady`` for steady problems.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .grid import StaggeredGrid
from .operators import MACOperators
from .output import divergence, output_fields
from .transfer import FaceTransfer


def _pin_first(matrix: sp.spmatrix, pressure_offset: int) -> sp.csc_matrix:
    """Replace the row of pressure cell 0 (at ``pressure_offset``) by p_0 = 0.

    The dropped equation (continuity / Poisson in cell 0) is the sum of the
    others, so nothing is lost; the pressure constant is fixed instead.
    """
    n = matrix.shape[0]
    keep = np.ones(n)
    keep[pressure_offset] = 0.0
    pin = sp.csr_matrix(([1.0], ([pressure_offset], [pressure_offset])), shape=(n, n))
    return (sp.diags(keep) @ matrix + pin).tocsc()


class StokesBrinkman:
    """The fluid on ``grid``: state u (nx+1, ny), v (nx, ny+1) (m/s), p (nx, ny) (Pa), time (s).

    density (kg/m^3), viscosity (Pa s), dt (s); top in "free-slip", "lid",
    "no-slip"; lid_velocity (m/s, with top="lid"); tolerance: relative
    residual of the momentum solves.
    """

    def __init__(self, grid: StaggeredGrid, density: float, viscosity: float, dt: float,
                 top: str = "free-slip", lid_velocity: float = 0.0, tolerance: float = 1e-8):
        for name, value in (("density", density), ("viscosity", viscosity), ("dt", dt),
                            ("tolerance", tolerance)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if lid_velocity != 0.0 and top != "lid":
            raise ValueError(f"lid_velocity = {lid_velocity} needs top='lid' (top is {top!r})")
        self.grid, self.top = grid, top
        self.density, self.viscosity, self.dt = float(density), float(viscosity), float(dt)
        self.lid_velocity, self.tolerance = float(lid_velocity), float(tolerance)
        self.ops = MACOperators.build(grid, top)
        self._transfer = FaceTransfer(grid)
        nx, ny = grid.nx, grid.ny
        self.u = np.zeros((nx + 1, ny))
        self.v = np.zeros((nx, ny + 1))
        self.p = np.zeros((nx, ny))
        self.time = 0.0
        self.iterations = (0, 0)   # CG iterations of the last step (u, v)
        a = self.density / self.dt
        self._helmholtz_u = (a * sp.identity(self.ops.lap_u.shape[0]) - self.viscosity * self.ops.lap_u).tocsr()
        self._helmholtz_v = (a * sp.identity(self.ops.lap_v.shape[0]) - self.viscosity * self.ops.lap_v).tocsr()
        self._poisson = spla.splu(_pin_first(self.ops.pressure_laplacian(), 0))

    # ---- checkpoints: the LU factorisation is rebuilt, not stored --------------------
    def __getstate__(self):
        state = self.__dict__.copy()
        del state["_poisson"]
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._poisson = spla.splu(_pin_first(self.ops.pressure_laplacian(), 0))

    # ---- face fields <-> free unknowns ------------------------------------------------
    def _free(self, pair, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Interior parts (flattened) of a (on_u, on_v) pair of face fields; zeros for None."""
        nx, ny = self.grid.nx, self.grid.ny
        if pair is None:
            return np.zeros((nx - 1) * ny), np.zeros(nx * (ny - 1))
        on_u, on_v = (np.asarray(f, dtype=float) for f in pair)
        if on_u.shape != (nx + 1, ny) or on_v.shape != (nx, ny + 1):
            raise ValueError(f"{name} must be (on_u {(nx + 1, ny)}, on_v {(nx, ny + 1)}), "
                             f"got shapes {on_u.shape}, {on_v.shape}")
        if not (np.isfinite(on_u).all() and np.isfinite(on_v).all()):
            raise ValueError(f"{name} contains NaN or inf")
        return on_u[1:-1, :].ravel(), on_v[:, 1:-1].ravel()

    def _set_free(self, u_free: np.ndarray, v_free: np.ndarray) -> None:
        nx, ny = self.grid.nx, self.grid.ny
        self.u[1:-1, :] = u_free.reshape(nx - 1, ny)
        self.v[:, 1:-1] = v_free.reshape(nx, ny - 1)

    def _sources(self, force, resistance, target):
        fu, fv = self._free(force, "force")
        bu, bv = self._free(resistance, "resistance")
        if min(bu.min(initial=0.0), bv.min(initial=0.0)) < 0:
            raise ValueError("resistance must be non-negative (kg m^-3 s^-1)")
        tu, tv = self._free(target, "target")
        lid = self.viscosity * self.lid_velocity * self.ops.lid_u
        return (fu + bu * tu + lid, fv + bv * tv), (bu, bv)

    # ---- time stepping ----------------------------------------------------------------
    def _cg(self, base: sp.csr_matrix, beta: np.ndarray, rhs: np.ndarray, x0: np.ndarray):
        """Solve (base + diag(beta)) x = rhs by Jacobi-preconditioned CG from x0."""
        n = len(rhs)
        A = spla.LinearOperator((n, n), matvec=lambda x: base @ x + beta * x, dtype=float)
        inv_diag = 1.0 / (base.diagonal() + beta)
        M = spla.LinearOperator((n, n), matvec=lambda x: inv_diag * x, dtype=float)
        count = [0]
        x, info = spla.cg(A, rhs, x0=x0, rtol=self.tolerance, atol=0.0, M=M, maxiter=10 * n,
                          callback=lambda _: count.__setitem__(0, count[0] + 1))
        if info != 0:
            raise RuntimeError(f"momentum CG did not converge in {info} iterations "
                               f"(tolerance {self.tolerance}); reduce dt")
        return x, count[0]

    def step(self, force=None, resistance=None, target=None) -> None:
        """Advance one dt.  Each argument is (on_u (nx+1, ny), on_v (nx, ny+1)) or None.

        force: body-force density f (N/m^3); resistance: beta (kg m^-3 s^-1, >= 0);
        target: U (m/s) that the resistance pulls towards (zero if None).  Values on
        wall faces are ignored (the wall takes them).
        """
        (su, sv), (bu, bv) = self._sources(force, resistance, target)
        ops, a = self.ops, self.density / self.dt
        p = self.p.ravel()
        u0, v0 = self.u[1:-1, :].ravel(), self.v[:, 1:-1].ravel()
        us, nu = self._cg(self._helmholtz_u, bu, a * u0 - ops.grad_u @ p + su, u0)
        vs, nv = self._cg(self._helmholtz_v, bv, a * v0 - ops.grad_v @ p + sv, v0)
        rhs = ops.div_u @ us + ops.div_v @ vs
        rhs[0] = 0.0
        phi = self._poisson.solve(rhs)
        self._set_free(us - ops.grad_u @ phi, vs - ops.grad_v @ phi)
        self.p += a * phi.reshape(self.p.shape)
        self.time += self.dt
        self.iterations = (nu, nv)

    def solve_steady(self, force=None, resistance=None, target=None) -> None:
        """Set u, v, p to the steady solution (time unchanged), by one sparse direct solve of

            -mu lap u + beta u + G p = f + beta U,   D u = 0

        the same discrete equations a converged time-stepping run satisfies.
        """
        (su, sv), (bu, bv) = self._sources(force, resistance, target)
        ops = self.ops
        K = sp.bmat([[-self.viscosity * ops.lap_u + sp.diags(bu), None, ops.grad_u],
                     [None, -self.viscosity * ops.lap_v + sp.diags(bv), ops.grad_v],
                     [ops.div_u, ops.div_v, None]])
        nu, nv = len(su), len(sv)
        rhs = np.concatenate([su, sv, np.zeros(self.p.size)])
        x = spla.spsolve(_pin_first(K, nu + nv), rhs)
        self._set_free(x[:nu], x[nu:nu + nv])
        self.p = x[nu + nv:].reshape(self.p.shape)

    # ---- coupling helpers ---------------------------------------------------------------
    def interpolate(self, points) -> np.ndarray:
        """Fluid velocity (N, 2) (m/s) at points (N, 2) (m), bilinear from the faces."""
        return self._transfer.interpolate(self.u, self.v, points)

    def spread(self, points, values) -> tuple[np.ndarray, np.ndarray]:
        """Transpose of ``interpolate`` divided by face area: point values -> face densities.

        values (N, 2) (e.g. N per unit depth -> N/m^3) or (N,) (a resistance,
        kg/s per unit depth -> kg m^-3 s^-1, put on both components).  Returns
        (on_u, on_v) with sum(on_u * u-face areas) == sum(values[:, 0]) exactly.
        """
        return self._transfer.spread(points, values)

    # ---- diagnostics ----------------------------------------------------------------------
    def divergence(self) -> np.ndarray:
        """Discrete div u at the cell centres (nx, ny) (1/s)."""
        return divergence(self.grid, self.u, self.v)

    def kinetic_energy(self) -> float:
        """0.5 rho sum(|u|^2 dA) over the face control volumes (J per m of depth)."""
        g = self.grid
        return 0.5 * self.density * (np.sum(self.u**2 * g.u_face_areas())
                                     + np.sum(self.v**2 * g.v_face_areas()))

    def momentum(self) -> np.ndarray:
        """Total momentum (2,) (kg m/s per m of depth): rho sum(u dA), rho sum(v dA)."""
        g = self.grid
        return self.density * np.array([np.sum(self.u * g.u_face_areas()),
                                        np.sum(self.v * g.v_face_areas())])

    def fields(self) -> dict:
        """py-pde fields on ``grid.pde_grid``: pressure, velocity, speed, vorticity, divergence."""
        return output_fields(self)
