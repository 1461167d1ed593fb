"""hybrid.studies.study on tiny cases: every model reported, failures with their reason, numbers as run.

* Models 1 and 5 on 10 grains (0.05 s): report.md holds both models' rows beside the paper's
  values for those models (Table 3: T1 0.85 and 0.23), report.json's numbers are those of each
  run's summary.json, and the overlaid figures are written.
* Model 4 with the paper's literal lagged Stokeslet update on a 40-grain lattice diverges
  (hybrid/forces/disturbance.py): reported as failed with the divergence message, not left out.
* A run_scene that raises is reported as "error" with the exception text, and the study goes on.
"""
import json

import pytest

from hybrid.core import case as casefile
from hybrid.core import paper
from hybrid.studies import study
from hybrid.core.scene import make_bed

TINY = {"grains": {"count": 10}, "preparation": {"method": "lattice", "container_width": 0.004},
        "scene": {"release_height": 0.005, "base_width": 0.03},
        "run": {"t_end": 0.05, "dt": 5e-6}}


def rows(md, first, second):
    return [l for l in md.splitlines() if l.startswith(f"| {first} | {second} ")]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    case = casefile.validate(TINY)
    rep = study.run_study(case, make_bed(case), out, models=(1, 5), show_progress=False,
                          case_name="tiny")
    return out, rep


def test_report_has_both_models_with_paper_values(tiny):
    out, _ = tiny
    md = (out / "report.md").read_text()
    t1_m1, t1_m5 = rows(md, "T1", "1"), rows(md, "T1", "5")
    assert len(t1_m1) == 1 and "| 0.85 |" in t1_m1[0]
    assert len(t1_m5) == 1 and "| 0.23 |" in t1_m5[0]
    assert "| 1.58 |" in rows(md, "T2", "1")[0] and "| 0.5 |" in rows(md, "T2", "5")[0]
    assert "| 29 |" in rows(md, "all grains", "1")[0] and "| 93 |" in rows(md, "all grains", "5")[0]
    assert "| 38-42 |" in rows(md, "all grains", "1")[0]
    assert len(rows(md, "5", "bouncing")) == 1 and "| yes |" in rows(md, "5", "bouncing")[0]
    for name in ("fig5.png", "fig6.png", "report.json"):
        assert (out / name).stat().st_size > 0
    assert "![Fig. 5](fig5.png)" in md and "## How to read this" in md


def test_report_json_equals_the_runs_summaries(tiny):
    out, rep = tiny
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk["table3"] == json.loads(json.dumps(rep["table3"]))
    for m in (1, 5):
        s = json.loads((out / f"model{m}" / "summary.json").read_text())
        r = on_disk["runs"][str(m)]
        assert r["status"] == s["status"] and r["message"] == s["message"]
        assert r["wall_seconds"] == s["wall_seconds"]
        for k in ("T1", "T2", "T2-T1"):
            c = on_disk["table3"][str(m)][k]
            assert c["ours"] == s[k] and c["paper"] == paper.values(m)[k]
            if s[k] is not None:
                assert c["ours_minus_paper"] == pytest.approx(s[k] - paper.values(m)[k])
        for k in ("radius_all", "radius_90"):
            assert on_disk["table5"][str(m)][k]["ours"] == s[k]
        for k in ("bouncing", "concentration_faster", "wall_effect"):
            c = on_disk["table4"][str(m)][k]
            assert c["ours"] == s["features"][k]["yes"]
            assert c["value"] == s["features"][k]["value"]
            assert c["agrees_with_paper"] == (s["features"][k]["yes"] == paper.values(m)[k])


def test_failing_model_is_reported_with_its_reason(tmp_path):
    case = casefile.validate({
        "grains": {"count": 40}, "preparation": {"method": "lattice", "container_width": 0.005},
        "scene": {"release_height": 0.005, "base_width": 0.03},
        "run": {"t_end": 0.05, "dt": 5e-6}, "disturbance": {"solve": "lagged"}})
    rep = study.run_study(case, make_bed(case), tmp_path, models=(4,), show_progress=False)
    assert rep["runs"]["4"]["status"] == "failed"
    assert "diverged" in rep["runs"]["4"]["message"]
    md = (tmp_path / "report.md").read_text()
    run_row = [l for l in md.splitlines() if l.startswith("| 4 | ")]
    assert run_row and "| failed |" in run_row[0] and "diverged" in run_row[0]
    assert "| 0.23 |" in rows(md, "T1", "4 (failed)")[0]
    assert json.loads((tmp_path / "report.json").read_text())["runs"]["4"]["status"] == "failed"


def test_run_scene_raising_is_an_error_row(tmp_path, monkeypatch):
    import hybrid.core.runner

    def boom(*args, **kwargs):
        raise RuntimeError("out of cheese")

    monkeypatch.setattr(hybrid.core.runner, "run_scene", boom)
    case = casefile.validate(TINY)
    rep = study.run_study(case, make_bed(case), tmp_path, models=(2, 3), show_progress=False)
    for m in ("2", "3"):
        assert rep["runs"][m]["status"] == "error"
        assert "RuntimeError: out of cheese" in rep["runs"][m]["message"]
        assert rep["table3"][m]["T1"]["ours"] is None
        assert rep["table3"][m]["T1"]["paper"] == paper.values(int(m))["T1"]
    md = (tmp_path / "report.md").read_text()
    assert "| 2 (error) |" in md and "out of cheese" in md
    assert rep["figures"] == [] and "no figures" in md
