"""How good are the cheap fluid models? Errors against the resolved reference, scene by scene.

At snapshots of the two-way coupled reference run, every cheap model is asked
what the fluid velocity at each grain is, given the reference's grain
positions, velocities and drag forces:

* the presets without a disturbance (STILL_FLUID) say u = 0;
* those with the Stokeslet one (STOKESLET) say what their own formulation computes from the
  positions and velocities (self-consistent RPY superposition, eq. 13);
* two diagnostic superpositions of the reference's *actual* drag forces F_j
  separate the dimension effect from the approximation: the paper's 3D
  Oseen kernel (eq. 14) with its mirror images, and the 2D Stokeslet
  G(r) = (-ln r I + r_hat r_hat) / (4 pi mu) of force F_j / depth with a
  negated image below the base -- the superposition consistent with the 2D
  reference.

The reference's own answer is the grid velocity interpolated to each grain
minus that grain's own contribution (the "j != i" of eq. 13): the response
of the discretised fluid, over one fluid step, to the grain's own force,
u_self,i = s F_i, with s measured once for the grid (see self_mobility).  Which fluid the
reference is follows [reference] physics (hybrid.core.ns_reference.choose_physics), and so does s
(reference_mobility): the Stokes/Brinkman solver's over its fixed step, or the Navier-Stokes
fluid's with its own kernel transfer, over the step it last took (its step is CFL-adaptive,
and from rest the first step's response is exactly proportional to its length).

Errors: relative L2 and maximum, over three groups of grains: near the base
(centre within 10 d), the cloud's core (phi at or above the median of the
others) and its edge (the rest).
"""
from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from hybrid.forces.disturbance import StokesletDisturbance
from hybrid.forces.model import models_text, presets_with
from hybrid.core.scene import reference_solver

GROUPS = ("core", "edge", "near_base")
#: the predictions of the presets without a disturbance (u = 0) and with the Stokeslet one
STILL_FLUID = f"none ({models_text(presets_with(disturbed=False))})"
STOKESLET = (f"Stokeslet, {models_text(presets_with(disturbance='stokeslet'), between=' and ')} "
             f"(self-consistent RPY, own forces)")
NEAR_BASE = 10.0          # grain diameters


def self_mobility(solver_factory, point: np.ndarray, offsets: int = 3) -> float:
    """s (m/s per N of in-plane force per unit depth): response at a point to its own force.

    One fluid step from rest of a fresh solver (``solver_factory()``) with a
    unit force per unit depth spread at ``point`` shifted by sub-cell offsets;
    the mean of the interpolated velocity along the force, in both directions.
    """
    vals = []
    for k in range(offsets):
        for axis in (0, 1):
            s = solver_factory()
            frac = (k + 0.5) / offsets
            p = np.array([[point[0] + frac * s.grid.dx, point[1] + frac * s.grid.dy]])
            f = np.zeros((1, 2))
            f[0, axis] = 1.0
            s.step(force=s.spread(p, f))
            vals.append(s.interpolate(p)[0, axis])
    return float(np.mean(vals))


class _NavierStokesProbe:
    """The Navier-Stokes source's fluid and kernel transfer behind self_mobility's solver
    interface (grid.dx, grid.dy, spread, step, interpolate), over a step of ``dt`` (s)."""

    def __init__(self, source, dt: float):
        self.ns, self.transfer, self.dt = source.ns, source.transfer, dt
        dx, dy = source.ns.grid.spacing[:2]
        self.grid = SimpleNamespace(dx=dx, dy=dy)

    def spread(self, p, f):
        return self.transfer.spread(self.transfer.stencils(p), f)

    def step(self, force):
        self.ns.step(self.dt, force=force)

    def interpolate(self, p):
        return self.transfer.interpolate(self.transfer.stencils(p), self.ns.velocity)


@dataclass(frozen=True)
class ReferenceMobility:
    """The reference fluid's self-mobility for a case: physics ("stokes" | "navier-stokes")
    and why (hybrid.core.ns_reference.choose_physics); value: s (m/s per N/m) for the Stokes
    solver's fixed step, or s per second of fluid step ((m/s per N/m) / s) for the
    Navier-Stokes one, whose step varies (see at)."""
    physics: str
    why: str
    value: float

    def at(self, source) -> float:
        """s (m/s per N/m) for the fluid-velocity source's last step (its UpdateClock)."""
        return self.value * source.schedule.current if self.physics == "navier-stokes" else self.value


def reference_mobility(case, cell_size: float | None = None, model: int | None = None) -> ReferenceMobility:
    """The self-mobility of the reference fluid [reference] physics chooses for the case
    (2D), measured at mid-height on the release axis as self_mobility does."""
    from hybrid.core import ns_reference  # py-pde: slow to import
    physics, why = ns_reference.choose_physics(case, model)
    point = np.array([0.0, 0.5 * case.reference.height])
    if physics == "stokes":
        return ReferenceMobility(physics, why, self_mobility(lambda: reference_solver(case, cell_size), point))
    probe = ns_reference.source_of(case, why, cell_size)
    # the step from rest the source would take (NavierStokesFluid._step_length at u = 0)
    dt = min(probe.cfl * probe.ns.stable_dt(1.0), probe.max_dt)
    s = self_mobility(lambda: _NavierStokesProbe(ns_reference.source_of(case, why, cell_size), dt), point)
    return ReferenceMobility(physics, why, s / dt)


def _pair_sum(pos, force, wall_y, kernel, self_image):
    """sum_j [K(x_i - x_j) - K(x_i - x_j*)] F_j over j != i; the own image (j = i) only if
    self_image.  kernel(r, r2, live) returns (a, b) with K = a I + b r r^T, zero where not live."""
    img = pos.copy()
    img[:, 1] = 2.0 * wall_y - img[:, 1]
    u = np.zeros_like(pos)
    eye = np.eye(len(pos), dtype=bool)
    for src, sign in ((pos, 1.0), (img, -1.0)):
        r = pos[:, None, :] - src[None, :, :]
        r2 = np.sum(r * r, axis=2)
        live = ~eye if (sign > 0 or not self_image) else np.ones_like(eye)
        r2s = np.where(live, r2, 1.0)
        a, b = kernel(r2s)
        a, b = np.where(live, a, 0.0), np.where(live, b, 0.0)
        proj = b * np.einsum("ijk,jk->ij", r, force)
        u += sign * (a @ force + np.einsum("ij,ijk->ik", proj, r))
    return u


def stokeslet_2d(pos, force_per_depth, mu, wall_y):
    """2D Stokeslet sum, G = (-ln r I + r r^T / r^2) / (4 pi mu), each source paired with its
    negated image about y = wall_y so that the log's length scale cancels; j != i (no own
    image either, which would leave the scale in): u (N,2) m/s for forces per depth (N/m)."""
    u = _pair_sum(pos, force_per_depth, wall_y, lambda r2: (-0.5 * np.log(r2), 1.0 / r2), False)
    return u / (4.0 * np.pi * mu)


def oseen_forces(pos, force, mu, wall_y, self_image=False):
    """3D Oseen (eq. 14) sum of forces F_j (N) with negated images: u (N,2) m/s, j != i."""
    kernel = lambda r2: (1.0 / np.sqrt(r2), r2 ** -1.5)
    return _pair_sum(pos, force, wall_y, kernel, self_image) / (8.0 * np.pi * mu)


def groups(pos, phi, diameter, wall_y=0.0) -> dict[str, np.ndarray]:
    """Masks of the three groups of grains."""
    near = (pos[:, 1] - wall_y) < NEAR_BASE * diameter
    rest = ~near
    cut = np.median(phi[rest]) if rest.any() else np.inf
    return {"core": rest & (phi >= cut), "edge": rest & (phi < cut), "near_base": near}


def errors(u_model, u_ref, masks) -> dict:
    """Relative L2 and max errors (and max |u_ref|) per group."""
    out = {}
    for name, m in masks.items():
        if not m.any():
            out[name] = {"grains": 0, "rel_l2": None, "max": None, "ref_max": None}
            continue
        diff = u_model[m] - u_ref[m]
        ref = float(np.linalg.norm(u_ref[m]))
        out[name] = {"grains": int(m.sum()),
                     "rel_l2": float(np.linalg.norm(diff)) / ref if ref > 0 else None,
                     "max": float(np.max(np.hypot(*diff.T))),
                     "ref_max": float(np.max(np.hypot(*u_ref[m].T)))}
    return out


class SnapshotComparer:
    """Evaluates the cheap models at snapshots of the coupled run.

    mu (Pa s), depth (m, out-of-plane), diameter (m), wall_y (m), mobility:
    the self-mobility s of the reference grid.
    """

    def __init__(self, mu, depth, diameter, mobility, wall_y=0.0, case_disturbance=None):
        self.mu, self.depth, self.diameter = mu, depth, diameter
        self.mobility = mobility
        self.wall_y = wall_y
        # one solve per snapshot, nothing held: the fixed clock's solve tolerance; the
        # case's [disturbance] kernel, zones and tolerance (None: StokesletDisturbance's own)
        ds = case_disturbance
        self._stokeslet = dict(clock="fixed") | ({} if ds is None else dict(
            kernel=ds.kernel, zones=ds.zones, tolerance=ds.tolerance))
        self.snapshots = []

    def __call__(self, time, pos, vel, u_grid, drag, phi):
        """drag (N,2): the drag force on each grain in the reference run (N)."""
        d = np.full(len(pos), self.diameter)
        f_fluid = -drag                                   # force the grain puts on the fluid
        u_ref = u_grid - self.mobility * f_fluid / self.depth
        st = StokesletDisturbance(solve="self-consistent", **self._stokeslet)
        predictions = {
            STILL_FLUID: np.zeros_like(u_ref),
            STOKESLET: st.fluid_velocity(pos, vel, d, np.zeros_like(pos)),
            "3D Oseen of the reference forces (eq. 14, images)": oseen_forces(pos, f_fluid, self.mu, self.wall_y),
            "2D Stokeslet of the reference forces (images)": stokeslet_2d(pos, f_fluid / self.depth, self.mu, self.wall_y),
        }
        masks = groups(pos, phi, self.diameter, self.wall_y)
        self.snapshots.append({"time": time,
                               "errors": {k: errors(v, u_ref, masks) for k, v in predictions.items()},
                               "ref_speed_median": float(np.median(np.hypot(*u_ref.T)))})
