"""The simulation object: state, pair list, walls, coupling, and the stepping loop."""
from __future__ import annotations

from typing import Callable

import numpy as np

from dem.contacts import contact_kernel
from dem.coupling import Coupling, CouplingProvider
from dem.grains import Grains
from dem.integrate import integrator
from dem.material import Material
from dem.submodels import history_layout
from dem.timestep import check_time_step
from dem.walls import Walls

#: Default pair-list skin in units of the smallest mobile radius.  Measured on the
#: paper scene (kernel time per step, five phases of a run): 0.2 and 0.4 rebuild
#: too often while grains bounce (up to 35 % slower at 0.2), 0.8 and 1.2 list more
#: non-touching pairs once the pile rests; 0.6 is the best or within 1 % of it.
SKIN_RADII = 0.6

#: Mobile grains from which the stepping loops run on two threads (dem.integrate, threaded;
#: the pair loop in the sides of dem.neighbours.split_pairs).  Chosen by the count alone, not
#: by the machine's cores, so that a case gives the same bits on any machine of one build.
#: Measured (docs/performance.md, model 5, DEM kernel time): a lattice bed of 10^5 grains
#: 1.6x faster on two threads, a poured one of 10^4 (cases/wide2d.toml) 7 %, the 3D
#: experiment's 4620 poured grains 1.2-1.4x *slower*: a poured bed's grain indices run
#: across the cut, so the two threads write the same cache lines, and each of the three
#: parallel regions of a step costs ~15 us to wake with OMP_WAIT_POLICY=PASSIVE (hybrid).
THREADED_FROM = 20000


class Simulation:
    """A DEM scene advanced in time.

    grains: the state (modified in place); material: contact law (dem.material.Material:
    its ``contact_model()`` gives the named sub-models); dt (s);
    gravity (m/s^2, a D-vector: (0, -g) in 2D, (0, -g, 0) in 3D); walls: flat walls (of
    the grains' dimension D); skin (m): pair-list skin,
    default SKIN_RADII x the smallest mobile radius; provider: sets the coupling arrays
    every ``coupling_steps`` steps (None: no coupling); threaded: the pair loop split over
    threads (dem.neighbours.split_pairs; None: from THREADED_FROM mobile grains on).
    """

    def __init__(self, grains: Grains, material: Material, dt: float,
                 gravity=(0.0, -9.81), walls: Walls | None = None, skin: float | None = None,
                 provider: CouplingProvider | None = None, coupling_steps: int = 10,
                 density: float | None = None, threaded: bool | None = None):
        self.grains = grains
        self.material = material
        self.dt = float(dt)
        mobile = grains.mobile
        r_min = float(grains.radius[mobile].min()) if mobile.any() else float(grains.radius.min())
        if density is None:
            i = int(np.argmin(np.where(mobile, grains.radius, np.inf)))
            density = grains.mass[i] / (4.0 / 3.0 * np.pi * grains.radius[i] ** 3)
        check_time_step(self.dt, material, r_min, density)
        dim = grains.dimension
        #: whether the stepping loops run split over threads (see THREADED_FROM)
        self.threaded = (int(np.count_nonzero(mobile)) >= THREADED_FROM if threaded is None
                         else bool(threaded))
        self.gravity = np.asarray(gravity, dtype=np.float64)
        self.walls = walls if walls is not None else Walls(np.zeros((0, dim)), np.zeros((0, dim)))
        for name, shape in (("gravity", self.gravity.shape), ("walls", self.walls.point.shape[1:]),
                            ("walls' normals", self.walls.normal.shape[1:])):
            if shape != (dim,):
                raise ValueError(f"the {name} of a {dim}D scene must be {dim}-vectors, not of "
                                 f"shape {shape}")
        self.skin = SKIN_RADII * r_min if skin is None else float(skin)
        self.provider = provider
        self.coupling_steps = int(coupling_steps)
        self.coupling = Coupling.zeros(grains.count, dim)
        self.time = 0.0
        self.step = 0
        self.rebuilds = 0
        n = grains.count
        model = material.contact_model()
        #: the sub-models' coefficient vectors, the ``law`` argument of the compiled loops
        self._law = model.coefficients()
        self._kernel = contact_kernel(model.composition(), dim)
        self._integrator = integrator(self._kernel, dim, self.threaded)
        #: entries of a contact's history row (dem.submodels.history_layout)
        self._hist_width = history_layout(dim)[3]
        self.force = np.zeros((n, dim))
        #: impulse (N s) the coupling's resistance has given each grain since the last reset
        self.resistance_impulse = np.zeros((n, dim))
        self._old_ext = np.zeros((n, dim))
        self.torque = np.zeros(grains.omega.shape)
        self.n_contacts = np.zeros(n, np.int64)
        self.n_fixed_contacts = np.zeros(n, np.int64)
        self.wall_hist = np.zeros((n, self._hist_width * self.walls.count))
        #: the walls' edges and velocities (dem.walls.Walls.motion), moved as the grains step
        self.wall_motion = self.walls.motion.copy()
        self.pair_i = np.zeros(0, np.int64)
        self.pair_j = np.zeros(0, np.int64)
        self._keys = np.zeros(0, np.int64)
        self.hist = np.zeros(0)
        self.rebuild()
        self.refresh_coupling()
        self.recompute_forces()

    # -- state changes ---------------------------------------------------
    def rebuild(self) -> None:
        """Rebuild the pair list, carrying the contact history over.

        Also tabulates each pair's contact coefficients (from radius, mass and
        fixed): change those only followed by a rebuild.
        """
        g = self.grains
        self.pair_i, self.pair_j, self._keys, self._pair_coef, self.hist = (
            self._integrator.refresh_pairs(g.pos, g.radius, g.mass, g.fixed, self.skin,
                                           self._law, self._keys, self.hist))
        self._pos_at_build = g.pos.copy()
        self._resplit()
        self.rebuilds += 1

    def _resplit(self) -> None:
        """The split of the pair list for the threaded loops (dem.integrate, ``split``): a
        function of the pair list and the positions it was built at."""
        self._split = self._integrator.split(self.pair_i, self.pair_j, self._pos_at_build,
                                             self.grains.fixed)

    def set_walls(self, walls: Walls) -> None:
        self.walls = walls
        self.wall_hist = np.zeros((self.grains.count, self._hist_width * walls.count))
        self.wall_motion = walls.motion.copy()
        self.recompute_forces()

    def recompute_forces(self) -> None:
        """Evaluate F^n for the current state (after any change made from outside)."""
        g = self.grains
        self._kernel.compute_forces(g.pos, g.vel, g.omega, g.radius, g.mass, g.fixed,
                                    self.gravity, self.coupling.force, self.pair_i, self.pair_j,
                                    self._pair_coef, self.hist, self.walls.point,
                                    self.walls.normal, self.wall_motion, self.wall_hist,
                                    self.dt, self._law,
                                    self.force, self.torque, self.n_contacts,
                                    self.n_fixed_contacts)

    def refresh_coupling(self) -> None:
        """Ask the provider for new coupling arrays; F^n follows the new external force."""
        if self.provider is None:
            return
        np.copyto(self._old_ext, self.coupling.force)
        self.provider.update(self, self.coupling)
        # fixed grains carry no external force, so their rows change by zero
        self.force += self.coupling.force
        self.force -= self._old_ext

    def set_provider(self, provider: CouplingProvider | None) -> None:
        self.provider = provider
        self.coupling = Coupling.zeros(self.grains.count, self.grains.dimension)
        self.refresh_coupling()
        self.recompute_forces()

    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """The grain contacts of the current state: pairs (k, 2) of grain indices (i < j;
        fixed grains such as the base have indices too) and their normal force F_n (k,) in N
        (eq. 1; positive pushes the two apart).  Wall contacts are not listed.  Reads the
        state only: a run continues bit for bit whether or not this is called."""
        touching, fn = self._kernel.normal_forces(self.grains.pos, self.grains.vel,
                                                  self.grains.radius, self.pair_i, self.pair_j,
                                                  self._pair_coef, self.hist, self._law)
        return np.column_stack([self.pair_i[touching], self.pair_j[touching]]), fn[touching]

    # -- state marks -------------------------------------------------------
    def snapshot(self) -> dict:
        """Copies of everything that evolves (grain state, pair list and contact history,
        coupling arrays, clocks): ``restore`` of it continues bit for bit from here."""
        snap = {"time": self.time, "step": self.step, "rebuilds": self.rebuilds}
        for owner, obj in (("", self), ("grains.", self.grains), ("coupling.", self.coupling)):
            for name, value in vars(obj).items():
                if isinstance(value, np.ndarray):
                    snap[owner + name] = value.copy()
        return snap

    def restore(self, snap: dict) -> None:
        """Return to the state of ``snapshot()`` (arrays are copied back in place or rebound)."""
        self.time, self.step, self.rebuilds = snap["time"], snap["step"], snap["rebuilds"]
        for key, value in snap.items():
            owner, _, name = key.rpartition(".")
            obj = {"": self, "grains": self.grains, "coupling": self.coupling}.get(owner)
            if obj is None or not isinstance(value, np.ndarray):
                continue
            current = getattr(obj, name)
            if isinstance(current, np.ndarray) and current.shape == value.shape:
                np.copyto(current, value)
            else:
                setattr(obj, name, value.copy())
        width = self._hist_width
        if (self.hist.shape != (width * self.pair_i.shape[0],)
                or self.wall_hist.shape != (self.grains.count, width * self.walls.count)):
            raise ValueError(f"the snapshot's contact history (pairs {self.hist.shape}, walls "
                             f"{self.wall_hist.shape}) does not hold {width} entries per contact: "
                             f"it is the snapshot of another version of the engine")
        self._resplit()             # it follows from the restored pair list (not saved)

    # -- stepping ----------------------------------------------------------
    def _advance(self, n_steps: int) -> None:
        g, c, w = self.grains, self.coupling, self.walls
        (k, self.pair_i, self.pair_j, self._keys, self._pair_coef, self.hist,
         *split) = self._integrator.advance(
                n_steps, self.dt, g.pos, g.vel, g.omega, g.radius, g.mass, g.inertia, g.fixed,
                self.gravity, c.force, c.resistance, c.ref_velocity, c.added_mass, self.pair_i,
                self.pair_j, self._keys, self._pair_coef, self.hist, *self._split,
                self._pos_at_build,
                self.skin, w.point, w.normal, self.wall_motion, self.wall_hist, self._law,
                self.force,
                self.torque, self.n_contacts, self.n_fixed_contacts, self.resistance_impulse)
        self._split = tuple(split)
        self.rebuilds += k
        self.step += n_steps
        self.time = self.step * self.dt

    def run(self, n_steps: int, observer: Callable[["Simulation"], bool | None] | None = None) -> int:
        """Advance ``n_steps`` steps, refreshing the coupling every ``coupling_steps``.

        ``observer(sim)`` is called after every coupling interval; if it returns
        True the run stops there.  Returns the number of steps taken.
        """
        taken = 0
        while taken < n_steps:
            k = min(self.coupling_steps, n_steps - taken)
            if taken > 0 and self._asks():
                self.refresh_coupling()
            self._advance(k)
            taken += k
            if observer is not None and observer(self):
                break
        if self._asks():
            self.refresh_coupling()
        return taken

    def _asks(self) -> bool:
        """Whether a coupling refresh is due: a provider that is not steady (see
        dem.coupling.CouplingProvider; a steady one's arrays stand as they were set)."""
        return self.provider is not None and not getattr(self.provider, "steady", False)
