"""The threaded stepping loops (dem.integrate, threaded=True; docs/performance.md): the pair
list's split into sides is a partition whose sides touch disjoint grains, the result does
not depend on the number of threads (a data race would make it depend on the timing), and it
is the one-thread loop's result up to the rounding of another summation order."""
from __future__ import annotations

import numba
import numpy as np
import pytest

from dem.contacts import SIDES
from dem.engine import THREADED_FROM, Simulation
from dem.grains import Grains
from dem.material import Material
from dem.neighbours import build_pairs, split_pairs
from dem.walls import Walls

R = 0.5e-3                  # m
RHO = 2400.0                # kg/m^3
STEPS = 400                 # steps of 5 us: the pile's grains collide, bounce and roll


def falling_pile(dimension: int, threaded: bool, n_side: int = 14) -> Simulation:
    """n_side^2 grains (2D rows; 3D a 7-high block) jittered off a lattice, falling on a fixed
    row and a floor with spins, so that contacts open, close, slide and roll over the run."""
    rng = np.random.default_rng(5)
    n = n_side * n_side
    k = np.arange(n)
    if dimension == 2:
        pos = np.column_stack([(k % n_side) * 2.1 * R, 3 * R + (k // n_side) * 2.1 * R])
        base = np.column_stack([np.arange(-2, n_side + 2) * 2 * R, np.zeros(n_side + 4)])
        floor = Walls(np.array([[0.0, -R]]), np.array([[0.0, 1.0]]))
        gravity = (0.0, -9.81)
    else:
        side = 7
        pos = np.column_stack([(k % side) * 2.1 * R, 3 * R + (k // (side * side)) * 2.1 * R,
                               ((k // side) % side) * 2.1 * R])
        g = np.arange(-1, side + 1) * 2 * R
        base = np.array([[x, 0.0, z] for x in g for z in g])
        floor = Walls(np.array([[0.0, -R, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
        gravity = (0.0, -9.81, 0.0)
    pos = pos + rng.uniform(-0.02 * R, 0.02 * R, pos.shape)
    vel = rng.normal(0.0, 0.05, pos.shape)
    all_pos = np.vstack([pos, base])
    fixed = np.r_[np.zeros(len(pos), int), np.ones(len(base), int)]
    grains = Grains.create(all_pos, R, RHO, vel=np.vstack([vel, np.zeros(base.shape)]),
                           fixed=fixed)
    grains.omega[:len(pos)] = rng.normal(0.0, 50.0, grains.omega[:len(pos)].shape)
    return Simulation(grains, Material(3.0e7, 0.3, 0.5, 0.5), 5e-6, gravity=gravity,
                      walls=floor, threaded=threaded, coupling_steps=50)


def run_on(threads: int, dimension: int) -> Simulation:
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        sim = falling_pile(dimension, threaded=True)
        sim.run(STEPS)
    finally:
        numba.set_num_threads(before)
    return sim


@pytest.mark.parametrize("dimension", [2, 3])
def test_the_split_is_a_partition_into_sides_of_disjoint_grains(dimension):
    sim = falling_pile(dimension, threaded=True)
    g = sim.grains
    pair_i, pair_j, _ = build_pairs(g.pos, g.radius, g.fixed, sim.skin)
    order, bounds = split_pairs(pair_i, pair_j, g.pos, g.fixed, SIDES)
    assert np.array_equal(np.sort(order), np.arange(len(pair_i)))      # each pair once
    assert bounds[0] == 0 and np.all(np.diff(bounds) >= 0) and bounds[-1] <= len(order)
    grains_of = []
    for c in range(SIDES):
        taken = order[bounds[c]:bounds[c + 1]]
        assert np.all(np.diff(taken) > 0)                               # ascending
        grains_of.append(set(pair_i[taken]) | set(pair_j[taken]))
        assert len(taken) > 0.3 * len(order)                            # the sides balance
    assert not grains_of[0] & grains_of[1]                              # no grain on both
    across = order[bounds[SIDES]:]
    assert np.all(np.diff(across) > 0)
    assert all(i in grains_of[0] or j in grains_of[0] or i not in grains_of[1]
               for i, j in zip(pair_i[across], pair_j[across]))


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="one thread on this machine")
@pytest.mark.parametrize("dimension", [2, 3])
def test_one_and_two_threads_give_the_same_bits(dimension):
    """Exact by construction: every grain and pair gets the same arithmetic in the same order
    on any number of threads (in one process on one machine)."""
    one, two = run_on(1, dimension), run_on(2, dimension)
    assert one.rebuilds > 1                                             # the list was rebuilt
    assert np.count_nonzero(one.hist) > 10                              # contacts slid
    for name in ("pos", "vel", "omega"):
        assert np.array_equal(getattr(one.grains, name), getattr(two.grains, name)), name
    for name in ("force", "torque", "hist", "wall_hist", "n_contacts"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name


@pytest.mark.parametrize("dimension", [2, 3])
def test_threaded_is_the_one_thread_loop_up_to_rounding(dimension):
    """The split sums each grain's pairs in another order, so the two differ by rounding only:
    after 100 steps (the first contacts) to 1e-12 of the distance moved; an error in a pair's
    force (a missed or doubled pair) would be of order 1."""
    sims = []
    for threaded in (False, True):
        sim = falling_pile(dimension, threaded)
        start = sim.grains.pos.copy()
        sim.run(100)
        sims.append(sim)
    plain, split = sims
    moved = np.abs(plain.grains.pos - start).max()
    assert moved > 0.01 * R
    # a pair at the contact's edge to within rounding may count on one side and not on the
    # other (2 counts); a missed or doubled pair of the split would change many
    assert abs(int(plain.n_contacts.sum()) - int(split.n_contacts.sum())) <= 2
    assert plain.n_contacts.sum() > 10                                  # contacts made
    np.testing.assert_allclose(split.grains.pos, plain.grains.pos, rtol=0, atol=1e-12 * moved)
    scale = np.abs(plain.grains.vel).max()
    np.testing.assert_allclose(split.grains.vel, plain.grains.vel, rtol=0, atol=1e-9 * scale)


def test_a_scene_is_threaded_by_its_mobile_grain_count_not_by_the_machine():
    def row(n):
        return Grains.create(np.column_stack([np.arange(n) * 3 * R, np.zeros(n)]), R, RHO)
    material = Material(3.0e7, 0.3, 0.5, 0.5)
    assert not Simulation(row(THREADED_FROM - 1), material, 5e-6).threaded
    assert Simulation(row(THREADED_FROM), material, 5e-6).threaded
