"""Frames: the grains (and the base, once) every ``frame_interval`` of simulated time, into
RESULTS/frames/ (their arrays: hybrid.core.frames; docs/vtk.md)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hybrid.core import results
from hybrid.core.layout import RunFolder
from hybrid.core.run_loop import Observer


def frames_folder(out_dir: Path) -> RunFolder:
    """The run folder, opened (marked) if needed, with its frames/ created."""
    folder = RunFolder(out_dir).open()
    folder.frames.mkdir(exist_ok=True)
    return folder


class Frames(Observer):
    """frames/grains_XXXXXX.npz of the last good state every ``every`` output intervals, the
    first (frame 0, with base.npz) at the start of a run that has none.  The grains frame also
    holds the contact network of that moment (``Simulation.contacts``: pairs of grain indices,
    the base's after the n mobile grains, and F_n in N); absent arrays are left out, so no
    file needs pickle to read.  ``written``: (run.samples, index) of the last frame written,
    for the layers written beside it (FluidExchange)."""

    name = "frames"

    def __init__(self, out_dir: Path, every: int):
        self.out_dir = Path(out_dir)
        self.every = every
        self.written = None

    def start(self, run) -> None:
        if run.frames == 0:
            self.handle(run)

    def handle(self, run) -> None:
        folder = frames_folder(self.out_dir)
        st = run.last_good
        if run.frames == 0:
            results.save_npz(folder.base_frame, results.FRAME_FORMAT,
                             {"base_pos": st["base_pos"], "base_radius": st["base_radius"]})
        pairs, normal_force = run.sim.contacts()
        results.save_npz(folder.grains_frame(run.frames), results.FRAME_FORMAT,
                         {**{k: st[k] for k in results.FRAME_GRAIN_KEYS},
                          "contact_pairs": pairs, "contact_normal_force": normal_force},
                         compressed=True)
        self.written = (run.samples, run.frames)
        run.frames += 1


class FluidExchange(Observer):
    """The resolved fluid of a two-way reference run (its ``solver``) beside each grains
    frame: frames/fluid_XXXXXX.npz, the MAC grid's u, v, p (hybrid.core.frames.load_fluid), which
    the run's fluid.h5 is built from at its end (hybrid.core.reference.write_fluid_history)."""

    name = "fluid"

    def __init__(self, frames: Frames, solver):
        self.frames = frames
        self.solver = solver

    def start(self, run) -> None:
        if self.due(run):
            self.handle(run)

    def due(self, run) -> bool:
        """When the grains frame of this boundary was written."""
        return self.frames.written is not None and self.frames.written[0] == run.samples

    def handle(self, run) -> None:
        index = self.frames.written[1]
        g, s = self.solver.grid, self.solver
        results.save_npz(frames_folder(self.frames.out_dir).fluid_frame(index),
                         results.FRAME_FORMAT,
                         {"time": run.sim.time, "x_range": np.array(g.x_range),
                          "y_range": np.array(g.y_range), "shape": np.array([g.nx, g.ny]),
                          "u": s.u, "v": s.v, "p": s.p}, compressed=True)
