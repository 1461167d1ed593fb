"""Bed preparation, the protocol of paper Fig. 4: pour, settle, compress with a grain wall, resettle.

The resettle ends the bed in one of two states (PourProtocol.release_state): "pressed", the
lid stopped where the compression ended and the bed resettled under it, then the lid
removed with the bed (the elastic energy the lid pressed in stays in its contacts:
dem.elastic measures it); "relaxed", after that the lid is lifted off and the bed resettles
under gravity alone, to rest, before it is stored (the experiment packs its sand by hand:
nothing presses on it when the panel opens).

Dry (no fluid): a viscous damper towards rest speeds settling up; it acts
through the ordinary coupling interface and is removed afterwards.  In 3D the container is
square, container_width in x and z (dem.walls.Walls.square), and the compression wall a
square grid of wall_grain_count x wall_grain_count fixed grains covering it.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Callable

import numpy as np

from dem.coupling import ViscousDamper
from dem.engine import Simulation
from dem.grains import Grains
from dem.material import Material
from dem.walls import Walls


#: the states a prepared bed is stored in (PourProtocol.release_state)
RELEASE_STATES = ("pressed", "relaxed")


class PourError(ValueError):
    """The grains do not fit the container: the random pour found no free place."""


@dataclass(frozen=True)
class PourProtocol:
    """Parameters of Fig. 4 (SI units).

    container_width, container_height: the container the grains are poured in (m; in 3D
    container_width in x and in z);
    wall_grain_count, wall_grain_diameter: the rigid compression wall (-, m): a row of
    wall_grain_count grains across the container (2D), a square grid of wall_grain_count^2
    (3D);
    compression_force: total contact force on the wall that ends compression (N);
    wall_speed: descent speed of the wall (m/s); settle_speed: a stage ends when
    every grain is slower than this (m/s); max_settle_time: longest stage (s);
    damping_time: relaxation time of the settling damper (s);
    release_state: "pressed" (stored as resettled under the stopped lid) or "relaxed" (the
    lid lifted off, resettled under gravity alone); see the module docstring.
    """
    container_width: float = 0.01
    container_height: float = 0.1
    wall_grain_count: int = 5
    wall_grain_diameter: float = 2e-3
    compression_force: float = 0.05
    wall_speed: float = 0.02
    settle_speed: float = 2e-3
    max_settle_time: float = 1.5
    damping_time: float = 0.02
    release_state: str = "pressed"

    def __post_init__(self):
        if self.release_state not in RELEASE_STATES:
            raise ValueError(f"release_state {self.release_state!r} must be one of "
                             + ", ".join(map(repr, RELEASE_STATES)))


def random_pour(n: int, diameter: float, width: float, height: float,
                rng: np.random.Generator, max_tries: int = 200000,
                dimension: int = 2) -> np.ndarray:
    """Random non-overlapping centres (n, D) in [-width/2, width/2] x [0, height] (m), and
    [-width/2, width/2] in z in 3D (D = ``dimension``): random sequential addition, each try
    checked against the grains already placed in the 3^D cells of side ``diameter`` around it
    (O(n) in all)."""
    r = 0.5 * diameter
    low = [-0.5 * width + r, r, -0.5 * width + r][:dimension]
    high = [0.5 * width - r, height - r, 0.5 * width - r][:dimension]
    pos = np.empty((n, dimension))
    cells: dict[tuple, list[int]] = {}
    around = list(itertools.product((-1, 0, 1), repeat=dimension))
    placed = 0
    tries = 0
    while placed < n:
        tries += 1
        if tries > max_tries:
            raise PourError(f"cannot pour {n} grains of {diameter} m into a {width} x {height} m "
                             f"container without overlap: make the container taller")
        p = rng.uniform(low, high)
        cell = tuple(int(c) for c in np.floor(p / diameter))
        near = [k for off in around for k in cells.get(tuple(map(sum, zip(cell, off))), ())]
        if near and np.min(np.sum((pos[near] - p) ** 2, axis=1)) < diameter ** 2:
            continue
        pos[placed] = p
        cells.setdefault(cell, []).append(placed)
        placed += 1
    return pos


class PreparationStopped(KeyboardInterrupt):
    """The ``stop`` callable of :func:`prepare_bed` asked the preparation to end."""


def _step(sim: Simulation, steps: int, stop: Callable[[], bool]) -> None:
    """``steps`` steps of ``sim`` unless ``stop()`` says to end (then PreparationStopped)."""
    if stop():
        raise PreparationStopped("the bed preparation was asked to stop")
    sim.run(steps)


def _settle(sim: Simulation, speed: float, max_time: float, check_steps: int,
            stop: Callable[[], bool]) -> bool:
    """Run until every mobile grain is slower than ``speed``; False if max_time ran out."""
    t_stop = sim.time + max_time
    mobile = sim.grains.mobile
    while sim.time < t_stop:
        _step(sim, check_steps, stop)
        if np.sqrt(np.max(np.sum(sim.grains.vel[mobile] ** 2, axis=1))) < speed:
            return True
    return False


def prepare_bed(n: int, diameter: float, density: float, material: Material, dt: float,
                gravity: float, protocol: PourProtocol, seed: int,
                progress: Callable[[str], None] = lambda s: None,
                stop: Callable[[], bool] = lambda: False, dimension: int = 2) -> Grains:
    """Prepare a lightly compacted bed of ``dimension`` 2 or 3; returns the grains at rest
    (container frame, floor y = 0, centred on x = 0, and z = 0 in 3D).

    ``stop()`` is asked before every 2 ms of the pour: True ends it with PreparationStopped
    (a KeyboardInterrupt), so that a caller's signal handler can only note a signal and the
    preparation still ends promptly and at a known point (a KeyboardInterrupt raised by the
    signal itself can land inside numba's compiler, which does not always let it out)."""
    p = protocol
    rng = np.random.default_rng(seed)
    bed = Grains.create(random_pour(n, diameter, p.container_width, p.container_height, rng,
                                    dimension=dimension), 0.5 * diameter, density)
    walls = Walls.square(p.container_width, dimension)
    down = np.zeros(dimension)
    down[1] = -1.0
    check = max(1, int(round(2e-3 / dt)))
    sim = Simulation(bed, material, dt, gravity=gravity * down, walls=walls,
                     provider=ViscousDamper(p.damping_time), coupling_steps=check)
    progress("pour: settling")
    settled = _settle(sim, p.settle_speed, p.max_settle_time, check, stop)
    top = float(np.max(bed.pos[:, 1] + bed.radius))
    progress(f"settled at t = {sim.time:.3f} s (fill height {top * 1e3:.1f} mm"
             + ("" if settled else ", not fully still") + "); compressing")

    # rigid wall of grains, resting just above the bed, moving down
    rw = 0.5 * p.wall_grain_diameter
    xs = -0.5 * p.container_width + rw + np.arange(p.wall_grain_count) * (
        (p.container_width - 2 * rw) / max(p.wall_grain_count - 1, 1))
    lid = np.array([c + (top + rw + 1e-5,) + z for c in itertools.product(xs)
                    for z in itertools.product(xs, repeat=dimension - 2)])
    wall = Grains.create(lid, rw, density, fixed=np.ones(len(lid)),
                         vel=np.tile(p.wall_speed * down, (len(lid), 1)))
    grains = Grains.concatenate([bed, wall])
    sim = Simulation(grains, material, dt, gravity=gravity * down, walls=walls,
                     provider=ViscousDamper(p.damping_time), coupling_steps=check)
    is_wall = grains.fixed != 0
    t_stop = sim.time + p.max_settle_time
    while sim.time < t_stop:
        _step(sim, check, stop)
        if np.sum(sim.force[is_wall, 1]) >= p.compression_force:     # bed pushes the wall up
            break
    grains.vel[is_wall] = 0.0
    progress(f"wall force {np.sum(sim.force[is_wall, 1]):.3g} N at t = {sim.time:.3f} s; resettling")
    sim.recompute_forces()
    _settle(sim, p.settle_speed, p.max_settle_time, check, stop)
    out = grains.select(~is_wall)
    if p.release_state == "relaxed":          # lift the lid off: resettle under gravity alone
        progress("lid lifted; resettling under gravity")
        sim = Simulation(out, material, dt, gravity=gravity * down, walls=walls,
                         provider=ViscousDamper(p.damping_time), coupling_steps=check)
        _settle(sim, p.settle_speed, p.max_settle_time, check, stop)
    out.vel[:] = 0.0
    out.omega[:] = 0.0
    return out
