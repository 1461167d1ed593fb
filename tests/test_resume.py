"""A run stopped and resumed from its checkpoint gives the same result as an uninterrupted one."""
import json

import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid.cli import main
from hybrid.core.runner import SceneRun, continue_run, run_scene
from hybrid.core.scene import make_bed


def small_case(fluid_cells=False):
    raw = {"grains": {"count": 24, "youngs_modulus": 3e5},
           "scene": {"release_height": 0.004, "base_width": 0.04},
           "preparation": {"method": "lattice", "container_width": 0.004},
           "run": {"dt": 5e-5, "t_end": 0.06, "output_interval": 1e-3, "frame_interval": 5e-3}}
    if fluid_cells:
        raw["reference"] = {"cell_size": 2e-3, "height": 0.03}
    return casefile.validate(raw)


@pytest.mark.parametrize("model,fluid", [(4, "model"), (1, "reference")])
def test_resumed_run_is_bitwise_identical(tmp_path, model, fluid):
    """Run to the end in one go; run again, stopping halfway (checkpoint written), load the
    checkpoint in a new object and finish: series, final state and events must be equal bit
    for bit -- contacts, tangential history, pair list, disturbance clock and fluid included."""
    case = small_case(fluid == "reference")
    bed = make_bed(case)
    whole = run_scene(case, bed, model=model, fluid=fluid, show_progress=False)

    first = SceneRun(case, bed, model=model, fluid=fluid)
    first.advance(until_step=first.n_end // 2, out_dir=tmp_path)
    first.checkpoint(tmp_path)
    assert 0 < first.sim.step < first.n_end
    resumed = continue_run(SceneRun.resume(tmp_path), tmp_path, show_progress=False)

    assert whole.summary["T1"] is not None
    assert np.array_equal(whole.series, resumed.series)
    for key in ("pos", "vel", "omega", "fluid_velocity"):
        assert np.array_equal(whole.final[key], resumed.final[key]), key
    assert (whole.summary["T1"], whole.summary["T2"]) == (resumed.summary["T1"], resumed.summary["T2"])


def test_resume_through_the_cli(tmp_path, capsys):
    """hybrid run --resume DIR continues a checkpointed run to its t_end (0.06 s, from a stop
    at 0.02 s) and ends with the final state and series of an uninterrupted run, bit for bit;
    a folder without a checkpoint is a user error (exit 2, one message, no traceback)."""
    case = small_case()
    bed = make_bed(case)
    whole = tmp_path / "whole"
    run_scene(case, bed, model=1, out_dir=whole, show_progress=False)
    out = tmp_path / "run"
    run = SceneRun(case, bed, model=1)
    run.advance(until_step=run.n_end // 3, out_dir=out)
    run.checkpoint(out)
    assert run.sim.time == pytest.approx(0.02)
    assert main(["run", "--resume", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["simulated_time"] == pytest.approx(0.06, abs=1e-12)
    assert summary["steps"] == round(0.06 / case.run.dt)
    assert (out / "series.csv").read_bytes() == (whole / "series.csv").read_bytes()
    with np.load(out / "final_state.npz") as za, np.load(whole / "final_state.npz") as zb:
        assert set(za.files) == set(zb.files)
        for k in zb.files:
            assert np.array_equal(za[k], zb[k]), k
    assert main(["run", "--resume", str(tmp_path / "nowhere"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no checkpoint" in err and "Traceback" not in err
