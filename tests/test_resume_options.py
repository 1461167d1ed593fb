"""`hybrid run --resume` with other options, and `--models` lists: they apply (--t-end extends the run) or are refused
(exit 2, the option named), never silently ignored (issue 8, item 4).

Independent numbers: the run's own clock.  A run stopped at t_end = 0.04 s and resumed with
--t-end 0.08 s ends at 0.08 s, with the series of an uninterrupted 0.08 s run bit for bit.
"""
import json

import numpy as np
import pytest

from hybrid.cli import EXIT_USER_ERROR, main
from test_faults import CASE     # the fault corpus's 40-grain lattice scene



@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A model-1 run to 0.04 s (to be resumed to 0.08 s), and an uninterrupted run to 0.08 s."""
    root = tmp_path_factory.mktemp("resume-options")
    short = root / "case.toml"
    short.write_text(CASE.format(model=1))
    assert main(["run", str(short), "--t-end", "0.04", "--out", str(root / "a"), "--quiet"]) == 0
    assert main(["run", str(short), "--t-end", "0.08", "--out", str(root / "b"), "--quiet"]) == 0
    return root, short


def test_t_end_extends_a_resumed_run_bit_for_bit(runs):
    root, _ = runs
    assert main(["run", "--resume", str(root / "a"), "--t-end", "0.08", "--quiet"]) == 0
    summary = json.loads((root / "a" / "summary.json").read_text())
    assert summary["simulated_time"] == pytest.approx(0.08, abs=1e-12)
    assert json.loads((root / "a" / "case.json").read_text())["run"]["t_end"] == 0.08
    assert (root / "a" / "series.csv").read_bytes() == (root / "b" / "series.csv").read_bytes()
    with np.load(root / "a" / "final_state.npz") as za, np.load(root / "b" / "final_state.npz") as zb:
        assert all(np.array_equal(za[k], zb[k]) for k in zb.files)


@pytest.mark.parametrize("extra, named", [
    (["--model", "4"], "--model"), (["--seed", "3"], "--seed"), (["--fluid", "reference"], "--fluid"),
    (["--out", "elsewhere"], "--out"), (["--overwrite"], "--overwrite"), ([], "a case file"),
])
def test_options_that_would_make_another_run_are_refused(runs, capsys, extra, named):
    """Each is refused before anything is written: the folder's series is untouched."""
    root, short = runs
    before = (root / "a" / "series.csv").read_bytes()
    args = ["run", "--resume", str(root / "a"), *extra]
    if named == "a case file":
        args.insert(1, str(short))
    assert main(args) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
    assert (root / "a" / "series.csv").read_bytes() == before


def test_t_end_before_the_resumed_time_is_refused(runs, capsys):
    root, _ = runs
    assert main(["run", "--resume", str(root / "a"), "--t-end", "0.01"]) == EXIT_USER_ERROR
    assert "--t-end" in capsys.readouterr().err


@pytest.mark.parametrize("models, named", [("1,,4", "--models"), ("1,4,", "--models"), ("", "no model"),
                                           ("1,7", "model 7"), ("4,4", "twice"), ("one", "--models")])
def test_model_lists_are_checked_like_the_case_file(runs, capsys, models, named):
    """`hybrid study --models` is refused (exit 2, no traceback) unless it names each model of
    1-6 once: an empty item is not read as nothing."""
    _, short = runs
    assert main(["study", str(short), "--models", models, "--quiet"]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
