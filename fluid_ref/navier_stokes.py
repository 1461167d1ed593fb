"""Volume-averaged incompressible Navier–Stokes flow on a uniform staggered grid, 2D and 3D.

The fluid of unresolved CFD-DEM (Anderson & Jackson 1967, Ind. Eng. Chem. Fundam. 6, 527;
Zhou, Kuang, Chu & Yu 2010, J. Fluid Mech. 661, 482), in the form they call model A (the
pressure shared by fluid and grains; CFDEM's "model A"), SI units:

    d(eps)/dt + div(eps u) = 0                                                      (1)
    rho [d(eps u)/dt + div(eps u u)] = -eps grad p + div(eps tau) + f - beta (u - U)   (2)
    tau = mu (grad u + grad u^T - (2/3) div(u) I)

eps the fluid fraction at the cell centres, u the interstitial fluid velocity (m/s), p the
dynamic pressure (Pa): the hydrostatic part rho g y is removed, and with it the body force
eps rho g, which model A balances exactly by -eps grad(rho g y) (buoyancy is the grains'
part of the same pressure: the coupling's business).  f a body-force density (N/m^3), beta
a resistance density (kg m^-3 s^-1) pulling towards U (the grains' drag, linearised).
Why model A: it is the form NS_API.md fixes, the one of Anderson & Jackson and of CFDEM's
default, and the one whose grain force (drag + pressure gradient -V grad p) balances the
fluid's exactly.  With eps == 1 (1)-(2) are the incompressible Navier–Stokes equations.

Discretisation (uniform MAC grid, ``UniformGrid``): p, eps at the cell centres; u_a on the
faces normal to axis a; eps on a face the mean of its two cells (the adjacent cell's on a
wall face).  The explicit terms E = -div(eps u u) + div(eps tau)/rho are in conservative flux
form, advection second order with the van Leer limiter (``momentum_flux``).  A step of dt
from n to n+1 (eps^{n+1} given by the caller):

1. E^n from u^n, eps^n; second-order Adams–Bashforth with a variable step,
   E* = (1 + r/2) E^n - (r/2) E^{n-1}, r = dt / dt_{n-1} (forward Euler on the first step);
2. predictor, the resistance implicit (backward Euler, pointwise):
   A u* = eps_f^n u^n + dt (E* + f/rho + beta U/rho) - (dt/rho) eps_f^{n+1} grad p^n,
   A = eps_f^{n+1} + dt beta / rho;
3. projection (incremental pressure correction, van Kan 1986):
   div((eps_f^{n+1})^2 / A grad phi) = (rho/dt) [div(eps_f^{n+1} u*) + (eps^{n+1} - eps^n)/dt],
   the operator CFDEM writes laplacian(voidfraction2ByA, p); ``poisson.NeumannPoisson``
   (DCT where the coefficient is constant, as it is for eps == 1 and beta = 0; else CG with
   the DCT as preconditioner);
4. u^{n+1} = u* - (dt/rho) (eps_f^{n+1} / A) grad phi,  p^{n+1} = p^n + phi.

After the step the discrete continuity (eps^{n+1} - eps^n)/dt + div(eps_f^{n+1} u^{n+1}) = 0
holds to the Poisson solve's precision (round-off with the DCT, the CG tolerance else).  In a
closed box (1) needs sum(d eps/dt) = 0; the mean of the caller's d eps/dt, which no velocity
can satisfy, is removed from the Poisson source and kept in ``fraction_imbalance`` (1/s);
``divergence()`` shows it.  Viscosity is explicit (water at 3 mm and a 5 ms step:
nu dt/h^2 ~ 6e-4), so ``stable_dt`` holds both the advective CFL and the AB2 viscous
limit dt <= 1/(4 nu sum h^-2), times cfl; the resistance never limits dt: infinite beta sets
u = U in one step.  Accuracy: second order in space; in time second order in the velocity
from the explicit terms, first order from the implicit resistance.

Walls (``walls``; NS_API.md): "no-slip", "free-slip", "lid" (the top, moving with
``lid_velocity`` along x); the normal velocity is zero on every wall.  2D runs as 3D with
one cell in z and no z component (the same kernels).  The state is kept in flat arrays;
``velocity``, ``fraction`` are views of them in the grid's shapes.
"""
from __future__ import annotations

import numpy as np

from .momentum_flux import explicit_terms
from .poisson import TOLERANCE, NeumannPoisson
from .uniform_grid import UniformGrid

#: wall names per (axis, side): side 0 at lower[axis], side 1 at upper[axis]
WALL_NAMES = {"left": (0, 0), "right": (0, 1), "bottom": (1, 0), "top": (1, 1),
              "front": (2, 0), "back": (2, 1)}
WALL_KINDS = ("no-slip", "free-slip", "lid")
#: the default walls: a closed tank whose top is the water surface
DEFAULT_WALLS = {"bottom": "no-slip", "top": "free-slip", "left": "no-slip",
                 "right": "no-slip", "front": "no-slip", "back": "no-slip"}


class NavierStokes:
    """The fluid on ``grid``: density (kg/m^3), viscosity (dynamic, Pa s), walls (see the
    module docstring), lid_velocity (m/s), poisson_tolerance (relative residual of the CG
    pressure solve)."""

    def __init__(self, grid: UniformGrid, density: float, viscosity: float, walls=None,
                 lid_velocity: float = 0.0, poisson_tolerance: float = TOLERANCE):
        for name, value in (("density", density), ("viscosity", viscosity),
                            ("poisson_tolerance", poisson_tolerance)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not np.isfinite(lid_velocity):
            raise ValueError(f"lid_velocity must be finite, got {lid_velocity!r}")
        self.grid = grid
        self.density, self.viscosity = float(density), float(viscosity)
        self.lid_velocity = float(lid_velocity)
        self.poisson_tolerance = float(poisson_tolerance)
        self.walls = _check_walls(grid.dim, walls, self.lid_velocity)
        dim = grid.dim
        # the 3D layout of the kernels: 2D is one cell deep in z, h_z = 1 (per unit depth)
        self._n = np.array(list(grid.shape) + [1] * (3 - dim), dtype=np.int64)
        self._h = np.array(list(grid.spacing) + [1.0] * (3 - dim))
        self._face_shapes = tuple(grid.face_shape(a) for a in range(dim))
        sizes = [int(np.prod(shape)) for shape in self._face_shapes]
        self._offset = np.zeros(3, dtype=np.int64)
        self._offset[:dim] = np.cumsum([0] + sizes[:-1])
        self._slices = [slice(int(self._offset[a]), int(self._offset[a]) + sizes[a])
                        for a in range(dim)]
        self._wall_sign = np.ones((3, 2))
        self._wall_velocity = np.zeros((3, 2, 3))
        for name, kind in self.walls.items():
            axis, side = WALL_NAMES[name]
            self._wall_sign[axis, side] = 1.0 if kind == "free-slip" else -1.0
        if self.walls["top"] == "lid":
            self._wall_velocity[1, 1, 0] = self.lid_velocity
        self._poisson = NeumannPoisson(grid.shape, grid.spacing)
        self._interior = self._faces_from([_interior_mask(grid, a) for a in range(dim)])
        self._vel = np.zeros(sum(sizes))
        self._velocity_views = tuple(self._view(self._vel, a) for a in range(dim))
        self._eps = np.ones(tuple(self._n))
        self._face_eps = self._faces_of(self.fraction)
        self.pressure = np.zeros(grid.shape)
        self.time = 0.0
        self._explicit_previous = None     # E^{n-1} (flat), None before the first step
        self._dt_previous = 0.0
        self._fraction_rate = np.zeros(grid.shape)   # (eps^n - eps^{n-1}) / dt of the last step
        self.fraction_imbalance = 0.0      # mean of that rate, removed from the Poisson source
        self.poisson_iterations = 0        # CG iterations of the last step (0: the DCT solve)

    # ---- flat face fields <-> tuples of face arrays --------------------------------------------
    def _view(self, flat: np.ndarray, a: int) -> np.ndarray:
        return flat[self._slices[a]].reshape(self._face_shapes[a])

    def _faces_from(self, fields) -> np.ndarray:
        return np.concatenate([np.asarray(f, dtype=float).ravel() for f in fields])

    def _faces_input(self, fields, name: str) -> np.ndarray:
        """A checked tuple of dim face arrays as a flat face field, zero on the wall faces."""
        if len(fields) != self.grid.dim:
            raise ValueError(f"{name} needs {self.grid.dim} face arrays, got {len(fields)}")
        for a, f in enumerate(fields):
            if np.shape(f) != self.grid.face_shape(a):
                raise ValueError(f"{name}[{a}] must have the face shape "
                                 f"{self.grid.face_shape(a)}, got {np.shape(f)}")
        flat = self._faces_from(fields)
        if not np.isfinite(flat).all():
            raise ValueError(f"{name} contains NaN or inf")
        return flat * self._interior

    def _faces_of(self, cells: np.ndarray) -> np.ndarray:
        """A cell field on the faces (flat): the mean of the two cells, the adjacent one on walls."""
        return self._faces_from([_face_mean(cells, a) for a in range(self.grid.dim)])

    def _gradient(self, cells: np.ndarray) -> np.ndarray:
        """grad of a cell field on the faces (flat), zero on the wall faces."""
        out = np.zeros_like(self._vel)
        for a in range(self.grid.dim):
            inner = [slice(None)] * self.grid.dim
            inner[a] = slice(1, -1)
            self._view(out, a)[tuple(inner)] = np.diff(cells, axis=a) / self.grid.spacing[a]
        return out

    def _divergence(self, flat: np.ndarray) -> np.ndarray:
        """div of a flat face field at the cell centres (grid.shape)."""
        return sum(np.diff(self._view(flat, a), axis=a) / self.grid.spacing[a]
                   for a in range(self.grid.dim))

    # ---- the state -------------------------------------------------------------------------------
    @property
    def velocity(self) -> tuple[np.ndarray, ...]:
        """Component a on the faces normal to axis a, grid.face_shape(a) (m/s); views of the state."""
        return self._velocity_views

    @property
    def fraction(self) -> np.ndarray:
        """The fluid fraction eps at the cell centres (grid.shape, -); a read-only view
        (change it through ``step(fraction=...)``)."""
        view = self._eps.reshape(self.grid.shape)
        view.flags.writeable = False
        return view

    # ---- time stepping ---------------------------------------------------------------------------
    def stable_dt(self, cfl: float = 0.5) -> float:
        """The largest dt (s) with the advective Courant number dt sum_a max|u_a| / h_a <= cfl
        and the viscous dt <= cfl / (4 nu sum_a h_a^-2) (AB2's real stability interval is 1)."""
        if not (np.isfinite(cfl) and 0 < cfl <= 1):
            raise ValueError(f"cfl must be in (0, 1], got {cfl!r}")
        rate = sum(np.abs(u).max() / h for u, h in zip(self.velocity, self.grid.spacing))
        nu = self.viscosity / self.density
        viscous = cfl / (4.0 * nu * sum(h ** -2 for h in self.grid.spacing))
        return float(min(cfl / rate, viscous)) if rate > 0 else float(viscous)

    def step(self, dt, fraction=None, force=None, resistance=None, target=None) -> None:
        """Advance by dt (s) to the fluid fraction ``fraction`` (grid.shape; None: unchanged).

        force: tuple of face arrays, a body-force density (N/m^3); resistance: tuple of face
        arrays beta (kg m^-3 s^-1) >= 0, applied implicitly as -beta (u - target); target:
        tuple of face arrays (m/s; None: zero).  Values on wall faces are ignored.
        """
        dt = float(dt)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number, got {dt!r}")
        rho, dim = self.density, self.grid.dim
        eps_old = self.fraction
        face_old = self._face_eps
        if fraction is None:
            eps_new, face_new = eps_old, face_old
        else:
            eps_new = np.array(fraction, dtype=float)
            if eps_new.shape != self.grid.shape:
                raise ValueError(f"fraction must have the grid shape {self.grid.shape}, "
                                 f"got {eps_new.shape}")
            if not (np.isfinite(eps_new).all() and eps_new.min() > 0 and eps_new.max() <= 1):
                raise ValueError(f"fraction must lie in (0, 1], got [{np.nanmin(eps_new)}, "
                                 f"{np.nanmax(eps_new)}]")
            face_new = self._faces_of(eps_new)
        # 1. the explicit terms at t^n, AB2
        vel = self._vel
        explicit = np.empty_like(vel)
        div_u = self._divergence(vel).ravel()
        explicit_terms(vel, face_old * vel, self._eps.ravel(), div_u, self._n, self._h, dim,
                       self.viscosity / rho, self._offset, self._wall_sign,
                       self._wall_velocity, explicit)
        if self._explicit_previous is None:
            combined = explicit
        else:
            r = dt / self._dt_previous
            combined = (1.0 + 0.5 * r) * explicit - 0.5 * r * self._explicit_previous
        # 2. the predictor, resistance implicit
        rhs = face_old * vel + dt * combined
        if force is not None:
            rhs += (dt / rho) * self._faces_input(force, "force")
        beta_dt = np.zeros_like(vel)
        if resistance is not None:
            beta_dt = (dt / rho) * self._faces_input(resistance, "resistance")
            if beta_dt.min() < 0:
                raise ValueError("resistance must be non-negative (kg m^-3 s^-1)")
            if target is not None:
                rhs += beta_dt * self._faces_input(target, "target")
        elif target is not None:
            raise ValueError("target needs a resistance to pull towards it")
        rhs -= (dt / rho) * face_new * self._gradient(self.pressure)
        diagonal = face_new + beta_dt
        u_star = rhs * self._interior / diagonal
        # 3. the projection onto d(eps)/dt + div(eps u) = 0
        rate = (eps_new - eps_old) / dt
        self.fraction_imbalance = float(rate.mean())
        source = self._divergence(face_new * u_star) + (rate - self.fraction_imbalance)
        coefficient = face_new ** 2 / diagonal
        phi = self._poisson.solve([self._view(coefficient, a) for a in range(dim)],
                                  (rho / dt) * source, self.poisson_tolerance)
        self.poisson_iterations = self._poisson.iterations
        # 4. the correction
        vel[:] = u_star - (dt / rho) * (face_new / diagonal) * self._gradient(phi)
        self.pressure += phi
        self._eps.reshape(-1)[:] = eps_new.ravel()
        self._face_eps = face_new
        self._fraction_rate = rate
        self._explicit_previous, self._dt_previous = explicit, dt
        self.time += dt

    # ---- the coupling's view ---------------------------------------------------------------------
    def face_fraction(self, a: int) -> np.ndarray:
        """eps on the faces of component a (face_shape(a)): the mean of the two cells, the
        adjacent cell's value on a wall face."""
        return self._view(self._face_eps, a).copy()

    def pressure_gradient(self, a: int) -> np.ndarray:
        """dp/dx_a (Pa/m) on the faces of component a; zero on the wall faces."""
        return self._view(self._gradient(self.pressure), a)

    # ---- diagnostics -----------------------------------------------------------------------------
    def momentum(self) -> np.ndarray:
        """(dim,) sum over faces of rho eps u * cell volume (N s; per unit depth in 2D)."""
        m = self.density * self.grid.cell_volume * self._face_eps * self._vel
        return np.array([m[s].sum() for s in self._slices])

    def kinetic_energy(self) -> float:
        """sum over faces of rho eps u^2 / 2 * cell volume (J; per unit depth in 2D)."""
        return float(0.5 * self.density * self.grid.cell_volume
                     * np.sum(self._face_eps * self._vel ** 2))

    def divergence(self) -> np.ndarray:
        """Residual of continuity (eps^n - eps^{n-1})/dt + div(eps u) at the cell centres (1/s)."""
        return self._fraction_rate + self._divergence(self._face_eps * self._vel)

    # ---- checkpoints -----------------------------------------------------------------------------
    def to_state(self) -> dict:
        """Everything ``from_state`` needs to continue bit for bit (numpy arrays and floats):
        "velocity" the components one after another (flat), "pressure" and "fraction" in the
        grid's shape, the AB2 history "explicit_previous" (flat; empty before the first step)
        and "dt_previous", the last step's "fraction_rate" and "fraction_imbalance", "time"."""
        previous = self._explicit_previous
        return {"velocity": self._vel.copy(), "pressure": self.pressure.copy(),
                "fraction": self.fraction.copy(), "time": self.time,
                "explicit_previous": np.empty(0) if previous is None else previous.copy(),
                "dt_previous": self._dt_previous, "fraction_rate": self._fraction_rate.copy(),
                "fraction_imbalance": self.fraction_imbalance}

    def from_state(self, state: dict) -> None:
        """Restore a ``to_state`` dict of a fluid on the same grid."""
        for key, like in (("velocity", self._vel), ("pressure", self.pressure),
                          ("fraction", self.pressure), ("fraction_rate", self._fraction_rate)):
            if np.shape(state[key]) != like.shape:
                raise ValueError(f"state[{key!r}] has shape {np.shape(state[key])}, this fluid "
                                 f"{like.shape}: the state is of another grid")
        self._vel[:] = state["velocity"]
        self.pressure = np.array(state["pressure"], dtype=float)
        self._eps.reshape(-1)[:] = np.asarray(state["fraction"], dtype=float).ravel()
        self._face_eps = self._faces_of(self.fraction)
        self.time = float(state["time"])
        previous = np.asarray(state["explicit_previous"], dtype=float)
        self._explicit_previous = previous.copy() if previous.size else None
        self._dt_previous = float(state["dt_previous"])
        self._fraction_rate = np.array(state["fraction_rate"], dtype=float)
        self.fraction_imbalance = float(state["fraction_imbalance"])


def _face_mean(cells: np.ndarray, a: int) -> np.ndarray:
    """A cell field on the faces of component a: the mean of the two cells, the adjacent one on walls."""
    pad = [(0, 0)] * cells.ndim
    pad[a] = (1, 1)
    padded = np.pad(cells, pad, mode="edge")
    lo = [slice(None)] * cells.ndim
    hi = [slice(None)] * cells.ndim
    lo[a], hi[a] = slice(0, -1), slice(1, None)
    return 0.5 * (padded[tuple(lo)] + padded[tuple(hi)])


def _interior_mask(grid: UniformGrid, a: int) -> np.ndarray:
    """1 on the interior faces of component a, 0 on its wall faces."""
    mask = np.ones(grid.face_shape(a))
    wall = [slice(None)] * grid.dim
    wall[a] = [0, -1]
    mask[tuple(wall)] = 0.0
    return mask


def _check_walls(dim: int, walls, lid_velocity: float) -> dict:
    """The six (four in 2D) wall kinds, defaults filled in; ValueError naming a bad entry."""
    names = [n for n, (axis, _) in WALL_NAMES.items() if axis < dim]
    chosen = {n: DEFAULT_WALLS[n] for n in names}
    for name, kind in (walls or {}).items():
        if name not in names:
            raise ValueError(f"walls: unknown wall {name!r} in {dim}D; the walls are {names}")
        if kind not in WALL_KINDS:
            raise ValueError(f"walls[{name!r}] = {kind!r}; choose one of {WALL_KINDS}")
        if kind == "lid" and name != "top":
            raise ValueError(f"walls[{name!r}] = 'lid': only the top wall can be the moving lid")
        chosen[name] = kind
    if lid_velocity != 0.0 and chosen["top"] != "lid":
        raise ValueError(f"lid_velocity = {lid_velocity} needs walls['top'] = 'lid' "
                         f"(top is {chosen['top']!r})")
    return chosen
