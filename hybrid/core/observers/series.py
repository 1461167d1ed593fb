"""What every output sample records: the series' row and the last good state (metrics), and
a caller's function (``on_sample``) called at every row."""
from __future__ import annotations

from hybrid.core.run_loop import Observer


class Series(Observer):
    """A row of the time series (hybrid.core.metrics.Recorder.sample; the discharge's too) and the
    last good state after every output interval: what summary.json and the state files hold."""

    name = "series"

    def handle(self, run) -> None:
        run.sample()
        run.samples += 1


class Callback(Observer):
    """``function(sim, forces)`` at every row of the series (a caller's measurement)."""

    name = "callback"

    def __init__(self, function):
        self.function = function

    def handle(self, run) -> None:
        self.function(run.sim, run.forces)
