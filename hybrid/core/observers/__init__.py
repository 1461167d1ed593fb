"""The observers of a run (hybrid.core.run_loop), one module per kind, and the order they run in.

ORDER is the order the loop calls them after every output interval (and at the start and the
finish); it is part of the results (hybrid.core.run_loop).  ``build`` makes a run's list from
its options.
"""
from __future__ import annotations

from hybrid.core.observers.checkpoint import Checkpoints
from hybrid.core.observers.frames import FluidExchange, Frames
from hybrid.core.observers.health import Health
from hybrid.core.observers.progress import Progress
from hybrid.core.observers.series import Callback, Series
from hybrid.core.observers.stops import Settling, StopRequest
from hybrid.core.run_loop import OBSERVERS, Observer

#: the order of the observers of a run, by name: the check of the new state before its row
#: and last good state are kept; the frame of that state; a caller's observers; the run's
#: end by settling; the status line (none for the interval that ends the run); the end by a
#: stop request (which skips what follows); the periodic checkpoint last, holding all of
#: the above
ORDER = ("health", "series", "frames", "fluid", "callback", "settling", "progress", "stop",
         "checkpoint")


def build(run, out_dir=None, on_sample=None, show_progress: bool = False,
          checkpoint_every: float | None = None, stop_request=None) -> list[Observer]:
    """The observers of ``run`` (a SceneRun) in ORDER: its health checks and series always;
    with out_dir its frames (and the resolved fluid's), its checkpoints (periodic every
    ``checkpoint_every`` s of wall time, None: only at the finish); on_sample(sim, forces)
    at every row (the "callback"); the status line with
    show_progress; a stop at the boundary after ``stop_request.requested`` is set."""
    made = {"health": [run.health], "series": [Series()], "settling": [Settling()],
            "callback": [] if on_sample is None else [Callback(on_sample)]}
    if out_dir is not None:
        frames = Frames(out_dir, run.frame_every)
        made["frames"] = [frames]
        if run.fluid_solver is not None:
            made["fluid"] = [FluidExchange(frames, run.fluid_solver)]
        made["checkpoint"] = [Checkpoints(out_dir, checkpoint_every)]
    if show_progress:
        made["progress"] = [Progress()]
    if stop_request is not None:
        made["stop"] = [StopRequest(stop_request, out_dir)]
    return [obs for name in ORDER for obs in made.get(name, ())]


__all__ = ["OBSERVERS", "ORDER", "Observer", "build", "Checkpoints", "FluidExchange", "Frames",
           "Health", "Progress", "Callback", "Series", "Settling", "StopRequest"]
