"""When a fluid-velocity source is updated: a fixed interval, or one chosen from the hold error.

Between two updates the disturbed fluid velocity u is held.  What holding it
wrongly does is to the grains: the drag pulls grain i towards u with the
relaxation time tau_i = m*_i / c_i, so a u that was off by du_i for an
interval D has put du_i (1 - exp(-D/tau_i)) into the grain's velocity.  The
hold error of an interval is that, measured for free at the next update
(when the new u is known), relative to the grains' speeds:

    e = |(u_new - u_held) r| / max(|v|, |u_new|, speed_floor sqrt(N)),   r_i = 1 - exp(-D/tau_i)

(2-norms over the grains).  Where u changes smoothly, du ~ D and r ~ D/tau, so
e ~ D^2; where it jumps (a grain crossing a zone boundary of Table 6, an
impact), e ~ D: shortening the interval then shortens the time the wrong u
acts, which is all it can do.  The raw change |u_new - u_held| / |u_new| is
recorded beside it.  The adaptive clock chooses the next interval the way an
adaptive ODE integrator chooses its step (Hairer, Norsett & Wanner, Solving
ODEs I, sect. II.4), with the exponent of the smooth case:

    D_next = clamp(D * SAFETY * (tolerance / e)^(1/2), D * SHRINK_LIMIT, D_planned * GROWTH_LIMIT),

where D_planned >= D is the interval the clock had planned (an interval cut short to
end at an output time must not restart the growth from its short length),

and an interval whose error exceeds the tolerance is *rejected*: the driver
returns to the state just after the last accepted update and redoes the
interval with the shorter D_next (:class:`HoldRejected`).  Intervals are
multiples of the coupling interval (the only times a source can be updated)
and never shorter than ``min_interval`` (two coupling intervals, so that a
redo always starts after the state it returns to); an interval that is
already the shortest is accepted whatever its error, and counted.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

CLOCKS = ("adaptive", "fixed")
#: aim below the tolerance, so that the next interval is not rejected at once
SAFETY = 0.8
#: e ~ D^2 where u changes smoothly (see above)
CONTROL_EXPONENT = 0.5
#: the interval at most doubles, or quarters, from one update to the next
GROWTH_LIMIT = 2.0
SHRINK_LIMIT = 0.25
#: fraction of the hold's stability limit (hold_stability_limit) the adaptive clock may use:
#: near the limit the held mode barely decays, and the hold error oscillates
STABILITY_SAFETY = 0.5


def hold_stability_limit(tau: float, min_eigenvalue: float) -> float:
    """Longest interval (s) over which holding u stays stable: D < -tau ln(1 - 2 lambda).

    tau = m*/c (s): the drag relaxes a grain's velocity towards u in tau;
    lambda: smallest eigenvalue of I + W.  The self-consistent u = G v answers a
    mode of v with gain g = 1 - 1/lambda; held for D it leaves that mode
    multiplied by A = g + (1 - g) exp(-D/tau), and |A| < 1 needs the bound
    above when g < -1, i.e. lambda < 1/2 (otherwise any interval is stable: inf).
    """
    if min_eigenvalue >= 0.5:
        return math.inf
    if min_eigenvalue <= 0.0:
        return 0.0
    return -tau * math.log(1.0 - 2.0 * min_eigenvalue)


class HoldRejected(Exception):
    """The last interval's hold error was over the tolerance: redo it, shorter."""


@dataclass
class UpdateClock:
    """The update interval of a fluid-velocity source (s).

    kind: "fixed" (every ``interval``; 0: at every coupling refresh) or "adaptive"
    (``interval`` is the first one, then chosen from ``hold_tolerance``, the hold
    error aimed at; unused by the fixed clock).  speed_floor (m/s): the hold error
    is relative to at least this speed per grain, so that a pile at rest does not
    chase relative noise (the run's settle speed is the natural choice).
    min_interval / max_interval (s) bound the adaptive choice; the force model sets
    them from its coupling interval and the output interval.
    """
    kind: str
    interval: float
    hold_tolerance: float | None = None
    speed_floor: float = 0.0
    min_interval: float = 0.0
    max_interval: float = math.inf
    quantum: float = 0.0
    stability_limit: float = math.inf
    current: float = field(default=math.nan, init=False)
    accepted: int = field(default=0, init=False)
    rejected: int = field(default=0, init=False)
    #: hold errors of the accepted intervals, and their lengths (s)
    hold_errors: list = field(default_factory=list, init=False, repr=False)
    intervals: list = field(default_factory=list, init=False, repr=False)
    #: |u_new - u_held| / |u_new| of the accepted intervals (the raw change, uncontrolled)
    u_changes: list = field(default_factory=list, init=False, repr=False)
    #: accepted intervals that were already the shortest and still over the tolerance
    floored: int = field(default=0, init=False)

    def __post_init__(self):
        if self.kind not in CLOCKS:
            raise ValueError(f"update clock: kind = {self.kind!r} is not one of "
                             f"{', '.join(map(repr, CLOCKS))} ([disturbance] clock)")
        if not (self.interval > 0 or (self.interval == 0 and self.kind == "fixed")):
            raise ValueError(f"update interval {self.interval} s must be positive "
                             f"(zero only with the fixed clock)")
        if self.kind == "adaptive" and not (self.hold_tolerance is not None and 0 < self.hold_tolerance < 1):
            raise ValueError(f"hold tolerance {self.hold_tolerance} must be in (0, 1)")
        self.current = self.interval

    @property
    def adaptive(self) -> bool:
        return self.kind == "adaptive"

    def bound(self, quantum: float, min_quanta: int, max_interval: float,
              stability_limit: float = math.inf) -> None:
        """Intervals are whole multiples of ``quantum`` (s, the coupling interval), at least
        ``min_quanta`` of them and at most ``max_interval`` and STABILITY_SAFETY x
        ``stability_limit`` (s, see hold_stability_limit); the current one is snapped."""
        self.quantum = float(quantum)
        self.min_interval = min_quanta * self.quantum
        self.stability_limit = float(stability_limit)
        self.max_interval = max(min(float(max_interval), STABILITY_SAFETY * self.stability_limit),
                                self.min_interval)
        if self.adaptive:
            self.current = self._snap(self.current)

    def _snap(self, interval: float) -> float:
        """``interval`` rounded down to whole quanta, within the bounds (s)."""
        interval = min(max(interval, self.min_interval), self.max_interval)
        return max(self.min_interval, math.floor(interval / self.quantum + 1e-9) * self.quantum)

    def hold_error(self, u_new: np.ndarray, u_held: np.ndarray, vel: np.ndarray,
                   response: np.ndarray) -> float:
        """Error (-) that holding u_held instead of u_new (N,D) m/s put into the grains'
        velocities vel (N,D) m/s, relative to their speeds; response (N,): the fraction
        1 - exp(-D/tau_i) of a fluid-velocity error that grain i took up over the interval."""
        scale = max(float(np.linalg.norm(vel)), float(np.linalg.norm(u_new)),
                    self.speed_floor * math.sqrt(len(u_new)))
        return float(np.linalg.norm((u_new - u_held) * response[:, None])) / scale

    def judge(self, hold_error: float, held_for: float, u_change: float = math.nan) -> bool:
        """Record the hold error (-) of an interval of ``held_for`` s (and the raw relative
        change of u, -); True to accept it.

        On rejection ``current`` is already the shorter interval (by one quantum at
        least) to redo it with.
        """
        if not self.adaptive:
            self._accept(hold_error, held_for, u_change)
            return True
        factor = (SAFETY * (self.hold_tolerance / hold_error) ** CONTROL_EXPONENT
                  if hold_error > 0 else math.inf)
        shortest = held_for <= self.min_interval * (1.0 + 1e-9)
        if hold_error > self.hold_tolerance and not shortest:
            self.rejected += 1
            proposed = held_for * max(factor, SHRINK_LIMIT)
            self.current = self._snap(min(proposed, held_for - self.quantum))
            return False
        if hold_error > self.hold_tolerance:
            self.floored += 1
        self._accept(hold_error, held_for, u_change)
        # growth counts from the interval planned, not from one cut short at an output time
        planned = max(held_for, self.current)
        self.current = self._snap(min(held_for * max(factor, SHRINK_LIMIT), planned * GROWTH_LIMIT))
        return True

    def _accept(self, hold_error: float, held_for: float, u_change: float) -> None:
        self.accepted += 1
        self.hold_errors.append(float(hold_error))
        self.intervals.append(float(held_for))
        self.u_changes.append(float(u_change))

    #: what changes as the clock runs (to_state); the lists are stored as arrays
    _STATE_SCALARS = ("current", "accepted", "rejected", "floored", "quantum", "min_interval",
                      "max_interval", "stability_limit")
    _STATE_LISTS = ("hold_errors", "intervals", "u_changes")

    def to_state(self) -> dict:
        """The clock's evolving fields (s, counts; lists as float arrays) for a checkpoint."""
        out = {name: getattr(self, name) for name in self._STATE_SCALARS}
        out.update({name: np.asarray(getattr(self, name), dtype=np.float64)
                    for name in self._STATE_LISTS})
        return out

    def from_state(self, state: dict) -> None:
        """Back to the fields of ``to_state()`` (the clock built from the same case)."""
        for name in self._STATE_SCALARS:
            setattr(self, name, state[name])
        for name in self._STATE_LISTS:
            setattr(self, name, np.asarray(state[name], dtype=np.float64).tolist())

    def report(self) -> dict:
        """The error budget the clock kept, for summary.json."""
        e = np.asarray(self.hold_errors)
        d = np.asarray(self.intervals)
        du = np.asarray(self.u_changes)
        du = du[np.isfinite(du)]
        return {
            "clock": self.kind,
            "hold_tolerance": self.hold_tolerance if self.adaptive else None,
            "accepted": self.accepted, "rejected": self.rejected, "floored": self.floored,
            "hold_error_median": float(np.median(e)) if len(e) else None,
            "hold_error_p95": float(np.percentile(e, 95)) if len(e) else None,
            "hold_error_max": float(e.max()) if len(e) else None,
            "u_change_median": float(np.median(du)) if len(du) else None,
            "u_change_p95": float(np.percentile(du, 95)) if len(du) else None,
            "interval_median": float(np.median(d)) if len(d) else self.interval,
            "interval_min": float(d.min()) if len(d) else self.interval,
            "interval_max": float(d.max()) if len(d) else self.interval,
        }
