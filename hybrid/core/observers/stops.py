"""The ends of a run besides t_end: the pile settled (the T2 criterion, hybrid.core.metrics), a
stop request (a signal, at an output boundary)."""
from __future__ import annotations

from hybrid.core.run_loop import Observer, resume_hint


class Settling(Observer):
    """Status "settled" once the recorder has found T2 (it ends the run with
    stop_when_settled: SceneRun.done); like py-pde's SteadyStateTracker."""

    name = "settling"

    def handle(self, run) -> None:
        t2 = run.recorder.t2
        if t2 is not None:
            run.status = "settled"
            run.message = f"all grains settled (T2 = {t2:.3f} s)"


class StopRequest(Observer):
    """Ends the loop at the output boundary after ``request.requested`` became true (the
    name of a signal, set by hybrid.cli.StopSignals): status "interrupted", a state a
    checkpoint resumes bit for bit from.  A run that is done there ends as it is."""

    name = "stop"

    def __init__(self, request, out_dir=None):
        self.request = request
        self.out_dir = out_dir

    def handle(self, run) -> bool:
        why = self.request.requested
        if not why or run.done:
            return False
        run.status = "interrupted"
        run.message = (f"interrupted ({why}) at t = {run.sim.time:.4f} s, an output boundary"
                       + resume_hint(self.out_dir))
        return True
