"""Run metrics (hybrid.core.metrics): pile radii, T1, T2, bouncing and wall-effect criteria.

Independent numbers: hand-counted intervals; a synthetic event sequence whose T1/T2 are known
by construction; a dry grain dropped on a fixed grain (free fall sqrt(2h/g), rebound e^2 h,
bouncing ends after the geometric series of flights 2 e v0 / (g (1 - e))).
"""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from dem import Grains, Material, Simulation
from hybrid.core.metrics import BOUNCE_HEIGHT, Recorder, enclosing_radius


# -- radii -----------------------------------------------------------------------------
def test_enclosing_radius_all_points():
    """All points: half the full span."""
    assert enclosing_radius(np.array([3.0, -1.0, 10.0, 0.5]), 1.0) == pytest.approx(5.5)


def test_enclosing_radius_ninety_percent():
    """10 points 0..8 plus an outlier at 100: 90 % = 9 points -> [0, 8], radius 4; the shortest
    9-point interval must drop the outlier, not the first point."""
    x = np.r_[np.arange(9.0), 100.0]
    assert enclosing_radius(x, 0.9) == pytest.approx(4.0)
    assert enclosing_radius(x, 1.0) == pytest.approx(50.0)


def test_enclosing_radius_rounds_the_count_up():
    """5 points, 90 % -> ceil(4.5) = 5 points (all); 80 % -> exactly 4 points, interval [1, 2.5]."""
    x = np.array([0.0, 1.0, 1.5, 2.0, 2.5])
    assert enclosing_radius(x, 0.9) == pytest.approx(1.25)
    assert enclosing_radius(x, 0.8) == pytest.approx(0.75)


# -- synthetic events -------------------------------------------------------------------------
D = 1.0e-3


def fake(t, y, vy, contacts, fixed_contacts, n=1):
    """The parts of a dem.Simulation that Recorder reads."""
    pos = np.column_stack([np.zeros(n), np.atleast_1d(y)])
    vel = np.column_stack([np.zeros(n), np.atleast_1d(vy)])
    grains = SimpleNamespace(pos=pos, vel=vel, mass=np.ones(n))
    return SimpleNamespace(time=t, grains=grains, n_contacts=np.atleast_1d(contacts),
                           n_fixed_contacts=np.atleast_1d(fixed_contacts))


@pytest.mark.parametrize("hop,bouncing", [(BOUNCE_HEIGHT + 0.5, True), (BOUNCE_HEIGHT - 0.5, False)])
def test_recorder_t1_bounce_and_t2(hop, bouncing):
    """Touch at 0.10 s (T1), fly free ``hop`` d above the lowest point, land at 0.20 s, rest;
    bouncing is 'yes' iff hop exceeds the documented threshold BOUNCE_HEIGHT (in d).  A speed
    spike at 0.22 s restarts the hold, so T2 = 0.23 s and observe returns True once 0.05 s
    (settle_hold) of rest has passed, at 0.28 s."""
    rec = Recorder(1, D, settle_speed=5e-3, settle_hold=0.05)
    seq = [(0.00, 10e-3, 0.0, 0, 0), (0.05, 5e-3, -0.1, 0, 0), (0.10, 0.5e-3, -0.1, 1, 1),
           (0.15, 0.5e-3 + hop * D, 0.0, 0, 0), (0.20, 0.5e-3, 0.0, 1, 1), (0.21, 0.5e-3, 0.0, 1, 1),
           (0.22, 0.5e-3, 0.01, 1, 1)]
    seq += [(round(0.23 + 0.01 * k, 2), 0.5e-3, 0.0, 1, 1) for k in range(6)]
    done = [(t, rec.observe(fake(t, y, v, c, f))) for t, y, v, c, f in seq]
    assert rec.t1 == pytest.approx(0.10)
    assert rec.max_rebound == pytest.approx(hop * D)
    assert rec.features()["bouncing"]["yes"] is bouncing
    assert [t for t, stop in done if stop] == [0.28]
    assert rec.t2 == pytest.approx(0.23)


def test_recorder_ignores_grains_pushed_up_inside_the_pile():
    """A grain that touched the base and is then lifted (BOUNCE_HEIGHT + 1) d while touching
    another grain (n_contacts > 0) is not bouncing: rebound stays 0."""
    rec = Recorder(2, D, settle_speed=5e-3, settle_hold=0.05)
    lift = (BOUNCE_HEIGHT + 1.0) * D
    rec.observe(fake(0.1, [0.5e-3, 3e-3 + lift], [0.0, -0.1], [1, 0], [1, 0], n=2))
    rec.observe(fake(0.2, [0.5e-3 + lift, 3e-3 + lift], [0.0, 0.0], [1, 1], [0, 0], n=2))
    assert rec.max_rebound == 0.0
    assert rec.features()["bouncing"]["yes"] is False


def test_recorder_needs_every_grain_touching_for_t2():
    """Both grains at rest but one not touching anything: no T2."""
    rec = Recorder(2, D, settle_speed=5e-3, settle_hold=0.01)
    for k in range(5):
        assert not rec.observe(fake(0.1 + 0.01 * k, [0.5e-3, 5e-3], [0.0, 0.0], [1, 0], [1, 0], n=2))
    assert rec.t1 == pytest.approx(0.1) and rec.t2 is None


def test_wall_effect_ratio_by_hand():
    """xrange grows 1 mm per 0.1 s until the lowest grain is within 10 d of the base (t = 0.6 s),
    then 3 mm per 0.1 s until T1 = 1.0 s.  Near-base growth 12 mm over 0.4 s against 4 mm in
    the 0.4 s before: ratio 3 >= 2 and growth >= d/2 -> yes."""
    rec = Recorder(1, D, settle_speed=5e-3, settle_hold=0.05)
    t = np.round(np.arange(0.0, 1.01, 0.1), 10)
    xr = np.where(t <= 0.6, 10e-3 + 10e-3 * t, 16e-3 + 30e-3 * (t - 0.6))
    ymin = np.where(t < 0.6, 0.05, 0.009)
    rec.rows = [(ti, x, 0.0, 0.0, 0.0, y, 0.0, 0.0) for ti, x, y in zip(t, xr, ymin)]
    rec.t1 = 1.0
    w = rec.features()["wall_effect"]
    assert w["value"] == pytest.approx(3.0)
    assert w["growth_near"] == pytest.approx(12e-3)
    assert w["yes"] is True


# -- a real bounce ------------------------------------------------------------------------------
def test_dropped_grain_t1_rebound_and_t2():
    """Dry 1 mm grain dropped onto a fixed 2 mm grain, e = 0.5, g = 9.81, from the gap
    h = (BOUNCE_HEIGHT + 1) d / e^2 (12 mm for a 2 d threshold), so the first rebound clears the
    threshold by one diameter:
    T1 = sqrt(2h/g) (to the 10 us observation interval); the first rebound rises e^2 h above
    the contact point (measured 0.5 % low at dt = 1 us, from the resolved restitution; 1.5 %
    allowed); bouncing -> yes; the flights sum to 2 e v0 / (g (1 - e)), so T2 ~ T1 + that
    (contact times and unresolved tiny flights: measured 0.7 %; 2 % allowed)."""
    r, rb, e, g = 0.5 * D, 1.0e-3, 0.5, 9.81
    h = (BOUNCE_HEIGHT + 1.0) * D / e ** 2
    grains = Grains.concatenate([Grains.create([[0.0, rb + r + h]], r, 2400.0),
                                 Grains.create([[0.0, 0.0]], rb, 2400.0, fixed=[1])])
    sim = Simulation(grains, Material(3e7, 0.3, e, 0.5), 1e-6, gravity=(0.0, -g),
                     coupling_steps=10)
    rec = Recorder(1, D, settle_speed=5e-3, settle_hold=0.02)
    sim.run(int(round((math.sqrt(2 * h / g) * (1 + 2 * e / (1 - e)) + 0.04) / 1e-6)),
            observer=rec.observe)
    v0 = math.sqrt(2 * g * h)
    t1 = math.sqrt(2 * h / g)
    assert rec.t1 == pytest.approx(t1, abs=1.1e-5)
    assert rec.max_rebound == pytest.approx(e * e * h, rel=0.015)
    assert rec.features()["bouncing"]["yes"] is True
    assert rec.t2 == pytest.approx(t1 + 2 * e * v0 / (g * (1 - e)), rel=0.02)
