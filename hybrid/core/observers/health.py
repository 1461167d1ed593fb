"""Health checks: after every output interval, that the state is still physically meaningful.

A run that fails one (non-finite values, an energy or speed blow-up, a grain off the base)
stops with status "failed" and the check's message (hybrid.core.run_loop.RunFailure); the
series and the last good state, the one before, are kept.
"""
from __future__ import annotations

import numpy as np

from hybrid.core.run_loop import Observer, RunFailure

#: a grain faster than this many times the free-fall speed from the bed's top to the base
#: (in vacuum: no grain of a fall through water can reach it) fails the run.  Measured over
#: 392 runs of the sweeps (docs/sensitivity.md, docs/section5.md): every sound run stays
#: below 1.0 x (1.78 m/s at most, 1.75 m/s free fall), every blown-up model-4 run above
#: 4.7 x (8.3-45 m/s), while its kinetic energy stayed below the energy check's limit
SPEED_LIMIT_FACTOR = 3.0
#: the kinetic energy limit, in multiples of all the potential energy the fall can release
ENERGY_LIMIT_FACTOR = 10.0
#: the drop height's margin over the bed's top (m): the base grains' tops below y = 0
DROP_MARGIN = 0.01


class Health(Observer):
    """The checks of every output sample, for the ``n`` mobile grains (a discharge raises
    ``n`` as its grains enter: SceneRun keeps it)."""

    name = "health"

    def __init__(self, sim, n, case, top: float | None = None):
        """top (m): the height above the base the grains start from (default: the released
        bed's top, release_height + its height)."""
        g = sim.grains
        rho_f = case.fluid.density
        fluid_mass = rho_f * 4.0 / 3.0 * np.pi * g.radius[:n] ** 3
        if top is None:
            top = case.scene.release_height + float(np.ptp(g.pos[:n, 1]))
        drop = top + DROP_MARGIN
        self.energy_limit = ENERGY_LIMIT_FACTOR * float(
            np.sum((g.mass[:n] - fluid_mass) * sim.gravity[1] * -1.0)) * drop
        self.free_fall = float(np.sqrt(2.0 * np.linalg.norm(sim.gravity) * drop))
        self.speed_limit = SPEED_LIMIT_FACTOR * self.free_fall
        self.half_width = 0.5 * case.scene.base_width
        self.floor = float(np.min(g.pos[n:, 1] - g.radius[n:])) if g.count > n else -np.inf
        self.n = n

    def handle(self, run) -> None:
        self.check(run.sim)

    def check(self, sim) -> None:
        """Raise RunFailure, naming what and when, if the state is no longer meaningful."""
        g = sim.grains
        n = self.n
        if not (np.all(np.isfinite(g.pos[:n])) and np.all(np.isfinite(g.vel[:n]))):
            raise RunFailure(f"non-finite grain positions or velocities at t = {sim.time:.5f} s")
        ke = 0.5 * float(np.sum(g.mass[:n] * np.sum(g.vel[:n] ** 2, axis=1)))
        if ke > self.energy_limit:
            raise RunFailure(f"energy blow-up at t = {sim.time:.5f} s: kinetic energy {ke:.3g} J is "
                             f"over {ENERGY_LIMIT_FACTOR:g}x all the potential energy the fall "
                             f"can release ({self.energy_limit / ENERGY_LIMIT_FACTOR:.3g} J)")
        fastest = float(np.sqrt(np.max(np.sum(g.vel[:n] ** 2, axis=1)))) if n else 0.0
        if fastest > self.speed_limit:
            raise RunFailure(f"speed blow-up at t = {sim.time:.5f} s: a grain moves at "
                             f"{fastest:.3g} m/s, over {SPEED_LIMIT_FACTOR:g}x the free-fall speed "
                             f"from the bed's top to the base ({self.free_fall:.3g} m/s): the "
                             f"coupled fluid force went unstable. With the hydrodynamic drag and "
                             f"the disturbance (model 4) refresh the drag more often: [run] "
                             f"coupling_steps = 2 (docs/stability.md)")
        lateral = g.pos[:n, [0] + ([2] if g.pos.shape[1] == 3 else [])]   # x; and z in 3D
        if np.any(np.abs(lateral) > self.half_width) or np.any(g.pos[:n, 1] < self.floor):
            where = "|x|" if g.pos.shape[1] == 2 else "|x| or |z|"
            raise RunFailure(f"a grain left the base ({where} > {self.half_width} m) at t = "
                             f"{sim.time:.4f} s; raise [scene] base_width")
