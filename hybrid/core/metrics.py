"""What a run measures (paper Figs. 5-6, Tables 3-5), with stated criteria.

The dimension D = pos.shape[1] (2 or 3) decides the few things that differ; y (index 1)
is the height in both, x (index 0) and, in 3D, z (index 2) are horizontal, and the
release axis is x = z = 0.

Time series (every output interval): xrange = max x - min x, mean y, mean v_y,
max y, min y of the mobile grains' centres (m, m/s), their kinetic energy (J) and
largest speed (m/s).  In 3D xrange stays the x-extent (the side view that the paper's
Fig. 5a and a camera beside the tank see), and one column more, spread_radius, is the
largest top-view distance sqrt(x^2 + z^2) of a grain centre from the release axis (m).

Events (checked every coupling interval):
* T1: first time any grain touches a fixed base grain (s).
* T2: start of the first stretch, at least ``settle_hold`` long and after T1,
  in which every grain is slower than ``settle_speed`` and touches something (s).

Settled-pile radii (m), :func:`pile_radii`: the experiment's circles in a top view
(paper Fig. 3) become, in 2D, the smallest x-interval holding all grains' centres
(radius = half its length) and the smallest holding 90 % of them; in 3D they are those
circles: about the pile's centre in top view, the centroid (x, z) of the settled grains'
centres, the smallest holding all centres and ceil(0.9 n) of them.  The centroid and
not the release axis: the experimenters drew the circles on the pile seen from above,
concentric with it; a pile that drifts off the axis (an asymmetric bed, a sideways
bounce) would otherwise gain its drift as radius.  The summary gives the centroid's
offset (pile_centre) too, so a drift is seen.

Features of Table 4, each decided by a number:
* bouncing: after a grain first touches the base it flies free (touching
  nothing) more than two diameters above the lowest point it has reached
  since -> "yes" (grains pushed up inside the pile do not count);
* higher concentration moves faster: the median over the falling phase
  (samples in [0.2 T1, T1]) of the Pearson correlation between the local solid
  fraction phi_i and the downward speed -v_y,i exceeds 0.3 -> "yes";
* wall effect: xrange grows at least twice as much while the cloud's lowest
  grain is within 10 d of the base (before T1) as in the equally long stretch
  just before, and by at least d/2 -> "yes".
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

SERIES_COLUMNS = ("time", "xrange", "mean_y", "mean_vy", "max_y", "min_y", "kinetic_energy",
                  "max_speed")
#: the series' column of a 3D run after SERIES_COLUMNS: top-view spread from the axis (m)
SPREAD_COLUMN = "spread_radius"
#: the horizontal axes (indices into pos) of a D-dimensional scene; y (1) is the height
HORIZONTAL = {2: (0,), 3: (0, 2)}
#: what the radii of summary.json are, per dimension (summary key radii_measure)
RADII_MEASURE = {
    2: "x half-width: half the shortest x-interval holding all / 90 % of the grain centres "
       "(the paper's 2D radii, its Table 5); the experiment's circles are of a 3D pile",
    3: "top-view circle: radius about the pile's centroid in x-z holding all / 90 % of the "
       "grain centres (the experiment's measure, paper Fig. 3 and Table 5)",
}
CONCENTRATION_THRESHOLD = 0.3
WALL_EFFECT_RATIO = 2.0
WALL_EFFECT_ZONE = 10.0        # grain diameters above the base
BOUNCE_HEIGHT = 2.0            # grain diameters: pile hops reach ~1 d, real bounces ~15 d (model 6)


def enclosing_radius(x: np.ndarray, fraction: float) -> float:
    """Half the length of the shortest interval holding ceil(fraction * n) of the points x (m)."""
    xs = np.sort(np.asarray(x))
    k = max(1, int(np.ceil(fraction * len(xs) - 1e-9)))
    if k >= len(xs):
        return 0.5 * float(xs[-1] - xs[0])
    return 0.5 * float(np.min(xs[k - 1:] - xs[:len(xs) - k + 1]))


def series_columns(dimension: int) -> tuple[str, ...]:
    """The columns of the time series (series.csv) of a ``dimension``-D run (2 or 3)."""
    return SERIES_COLUMNS + ((SPREAD_COLUMN,) if dimension == 3 else ())


def top_view_distance(pos: np.ndarray, centre=(0.0, 0.0)) -> np.ndarray:
    """Horizontal distance sqrt((x - cx)^2 + (z - cz)^2) (m) of each 3D point pos (n, 3) (m)
    from the vertical line through ``centre`` = (cx, cz) (m; default the release axis)."""
    pos = np.asarray(pos, dtype=float)
    return np.hypot(pos[:, 0] - centre[0], pos[:, 2] - centre[1])


def circle_radius(distance: np.ndarray, fraction: float) -> float:
    """Radius (m) of the smallest circle about the centre holding ceil(fraction * n) of the
    points at ``distance`` (m) from it (the count as in enclosing_radius)."""
    ds = np.sort(np.asarray(distance, dtype=float))
    k = max(1, int(np.ceil(fraction * len(ds) - 1e-9)))
    return float(ds[min(k, len(ds)) - 1])


def pile_radii(pos: np.ndarray) -> dict:
    """The summary's entries for the settled pile of grain centres pos (n, D) (m), see the
    module docstring: radius_all, radius_90 (m), radii_measure (which quantity they are),
    and in 3D pile_centre, the centroid [x, z] (m) the circles are drawn about."""
    pos = np.asarray(pos, dtype=float)
    if pos.shape[1] == 2:
        return {"radius_all": enclosing_radius(pos[:, 0], 1.0),
                "radius_90": enclosing_radius(pos[:, 0], 0.9), "radii_measure": RADII_MEASURE[2]}
    centre = (float(pos[:, 0].mean()), float(pos[:, 2].mean()))
    dist = top_view_distance(pos, centre)
    return {"radius_all": circle_radius(dist, 1.0), "radius_90": circle_radius(dist, 0.9),
            "radii_measure": RADII_MEASURE[3], "pile_centre": list(centre)}


@njit(cache=True)
def track_touches(y, n_contacts, n_fixed_contacts, touched, y_low):
    """The per-interval bookkeeping of the bouncing feature, in place, for the n grains of y
    (m): a grain with a base contact is touched; a touched grain's lowest height y_low (m)
    follows it down.  Returns (any base contact now, the highest rebound y - y_low (m) of a
    touched grain touching nothing, -inf if none): the numpy expressions this replaced, in
    one pass (a Python step of 13 us, 0.4 s of a paper run, was 7 numpy calls)."""
    any_fixed = False
    rebound = -math.inf
    for i in range(y.shape[0]):
        if n_fixed_contacts[i] > 0:
            any_fixed = True
            touched[i] = True
        if touched[i]:
            y_low[i] = min(y_low[i], y[i])
            if n_contacts[i] == 0:
                rebound = max(rebound, y[i] - y_low[i])
    return any_fixed, rebound


@njit(cache=True)
def settled_now(vel, n_contacts, settle_speed):
    """True if every grain touches something and none is faster than settle_speed (m/s);
    vel (n, D) m/s, D = 2 or 3."""
    v2max = 0.0
    for i in range(vel.shape[0]):
        if n_contacts[i] == 0:
            return False
        v2 = vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1]
        for k in range(2, vel.shape[1]):
            v2 += vel[i, k] * vel[i, k]
        v2max = max(v2max, v2)
    return math.sqrt(v2max) < settle_speed


@dataclass
class Recorder:
    """Accumulates series and events for the ``n`` mobile grains (indices 0..n-1)."""
    n: int
    diameter: float
    settle_speed: float
    settle_hold: float
    rows: list = field(default_factory=list)
    t1: float | None = None
    t2: float | None = None
    _settled_since: float | None = None
    _touched: np.ndarray = None
    _y_low: np.ndarray = None
    max_rebound: float = 0.0
    correlations: list = field(default_factory=list)   # (time, r)
    waiting: int = 0       # grains a discharge has still to deliver: T2 cannot start before

    def __post_init__(self):
        self._touched = np.zeros(self.n, bool)
        self._y_low = np.full(self.n, np.inf)

    def observe(self, sim) -> bool:
        """Events at every coupling interval; True once the pile has settled for settle_hold."""
        n = self.n
        any_fixed, rebound = track_touches(sim.grains.pos[:n, 1], sim.n_contacts[:n],
                                           sim.n_fixed_contacts[:n], self._touched, self._y_low)
        if self.t1 is None and any_fixed:
            self.t1 = sim.time
        self.max_rebound = max(self.max_rebound, rebound)
        if self.t1 is None or self.t2 is not None or self.waiting:
            return self.t2 is not None
        if settled_now(sim.grains.vel[:n], sim.n_contacts[:n], self.settle_speed):
            if self._settled_since is None:
                self._settled_since = sim.time
            if sim.time - self._settled_since >= self.settle_hold - 1e-12:
                self.t2 = self._settled_since
                return True
        else:
            self._settled_since = None
        return False

    def hold_left(self, time: float) -> float | None:
        """Simulated time (s) the settling criterion must still hold at ``time`` (s) for T2,
        while it holds; None before it does, or once T2 is found."""
        if self.t2 is not None or self._settled_since is None:
            return None
        return max(0.0, self.settle_hold - (time - self._settled_since))

    def enter(self, n: int, waiting: int) -> None:
        """Grains 0..n-1 are mobile now (a discharge adds them); ``waiting`` more are to come."""
        grow = n - len(self._touched)
        self._touched = np.concatenate([self._touched, np.zeros(grow, bool)])
        self._y_low = np.concatenate([self._y_low, np.full(grow, np.inf)])
        self.n, self.waiting = n, waiting

    def mark(self) -> dict:
        """The event state that ``observe`` changes (not the series: see SceneRun._run_steps)."""
        return {"t1": self.t1, "t2": self.t2, "settled_since": self._settled_since,
                "touched": self._touched.copy(), "y_low": self._y_low.copy(),
                "max_rebound": self.max_rebound}

    def restore(self, mark: dict) -> None:
        self.t1, self.t2, self._settled_since = mark["t1"], mark["t2"], mark["settled_since"]
        self._touched, self._y_low = mark["touched"].copy(), mark["y_low"].copy()
        self.max_rebound = mark["max_rebound"]

    def to_state(self) -> dict:
        """The series (rows, correlations as arrays) and the events, for a checkpoint."""
        return {"rows": self.series(), "correlations": np.array(self.correlations,
                                                                dtype=np.float64).reshape(-1, 2),
                **self.mark()}

    def from_state(self, state: dict) -> None:
        """Back to ``to_state()``."""
        self.rows = [tuple(r) for r in np.asarray(state["rows"]).tolist()]
        self.correlations = [tuple(r) for r in np.asarray(state["correlations"]).tolist()]
        self.restore(state)

    def sample(self, sim, phi: np.ndarray | None) -> None:
        """One row of the time series (series_columns of the grains' dimension); phi (n,)
        feeds the concentration criterion."""
        g = sim.grains
        n = self.n
        x, y = g.pos[:n, 0], g.pos[:n, 1]
        v2 = np.sum(g.vel[:n] ** 2, axis=1)
        row = (sim.time, float(x.max() - x.min()), float(y.mean()),
               float(g.vel[:n, 1].mean()), float(y.max()), float(y.min()),
               float(0.5 * np.sum(g.mass[:n] * v2)), float(np.sqrt(v2.max())))
        if g.pos.shape[1] == 3:
            row += (float(top_view_distance(g.pos[:n]).max()),)
        self.rows.append(row)
        if phi is not None and self.t1 is None and np.std(phi) > 0 and np.std(g.vel[:n, 1]) > 0:
            r = np.corrcoef(phi, -g.vel[:n, 1])[0, 1]
            self.correlations.append((sim.time, float(r)))

    def series(self) -> np.ndarray:
        """The rows so far, (samples, len(series_columns(D))); (0, 8) before the first."""
        if not self.rows:
            return np.zeros((0, len(SERIES_COLUMNS)))
        return np.array(self.rows, dtype=np.float64)

    # -- scalars ------------------------------------------------------------
    def features(self) -> dict:
        """Table 4 features, each with the number that decided it."""
        out = {"bouncing": {"value": self.max_rebound / self.diameter,
                            "unit": "max rebound / d", "threshold": BOUNCE_HEIGHT}}
        out["bouncing"]["yes"] = bool(self.max_rebound > BOUNCE_HEIGHT * self.diameter)
        corr = None
        if self.t1 is not None:
            rs = [r for t, r in self.correlations if 0.2 * self.t1 <= t <= self.t1]
            corr = float(np.median(rs)) if rs else None
        out["concentration_faster"] = {"value": corr, "unit": "median corr(phi, -v_y)",
                                       "threshold": CONCENTRATION_THRESHOLD,
                                       "yes": bool(corr is not None and corr > CONCENTRATION_THRESHOLD)}
        out["wall_effect"] = self._wall_effect()
        return out

    def _wall_effect(self) -> dict:
        s = self.series()
        res = {"value": None, "unit": "xrange growth near base / before", "threshold": WALL_EFFECT_RATIO,
               "yes": False}
        if self.t1 is None or len(s) < 3:
            return res
        t, xr, ymin = s[:, 0], s[:, 1], s[:, 5]
        near = np.flatnonzero((ymin < WALL_EFFECT_ZONE * self.diameter) & (t <= self.t1))
        if len(near) == 0:
            return res
        t_near = t[near[0]]
        span = self.t1 - t_near
        if span <= 0:
            return res
        grow_near = np.interp(self.t1, t, xr) - np.interp(t_near, t, xr)
        grow_far = np.interp(t_near, t, xr) - np.interp(max(t_near - span, 0.0), t, xr)
        ratio = grow_near / grow_far if grow_far > 0 else (np.inf if grow_near > 0 else 0.0)
        res["value"] = float(ratio)
        res["growth_near"] = float(grow_near)
        res["yes"] = bool(ratio >= WALL_EFFECT_RATIO and grow_near >= 0.5 * self.diameter)
        return res
