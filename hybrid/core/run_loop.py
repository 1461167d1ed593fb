"""The run loop: advance a scene in output intervals and call its observers (py-pde's trackers).

The loop knows nothing of what is observed.  It steps the scene (``SceneRun.run_interval``,
one output interval of DEM steps, the fluid model's coupling and the adaptive clock's redos
inside it) and, after each interval, calls its observers in their declared order
(hybrid.core.observers.ORDER).  An observer (the Observer protocol):

* ``start(run)``: once, before the first interval of an ``advance`` (frame 0, the progress
  clock);
* ``due(run)`` / ``handle(run)``: after an interval, where due (every output interval by
  default; ``every`` intervals; a wall-clock interval); ``handle`` returning True ends the
  loop at that boundary (a stop request), the observers after it skipped;
* ``finish(run)``: once, when the run is over (``continue_run``), in the same order, whether
  it ended at a boundary or inside an interval (a failure, a crash, Ctrl-C: run.status).

The order is part of the results: the health check before the series' row, the frame after
it, the settling status before a stop request, the periodic checkpoint last (it holds what
the observers before it did).  A resumed run rebuilds its observers and goes on bit for bit.

A new kind is a module of hybrid.core.observers with a subclass of Observer that has a ``name``
(registered in OBSERVERS), its place in hybrid.core.observers.ORDER and its making in
hybrid.core.observers.build; a caller's measurement at every row needs none: ``on_sample``.
"""
from __future__ import annotations

import time
import traceback
from typing import ClassVar, Protocol

from hybrid.core import results
from hybrid.forces import DisturbanceDiverged
from hybrid.core.layout import RunFolder
from hybrid.core.reference import FluidDomainError

#: the registered observer kinds, by name (Observer.__init_subclass__)
OBSERVERS: dict[str, type["Observer"]] = {}


class RunFailure(RuntimeError):
    """The simulation left the physically meaningful regime (raised by an observer's check):
    the run stops with status "failed" and keeps what it had."""


#: the errors that fail a run (status "failed", the message theirs); any other exception of
#: the loop is a bug (status "crashed", its traceback kept)
FAILURES = (RunFailure, DisturbanceDiverged, FluidDomainError)


class Observer(Protocol):
    """One thing done beside a run: at the start, after every ``every``-th output interval
    (``due``; override it for another clock), at the finish.  ``handle`` returns True to end
    the loop at this boundary.  The methods here are the defaults of a subclass (doing
    nothing); a subclass with a ``name`` is registered in OBSERVERS."""

    name: ClassVar[str | None] = None
    #: output intervals between calls of ``handle`` (1: every interval)
    every: int = 1

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if cls.name is not None:
            if cls.name in OBSERVERS and OBSERVERS[cls.name] is not cls:
                raise ValueError(f"an observer named {cls.name!r} is registered already "
                                 f"({OBSERVERS[cls.name].__qualname__})")
            OBSERVERS[cls.name] = cls

    def start(self, run) -> None:
        """Before the first interval of an advance."""

    def due(self, run) -> bool:
        """Whether ``handle`` runs after this interval (run.samples intervals so far)."""
        return run.samples % self.every == 0

    def handle(self, run) -> bool | None:
        """At an output boundary where due; True ends the loop here."""

    def finish(self, run) -> None:
        """The run is over (status settled, t_end, interrupted, failed or crashed)."""


def resume_hint(out_dir, checkpointed: bool = True) -> str:
    """The end of a message on a run stopped early: how to continue it (with out_dir).
    checkpointed: False for a state that gets no checkpoint (stopped inside an interval):
    then the hint names the last periodic checkpoint only if one was written, and otherwise
    says that nothing can be resumed."""
    if out_dir is None:
        return ""
    if not checkpointed and not RunFolder(out_dir).checkpoint.is_file():
        return "; no checkpoint was written yet, so nothing can be resumed: start the run again"
    return f"; continue from the last checkpoint with hybrid run --resume {out_dir}"


class RunLoop:
    """Advances ``run`` (a hybrid.core.runner.SceneRun) with ``observers`` called in their order;
    out_dir: the run's results folder, if it has one (named in the messages)."""

    def __init__(self, run, observers, out_dir=None):
        self.run = run
        self.observers = list(observers)
        self.out_dir = out_dir

    def advance(self, until_step: int | None = None) -> None:
        """Output intervals until the run is done (or until ``until_step``).  A failure
        (FAILURES), a crash or a KeyboardInterrupt inside an interval ends the loop with that
        status; a results file that cannot be written is raised."""
        run = self.run
        sim = run.sim
        stop = run.n_end if until_step is None else min(until_step, run.n_end)
        run.clock_start = time.perf_counter()
        for obs in self.observers:
            obs.start(run)
        try:
            while sim.step < stop and not run.done:
                run.run_interval(min(run.per_output, stop - sim.step))
                if any(obs.handle(run) for obs in self.observers if obs.due(run)):
                    break
        except FAILURES as exc:
            run.status, run.message = "failed", str(exc)
        except results.ResultsWriteError:
            raise
        except Exception as exc:                      # a bug: keep what we have, say so
            run.status = "crashed"
            run.message = (f"crashed at t = {sim.time:.4f} s with {type(exc).__name__}: {exc}; "
                           f"the series and the last good state are kept")
            run.traceback = traceback.format_exc()
        except KeyboardInterrupt:
            run.status, run.torn = "interrupted", True
            run.message = (f"interrupted by the user at t = {sim.time:.4f} s, inside an output "
                           f"interval (not checkpointed)" + resume_hint(self.out_dir, False))
        run.account_wall()

    def finish(self) -> None:
        """The run is over: every observer's ``finish``, in their order."""
        for obs in self.observers:
            obs.finish(self.run)
