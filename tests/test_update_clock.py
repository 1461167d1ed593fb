"""The disturbance's update clock (hybrid/forces/update_clock.py) against hand numbers and
against converged answers that are known independently.

* judge(): the step-size rule D_next = D clamp(0.8 tol / e, 1/4, 2), snapped down to whole
  coupling intervals; rejection over the tolerance, never at the shortest interval.
  (hold_stability_limit against the held mode's amplification: tests/test_stability.py)
* Pairs and a dilute cloud settling in a viscous fluid with the adaptive clock: their velocities
  follow the far-field Stokesian answer v = M F (M: the grand mobility built in
  test_stokeslet.py) to the requested accuracy, with fewer updates than a fixed clock needs.
"""
import math

import numpy as np
import pytest

from dem import Grains, Material, Simulation
from hybrid.forces import (AddedMass, FluidForces, ForceModel, HoldRejected, StokesDrag,
                           StokesletDisturbance, UpdateClock)
from test_stokeslet import MU as WATER_MU
from test_stokeslet import mobility_matrix, random_grains

D = 1.0e-3
QUANTUM = 5e-5


def clock(tol=0.03, first=2.5e-4, max_interval=2e-3):
    c = UpdateClock("adaptive", first, tol)
    c.bound(QUANTUM, 2, max_interval)
    return c


def test_accepts_and_grows_by_the_step_rule():
    """e = tol/4 over 0.25 ms: accepted; 0.8 (tol/e)^(1/2) = 1.6 -> 0.4 ms.
    e = 0.6 tol: 0.8 / 0.6^(1/2) = 1.033 -> 0.258 ms, snapped down to 0.25 ms (5 quanta)."""
    c = clock()
    assert c.judge(0.0075, 2.5e-4)
    assert c.current == pytest.approx(4.0e-4)
    assert c.judge(0.018, 2.5e-4)
    assert c.current == pytest.approx(2.5e-4)
    assert (c.accepted, c.rejected) == (2, 0)


@pytest.mark.parametrize("ratio, quanta", [(0.7, 19), (0.81, 17), (0.99, 16)])
def test_accepted_interval_near_the_tolerance_shrinks_the_next(ratio, quanta):
    """An accepted interval of 1 ms (20 quanta) with e between 0.64 and 1 x tol: the rule's
    factor 0.8 (tol/e)^(1/2) is below 1, so the next interval is shorter: 0.8 / 0.7^(1/2)
    = 0.956 -> 0.956 ms, 0.8 / 0.9 = 0.889 -> 0.889 ms, 0.8 / 0.99^(1/2) = 0.804 -> 0.804 ms,
    each snapped down to whole quanta (19, 17, 16)."""
    c = clock()
    assert c.judge(ratio * 0.03, 1e-3)
    assert c.current == pytest.approx(quanta * QUANTUM)
    assert (c.accepted, c.rejected) == (1, 0)


def test_rejects_over_tolerance_and_redoes_shorter():
    """e = 2 tol over 0.5 ms: rejected; 0.8 / 2^(1/2) = 0.566 -> 0.283 ms, snapped to 0.25 ms.
    e = 1.05 tol over 0.15 ms: 0.8 / 1.05^(1/2) -> 0.117 ms, which would snap back to
    0.15 ms... no: a redo is always at least one quantum shorter, 0.1 ms."""
    c = clock()
    assert not c.judge(0.06, 5e-4)
    assert c.current == pytest.approx(2.5e-4)
    assert not c.judge(0.0315, 1.5e-4)
    assert c.current == pytest.approx(1e-4)
    assert c.rejected == 2 and c.hold_errors == []


def test_hold_error_is_what_the_held_u_did_to_the_grains():
    """Two grains at 0.1 and 0.2 m/s; u was held 0.01 m/s off on the first, which took up 20 %
    of it (response 0.2), 0.02 m/s off on the second (response 0.5): e = |(0.002, 0.01)| /
    |(0.1, 0.2)| = 0.0456; a zero response (no drag) makes no error."""
    c = clock()
    v = np.array([[0.0, -0.1], [0.0, -0.2]])
    held = np.zeros((2, 2))
    new = np.array([[0.0, -0.01], [0.0, -0.02]])
    e = c.hold_error(new, held, v, np.array([0.2, 0.5]))
    assert e == pytest.approx(math.hypot(0.002, 0.01) / math.hypot(0.1, 0.2), rel=1e-12)
    assert c.hold_error(new, held, v, np.zeros(2)) == 0.0


def test_shortest_interval_is_accepted_and_counted():
    """At the shortest interval (2 quanta = 0.1 ms) an error over the tolerance cannot be
    redone: accepted, counted as floored, and the interval stays the shortest."""
    c = clock()
    assert c.judge(0.2, 1e-4)
    assert (c.accepted, c.rejected, c.floored) == (1, 0, 1)
    assert c.current == pytest.approx(1e-4)


def test_interval_never_exceeds_its_bounds():
    """Tiny errors double the interval until max_interval (the output interval) stops it;
    a stability limit below that caps it at STABILITY_SAFETY x the limit (snapped)."""
    c = clock(max_interval=1e-3)
    for _ in range(10):
        c.judge(1e-6, c.current)
    assert c.current == pytest.approx(1e-3)
    c.bound(QUANTUM, 2, 1e-3, stability_limit=7.3e-4)
    assert c.current == pytest.approx(math.floor(0.5 * 7.3e-4 / QUANTUM) * QUANTUM)


def test_fixed_clock_accepts_everything():
    c = UpdateClock("fixed", 2.5e-4, 0.03)
    c.bound(QUANTUM, 2, 2e-3)
    assert c.judge(0.9, 2.5e-4) and c.current == 2.5e-4


@pytest.mark.parametrize("bad", [dict(kind="smart"), dict(interval=-1.0), dict(interval=0.0),
                                 dict(hold_tolerance=0.0), dict(hold_tolerance=1.5)])
def test_clock_options_checked_where_constructed(bad):
    with pytest.raises(ValueError):
        UpdateClock(**{"kind": "adaptive", "interval": 2.5e-4, "hold_tolerance": 0.03, **bad})


# -- converged answers: far-field Stokesian dynamics, v = M F ------------------------------
MU = 1.08           # 1000 x water: tau = m/(3 pi mu d) ~ 0.12 ms, grains move ~um while settling
RHO, RHO_F, G = 2400.0, 1030.0, 9.81
#: global error of the dilute cloud's mean speed per sqrt(hold tolerance): 0.13 measured
#: for tolerances 0.1 to 0.001 (docs/stokeslet.md)
GLOBAL_ERROR_BOUND = 0.25


def settle(pos, clock_kind, hold_tolerance=0.03, steps=400, dt=2.5e-5, mu=MU):
    """Grains (their state after ``steps`` steps, released from rest at ``pos``; Stokes drag,
    RPY self-consistent disturbance, no walls in reach) and the disturbance object."""
    g = Grains.create(pos, 0.5 * D, RHO)
    dist = StokesletDisturbance(kernel="rpy", solve="self-consistent", zones="v", wall_y=-10.0,
                                clock=clock_kind, interval=0.0 if clock_kind == "fixed" else 1e-4,
                                hold_tolerance=hold_tolerance, tolerance=1e-12, speed_floor=0.0)
    ff = FluidForces(ForceModel(StokesDrag(), AddedMass("none"), dist), RHO_F, mu)
    sim = Simulation(g, Material(1e5, 0.3, 0.5, 0.5), dt, gravity=(0.0, -G), provider=ff,
                     coupling_steps=2)
    mark = None
    taken = 0
    while taken < steps:          # the driver's part (SceneRun._run_steps) in miniature
        try:
            def observe(s):
                nonlocal mark
                if ff.mark_due:
                    mark, ff.mark_due = (s.snapshot(), ff.mark()), False
            sim.run(steps - sim.step, observer=observe)
            taken = sim.step
        except HoldRejected:
            sim.restore(mark[0])
            ff.restore(mark[1], sim.dt)
            sim.refresh_coupling()
    return g, dist


def stokesian_velocity(pos, mu=MU):
    """v = M F for equal buoyant weights F = (m - m_f) g (down), RPY grand mobility (m/s);
    test_stokeslet's M is for water, and M scales as 1/mu."""
    m = mobility_matrix(pos, np.full(len(pos), D), "rpy") * (WATER_MU / mu)
    weight = (RHO - RHO_F) * math.pi * D ** 3 / 6 * G
    f = np.tile([0.0, -weight], len(pos))
    return (m @ f).reshape(-1, 2)


@pytest.mark.parametrize("offsets", [[[0.0, -1.0], [0.0, 1.0]], [[-1.5, 0.0], [1.5, 0.0]]],
                         ids=["one above the other", "side by side"])
def test_adaptive_clock_settles_pair_to_stokesian_answer(offsets):
    """Two grains 2 d / 3 d apart: terminal velocities equal M F to 1e-4 (1 % of the hold
    tolerance; measured 6e-5: the last update fell in the tail of the transient), while the
    adaptive clock (tolerance 1 %) needs far fewer updates than one per coupling interval (200)."""
    pos = np.array([0.0, 0.05]) + np.asarray(offsets) * D
    g, dist = settle(pos, "adaptive", hold_tolerance=0.01)
    np.testing.assert_allclose(g.vel, stokesian_velocity(pos), rtol=1e-4, atol=1e-8 * 1e-3)
    assert dist.updates < 60
    c = dist.schedule                  # every interval it could still shorten kept the tolerance
    assert all(e <= 0.01 for e, d in zip(c.hold_errors, c.intervals) if d > c.min_interval * 1.001)
    assert c.floored <= 10             # the rise from rest (~5 tau = 6 shortest intervals): 8 measured


def test_adaptive_clock_tracks_transient_of_a_dilute_cloud_to_its_tolerance():
    """A dilute cloud (16 grains, >= 4 d apart, mu = 10 x water: tau = 12 ms) released from rest:
    its mean settling speed at 2 tau, against a run updated at every coupling interval, has a
    global error that falls as the square root of the hold tolerance (3 % and 0.3 %), the
    tighter the costlier (both far cheaper than the fixed clock); at 10 tau the cloud falls at the Stokesian cloud speed mean(M F) of its
    configuration then, to within 3 % of the part of it that the disturbance makes."""
    mu = 10 * WATER_MU
    pos = random_grains(16, np.random.default_rng(3), width=30 * D, y0=0.05, height=30 * D,
                        min_sep=4 * D)
    tau = RHO * math.pi * D ** 3 / 6 / (3 * math.pi * mu * D)
    early = int(round(2 * tau / 2.5e-5))
    ref, fixed = settle(pos, "fixed", steps=early, mu=mu)
    v_ref = ref.vel[:, 1].mean()
    errors, updates = [], []
    for tol in (0.03, 0.003):
        g, dist = settle(pos, "adaptive", hold_tolerance=tol, steps=early, mu=mu)
        errors.append(abs(g.vel[:, 1].mean() - v_ref) / abs(v_ref))
        updates.append(dist.updates)
        assert errors[-1] < GLOBAL_ERROR_BOUND * math.sqrt(tol)
    # the hold is first order: global error ~ D while the controlled local error ~ D^2, so the
    # global error falls as tol^(1/2): by sqrt(10) = 3.2 for a tenfold tolerance (3.0 measured)
    assert errors[0] / errors[1] > 2.0
    assert updates[0] < updates[1] < fixed.updates
    late, _ = settle(pos, "adaptive", hold_tolerance=0.03, steps=int(round(10 * tau / 2.5e-5)), mu=mu)
    v_cloud = stokesian_velocity(late.pos, mu)[:, 1].mean()
    single = -(RHO - RHO_F) * math.pi * D ** 3 / 6 * G / (3 * math.pi * mu * D)
    # collective settling: the cloud falls faster than one grain alone (independent sign check)
    assert v_cloud < 1.3 * single
    # the held u errs by at most the tolerance, and u is the cloud's extra speed over one grain's
    assert abs(late.vel[:, 1].mean() - v_cloud) < 0.03 * abs(v_cloud - single)
