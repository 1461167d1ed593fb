"""``hybrid`` in a real process that sends itself real signals at a chosen simulated time.

    python signal_child.py SIGNALS AT [hybrid arguments ...]

runs ``hybrid.cli.main`` on the arguments and, at the first coupling interval (the
``observer`` of ``dem.engine.Simulation.run``) whose simulated time is at least AT seconds,
raises each signal of the comma-separated SIGNALS (``SIGINT``, ``SIGTERM``, ``SIGKILL``;
``SIGINT,SIGINT`` is a second Ctrl-C while the first is being handled) in this process, one
after the other.  With ``SIGKILL`` the moment also waits for the run's first periodic
checkpoint (``--out``/checkpoint.npz written), so that the kill always lands mid-run after it.

The signals are real: delivered by the kernel to the handlers hybrid installed (or to the
default action); only their moment is chosen here, in simulated time, where a signal sent
from the test after a random delay landed wherever the machine's load put it (and, on a fast
machine, after the run had ended).  ``signal.raise_signal`` delivers to this thread before it
returns, so Python's handler has run when the next signal is raised.
"""
import signal
import sys
from pathlib import Path

import dem.engine
from hybrid.core.layout import RunFolder
from hybrid.cli import main


def fire_at(signals: list[signal.Signals], at: float, checkpoint: Path | None) -> None:
    """Wrap Simulation.run's observer so that ``signals`` are raised once, at ``at`` s."""
    real_run = dem.engine.Simulation.run
    pending = list(signals)

    def run(self, n_steps, observer=None):
        def watched(sim):
            if pending and sim.time >= at and (checkpoint is None or checkpoint.is_file()):
                while pending:
                    signal.raise_signal(pending.pop(0))
            return observer(sim) if observer is not None else None
        return real_run(self, n_steps, observer=watched)

    dem.engine.Simulation.run = run


if __name__ == "__main__":
    names, at, argv = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
    signals = [signal.Signals[name] for name in names.split(",")]
    checkpoint = (RunFolder(argv[argv.index("--out") + 1]).checkpoint
                  if signal.SIGKILL in signals else None)
    fire_at(signals, at, checkpoint)
    sys.exit(main(argv))
