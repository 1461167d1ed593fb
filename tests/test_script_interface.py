"""The interface that scripts outside the project use (the LAMMPS peers in ../shared/peers/:
``from hybrid import case``, ``hybrid.runner.run_scene``, ``hybrid.scene``; their reads
``case["run"]["dt"]``).  Issue 18 moved these modules into hybrid/core and the peers' import
failed; this keeps the names they import and the values they read."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hybrid import case as casefile
from hybrid.runner import run_scene
from hybrid.scene import bed_path, load_or_prepare_bed, release

ROOT = Path(__file__).resolve().parents[1]


def test_the_peers_read_the_case_as_a_mapping_of_the_same_values():
    case = casefile.load(ROOT / "cases" / "paper.toml")
    assert case["run"]["dt"] == case.run.dt == 5.0e-6           # the value the file states
    assert case["grains"]["count"] == 450
    assert case["scene"]["base_grain_diameter"] == 2.0e-3


def test_the_peers_release_and_run_through_the_script_names(tmp_path):
    case = casefile.load(ROOT / "cases" / "quick.toml")
    bed = load_or_prepare_bed(case, ROOT / "cases")
    assert bed_path(case, ROOT / "cases").exists()
    g = release(case, bed)
    assert int(np.sum(g.fixed == 0)) == case["grains"]["count"]
    res = run_scene(case, bed, model=5, t_end=40 * case["run"]["dt"], show_progress=False,
                    stop_when_settled=False, checkpoint_every=None)
    assert res.summary["steps"] == 40
