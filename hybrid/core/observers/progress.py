"""The run's status line: where it is, how fast it goes, and an honest estimate of the time left.

The rate (simulated seconds per wall second) is measured, not assumed: it leaves out the first
RATE_SKIP output intervals of each start or resume (they load or compile the kernels, seconds
for milliseconds of simulated time) and needs RATE_MIN more before the first estimate; until
then the line says it is measuring.  The estimate, :func:`time_left`, assumes that the rate
measured so far holds for the rest of the run (the one assumption; a run whose grains pile up
slows a little as their contacts grow):

* a run that goes to t_end (stop_when_settled off): the simulated time still to go over the
  rate, "N s left";
* a run that may end by settling: the same number is a bound, not a forecast (the run ends at
  t_end at the latest, sooner once the pile settles, and when it settles cannot be known
  before): "at most N s left"; once the settling criterion holds (hybrid.core.metrics: every grain
  slow and in contact since some time), the simulated time it must still hold over the rate,
  which is the run's end if it keeps holding: "N s left if it stays settled, at most M s";
* never negative (a wall time under half a second reads "<1 s", never "-0 s"); the interval
  that ends the run has no update line, and the last line says how the run ended and how long
  it took, not a time left.

Library code: it logs to PROGRESS (the CLI shows it on stderr), never prints.
"""
from __future__ import annotations

import logging
import time

from hybrid.core.run_loop import Observer

#: the progress of long commands: the run's status line, the model compare and study are at.
#: The CLI shows it on stderr; a library user sees it by configuring logging.
PROGRESS = logging.getLogger("hybrid.progress")
#: the ``extra`` key marking a record of the rewritable status line ("update" or "final")
STATUS_LINE = "status_line"
#: output intervals at the start of an advance left out of the measured rate (the first
#: loads the compiled kernels from numba's cache, or compiles them: seconds, whatever its size)
RATE_SKIP = 1
#: output intervals of measured rate before the first estimate
RATE_MIN = 2
#: wall time (s) between two status lines
LINE_EVERY = 1.0
#: how the last line names each end of a run (SceneRun.status)
ENDINGS = {"settled": "settled", "t_end": "reached t_end", "interrupted": "interrupted",
           "failed": "failed", "crashed": "crashed"}


def duration(seconds: float) -> str:
    """A wall time (s) for the status line: "<1 s" under half a second (never "-0 s")."""
    return "<1 s" if seconds < 0.5 else f"{seconds:.0f} s"


def time_left(remaining: float, rate: float | None, may_settle: bool,
              hold_left: float | None = None) -> str:
    """The status line's estimate of the wall time left.

    remaining: simulated time (s) still to go to t_end (negative counts as none); rate:
    simulated seconds per wall second measured so far (None or 0: not yet measured);
    may_settle: the run ends when the pile settles (then the time to t_end is a bound);
    hold_left: simulated time (s) the settling criterion must still hold, while it holds."""
    if not rate or rate <= 0.0:
        return "measuring the rate"
    bound = max(remaining, 0.0) / rate
    if not may_settle:
        return f"{duration(bound)} left"
    if hold_left is None:
        return f"at most {duration(bound)} left"
    settled = duration(min(hold_left / rate, bound))
    return f"{settled} left if it stays settled, at most {duration(bound)}"


class Progress(Observer):
    """One status line about every ``every`` s of wall time (the first after the first
    interval), logged to PROGRESS with ``extra={STATUS_LINE: "update"}``, the last (at the
    finish) with "final": the CLI rewrites it in place on a terminal.  clock: the wall clock
    (s; time.perf_counter)."""

    name = "progress"

    def __init__(self, every: float = LINE_EVERY, clock=time.perf_counter):
        self.line_every = every
        self.clock = clock
        self.begin = None
        self.ref = None          # (wall, simulated time, step) after RATE_SKIP intervals
        self.intervals = 0
        self.last = None

    def start(self, run) -> None:
        self.begin = (self.clock(), run.sim.time, run.sim.step)
        self.ref, self.intervals, self.last = None, 0, None

    def rates(self, run, now: float) -> tuple[float | None, float]:
        """(simulated s per wall s, or None before RATE_MIN measured intervals; steps per
        wall s, over the measured intervals or, before them, since the start)."""
        sim = run.sim
        if self.ref is None or self.intervals < RATE_SKIP + RATE_MIN or now <= self.ref[0]:
            wall = now - self.begin[0]
            return None, (sim.step - self.begin[2]) / wall if wall > 0 else 0.0
        wall = now - self.ref[0]
        return (sim.time - self.ref[1]) / wall, (sim.step - self.ref[2]) / wall

    def handle(self, run) -> None:
        now = self.clock()
        self.intervals += 1
        if self.intervals == RATE_SKIP:
            self.ref = (now, run.sim.time, run.sim.step)
        if run.done or self.last is not None and now - self.last < self.line_every:
            return              # the interval that ends the run: the final line follows
        self.last = now
        rate, steps = self.rates(run, now)
        rec = run.recorder
        left = time_left(run.t_end - run.sim.time, rate, run.stop_when_settled,
                         rec.hold_left(run.sim.time) if run.stop_when_settled else None)
        self._line(run, steps, left, "update")

    def finish(self, run) -> None:
        """The last line, whatever the time since the one before: how the run ended."""
        now = self.clock()
        _, steps = self.rates(run, now)
        self._line(run, steps, f"{ENDINGS.get(run.status, run.status)} after "
                               f"{duration(now - self.begin[0])}", "final")

    @staticmethod
    def _line(run, steps: float, left: str, kind: str) -> None:
        rec = run.recorder
        row = rec.rows[-1] if rec.rows else None
        extra = "" if row is None else f" | xrange {row[1] * 1e3:6.1f} mm | min y {row[5] * 1e3:6.1f} mm"
        t1 = "" if rec.t1 is None else f" | T1 {rec.t1:.3f} s"
        PROGRESS.info("t = %6.3f / %g s | %8.0f steps/s | %s%s%s", run.sim.time, run.t_end,
                      steps, left, extra, t1, extra={STATUS_LINE: kind})
