"""A Ctrl-C inside an output interval, at the API level (issue 18, item 8).

The interrupt is raised deterministically: from the coupling refresh in the middle of the
second output interval (dem.Simulation.refresh_coupling, patched), not from a signal after
a delay.  A KeyboardInterrupt there stops the run cleanly with what was computed (the
series to the last sample, the last good state, a summary saying why); any other exception
raised at the same place is a crash (its traceback kept), never taken for an interrupt.
"""
import json
import tomllib

import numpy as np
import pytest

from dem import Simulation
from hybrid.core import case as casefile
from hybrid.core.runner import run_scene
from hybrid.core.scene import make_bed

from scenes import SOFT_LATTICE

#: twelve grains on a lattice, 3 mm above the base, Stokes drag; 40 steps an output interval,
#: a coupling refresh every 10 steps: four refreshes an interval, the last at its end
CASE = SOFT_LATTICE.format(count=12, dimension=2) + """[run]
model = 1
dt = 5.0e-5
t_end = 0.02
output_interval = 2.0e-3
"""
#: the 6th refresh: the 2nd inside the 2nd output interval (t = 2.5 ms)
RAISE_AT_CALL = 6
SAMPLE = 2.0e-3


def run_raising(tmp_path, exc_type):
    """A run into tmp_path/run whose RAISE_AT_CALL-th coupling refresh raises exc_type."""
    case = casefile.validate(tomllib.loads(CASE))
    calls = []
    refresh = Simulation.refresh_coupling

    def raising(sim):
        calls.append(sim.time)
        if len(calls) == RAISE_AT_CALL:
            raise exc_type("raised inside an output interval by the test")
        refresh(sim)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Simulation, "refresh_coupling", raising)
        try:
            result = run_scene(case, make_bed(case), out_dir=tmp_path / "run",
                               show_progress=False, checkpoint_every=None)
        except KeyboardInterrupt:
            pytest.fail("a KeyboardInterrupt inside an output interval escaped run_scene: it "
                        "must stop the run with status 'interrupted'")
    assert SAMPLE < calls[-1] < 2 * SAMPLE, "the refresh that raised is not inside the 2nd interval"
    return result, tmp_path / "run"


def test_ctrl_c_inside_an_interval_stops_keeping_what_was_computed(tmp_path):
    result, out = run_raising(tmp_path, KeyboardInterrupt)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert "inside an output interval" in summary["message"]
    # stopped before the first periodic checkpoint (none is written below): it says so
    assert "nothing can be resumed" in summary["message"] and "--resume" not in summary["message"]
    # the series to the last sample (t = 0 and 2 ms), the state of that sample
    series = np.loadtxt(out / "series.csv", delimiter=",", skiprows=1)
    assert series[:, 0] == pytest.approx([0.0, SAMPLE])
    with np.load(out / "last_good_state.npz") as z:
        assert float(z["time"]) == pytest.approx(SAMPLE)
        assert z["pos"].shape == (12, 2) and np.all(np.isfinite(z["pos"]))
    assert not (out / "final_state.npz").exists()
    # a torn state is never checkpointed
    assert not (out / "checkpoint.npz").exists()
    assert result.summary["status"] == "interrupted"


def test_another_exception_inside_an_interval_is_a_crash_not_an_interrupt(tmp_path):
    _, out = run_raising(tmp_path, RuntimeError)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "crashed"
    assert "RuntimeError" in summary["message"] and "interrupted" not in summary["message"]
    assert "raised inside an output interval by the test" in (out / "crash.txt").read_text()
