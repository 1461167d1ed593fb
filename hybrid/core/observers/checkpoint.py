"""Checkpoints: the run's whole state, data only, in RESULTS/checkpoint.npz (docs/formats.md).

Written FIRST_CHECKPOINT s of wall time after the start, then every ``every`` s, at an
output boundary, and once more when the run ends at one (settled, t_end, a stop request);
a run that failed, crashed or was interrupted inside an interval keeps its last periodic
checkpoint.  What a checkpoint holds, and how it is written and read, is SceneRun's
(to_state, checkpoint, resume); this module says when.
"""
from __future__ import annotations

import time
from pathlib import Path

from hybrid.core.run_loop import Observer
from hybrid.core.status import RESUMABLE

#: wall time (s) between periodic checkpoints, by default: a SIGKILL loses at most this
#: much work (plus one output interval)
CHECKPOINT_INTERVAL = 10.0
#: wall time (s) to the first checkpoint, so that a kill early in a run loses little
FIRST_CHECKPOINT = 2.0


class Checkpoints(Observer):
    """SceneRun.checkpoint into ``out_dir``: at a boundary FIRST_CHECKPOINT s of wall time
    after the start (or ``every`` s, if sooner), then every ``every`` s (``every`` None: none
    periodic); at the finish of a run whose status is RESUMABLE, unless a KeyboardInterrupt
    tore it inside an interval (``run.torn``: a state no resume continues bit for bit from)."""

    name = "checkpoint"

    def __init__(self, out_dir: Path, every: float | None):
        self.out_dir = Path(out_dir)
        self.wall_every = every
        self.next = None

    def start(self, run) -> None:
        if self.wall_every is not None:
            self.next = time.perf_counter() + min(FIRST_CHECKPOINT, self.wall_every)

    def due(self, run) -> bool:
        return self.next is not None and time.perf_counter() >= self.next

    def handle(self, run) -> None:
        run.account_wall()
        run.checkpoint(self.out_dir)
        self.next = time.perf_counter() + self.wall_every

    def finish(self, run) -> None:
        if run.status in RESUMABLE and not run.torn:
            run.checkpoint(self.out_dir)
