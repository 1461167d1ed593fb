"""A run that crashes on an unexpected error keeps its series and last good state, and says so."""
import json

import numpy as np

from hybrid.core import case as casefile
from hybrid.core.metrics import Recorder
from hybrid.core.runner import run_scene
from hybrid.core.scene import make_bed


def test_crash_keeps_results(tmp_path, monkeypatch):
    """Force an exception in the 6th output interval: the run must return (no exception),
    with status "crashed", the 5 finished rows plus the initial one in series.csv, the
    last good state on disk and the traceback in crash.txt."""
    case = casefile.validate({
        "grains": {"count": 10, "youngs_modulus": 3e5},
        "scene": {"release_height": 0.004, "base_width": 0.03},
        "preparation": {"method": "lattice", "container_width": 0.004},
        "run": {"dt": 5e-5, "t_end": 0.05, "output_interval": 1e-3, "model": 1},
    })
    original = Recorder.sample
    calls = {"n": 0}

    def failing(self, sim, phi):
        calls["n"] += 1
        if calls["n"] == 7:
            raise ZeroDivisionError("injected")
        original(self, sim, phi)

    monkeypatch.setattr(Recorder, "sample", failing)
    r = run_scene(case, make_bed(case), out_dir=tmp_path, show_progress=False)
    assert r.summary["status"] == "crashed" and "injected" in r.summary["message"]
    series = np.loadtxt(tmp_path / "series.csv", delimiter=",", skiprows=1)
    assert len(series) == 6 and np.isclose(series[-1, 0], 5e-3)
    assert (tmp_path / "last_good_state.npz").is_file()
    assert "ZeroDivisionError" in (tmp_path / "crash.txt").read_text()
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "crashed"
