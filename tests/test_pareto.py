"""hybrid pareto: the Pareto front, the error arithmetic, the ensemble cache, and a tiny chart.

* pareto_front on hand-made point sets (dominated points, ties, duplicates, missing values).
* relative_error, range_error, experiment_errors and fluid_velocity_error against numbers
  worked out by hand; the time step of "dt 0.3 T_R" against the Rayleigh time computed here.
* ``hybrid pareto --quick --seeds 2`` on a 10-grain case in worker processes: one CSV row
  per run with the runs' own numbers and errors recomputed here from their summary.json;
  the paper's lagged update (diverges on a packed bed) is a failed point with its reason,
  beside the pre-run check's warning; a rerun
  redoes nothing (the summaries' modification times do not change).
"""
import csv
import json
import math

import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid import cli
from hybrid.core import paper
from hybrid.studies import pareto as P
from hybrid.core.status import FINISHED
from scenes import TINY_POUR

TINY = TINY_POUR + """
[run]
t_end = 0.4
[reference]
physics = "stokes"    # cells of d: the Navier-Stokes reference needs 1.5 d
height = 0.02
cell_size = 1.5e-3         # 1.5 d: the smallest cell the reference accepts (reference_checks)
"""


# -- the front -------------------------------------------------------------------------
def test_pareto_front_of_hand_made_sets():
    pts = [(1.0, 0.5), (2.0, 0.3), (3.0, 0.4), (4.0, 0.1), (0.5, 0.9)]
    assert P.pareto_front(pts) == [4, 0, 1, 3]              # (3, 0.4) is beaten by (2, 0.3)
    assert P.pareto_front([(1, 0.2), (1, 0.1), (2, 0.1)]) == [1]   # same cost / same error
    assert P.pareto_front([(1, 0.1), (1, 0.1)]) == [0]       # duplicates: the first
    assert P.pareto_front([(None, 0.01), (1, None), (2, 0.5), (3, math.nan)]) == [2]
    assert P.pareto_front([(1, 0.3), (2, 0.2), (3, 0.1)]) == [0, 1, 2]   # all on the front
    assert P.pareto_front([]) == []


# -- errors by hand ----------------------------------------------------------------------
def test_relative_and_range_errors():
    assert P.relative_error(0.5, 0.4) == pytest.approx(0.25)
    assert P.relative_error(0.3, 0.4) == pytest.approx(0.25)
    assert P.relative_error(None, 0.4) is None and P.relative_error(0.1, None) is None
    assert P.range_error(0.045, 0.038, 0.042) == pytest.approx(0.003 / 0.042)
    assert P.range_error(0.030, 0.032, 0.036) == pytest.approx(0.002 / 0.032)
    assert P.range_error(0.040, 0.038, 0.042) == 0.0
    assert P.range_error(None, 0.038, 0.042) is None


def test_experiment_errors():
    s = {"T1": 0.517, "T2": 0.95, "radius_all": 0.040, "radius_90": 0.0396}
    e = P.experiment_errors(s)
    assert e["T1"] == pytest.approx(0.1)                   # 0.517 against 0.47
    assert e["T2"] == pytest.approx(0.0)
    assert e["radius_all"] == 0.0                          # inside 38-42 mm
    assert e["radius_90"] == pytest.approx(0.1)            # 39.6 mm against 32-36 mm
    assert e["outcome"] == pytest.approx(0.1) and e["fluid_velocity"] is None
    assert P.experiment_errors({**s, "T2": None})["outcome"] is None   # not settled


def test_fluid_velocity_error_pairs_snapshots_within_the_fall():
    ref = {"index": np.array([1, 2, 3]), "time": np.array([0.01, 0.02, 0.03]),
           "u": np.array([[[1.0, 0.0], [0.0, 1.0]], [[2.0, 0.0], [0.0, 0.0]],
                          [[5.0, 5.0], [5.0, 5.0]]])}
    run = {"index": np.array([1, 3, 4]), "time": np.array([0.01, 0.03, 0.04]),
           "u": np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]],
                          [[9.0, 9.0], [9.0, 9.0]]])}
    # only snapshot 1 pairs before t = 0.025 s: |diff| = 1, |ref| = sqrt(2)
    assert P.fluid_velocity_error(run, ref, 0.025) == pytest.approx(1 / math.sqrt(2))
    # snapshots 1 and 3 pair before 0.035 s: diff^2 = 1 + 100, ref^2 = 2 + 100
    assert P.fluid_velocity_error(run, ref, 0.035) == pytest.approx(math.sqrt(101 / 102))
    assert P.fluid_velocity_error(run, ref, 0.005) is None           # nothing in the window
    zero = {**ref, "u": np.zeros_like(ref["u"])}
    assert P.fluid_velocity_error(run, zero, 1.0) is None             # no reference velocity
    assert P.fluid_velocity_error(zero, ref, 0.025) == pytest.approx(1.0)   # u = 0: 100 % off


def test_run_errors_against_a_run_reference():
    ref = {"status": "settled", "T1": 0.5, "T2": 1.0, "radius_all": 0.04, "radius_90": 0.03}
    run = {"status": "settled", "T1": 0.45, "T2": 1.2, "radius_all": 0.04, "radius_90": 0.033}
    e = P.run_errors(run, None, ref, None)
    assert (e["T1"], e["T2"], e["radius_all"], e["radius_90"]) == pytest.approx((0.1, 0.2, 0, 0.1))
    assert e["outcome"] == pytest.approx(0.2) and e["fluid_velocity"] is None
    assert all(v is None for v in P.run_errors(run, None, {**ref, "status": "failed"}, None).values())


def test_time_step_at_the_stability_limit_and_bad_overrides():
    base = casefile.validate({})
    g = base.grains
    shear = g.youngs_modulus / (2 * (1 + g.poisson_ratio))
    t_r = math.pi * 0.5e-3 * math.sqrt(g.density / shear) / (0.1631 * g.poisson_ratio + 0.8766)
    cfg = P.Configuration("dt", 1, {"run": {"dt": P.RayleighFraction(0.3)}})
    case = P.configuration_case(base, cfg, seed=3)
    assert case.run.dt == pytest.approx(0.3 * t_r) and 7.3e-6 < case.run.dt < 7.4e-6
    assert case.preparation.seed == 3 and base.preparation.seed == 1
    with pytest.raises(casefile.CaseError, match=r"\[run\] dtt"):
        P.configuration_case(base, P.Configuration("typo", 1, {"run": {"dtt": 1e-6}}), 1)
    with pytest.raises(casefile.CaseError, match=r"coupling_steps"):
        P.configuration_case(base, P.Configuration("neg", 1, {"run": {"coupling_steps": -1}}), 1)


def test_every_model_of_the_grid_gets_its_tight_run():
    grid = P.with_tight_runs(P.GRID)
    tight = {c.model: c for c in grid if c.tight}
    assert sorted(tight) == [1, 4, 5, 6]                    # models 2, 3: defaults only
    assert tight[4].overrides["disturbance"] == P.TIGHT_DISTURBANCE
    assert "disturbance" not in tight[1].overrides and tight[1].overrides["run"] == P.TIGHT_RUN
    assert len({c.slug for c in grid}) == len(grid)
    base = casefile.validate({})
    for c in grid:                                          # every override is a valid case value
        P.configuration_case(base, c, 1)


# -- a tiny chart, end to end --------------------------------------------------------------
@pytest.fixture(scope="module")
def chart(tmp_path_factory):
    root = tmp_path_factory.mktemp("pareto")
    (root / "tiny.toml").write_text(TINY)
    out = root / "chart"
    args = ["pareto", str(root / "tiny.toml"), "--quick", "--seeds", "2", "--out", str(out),
            "--workers", "2"]
    code = cli.main(args)
    summaries = sorted(out.glob("runs/*/seed*/summary.json"))
    mtimes = {p: p.stat().st_mtime_ns for p in summaries}
    code_again = cli.main(args + ["--quiet"])
    return out, code, code_again, mtimes


def _rows(out):
    with open(out / "pareto.csv") as fh:
        return list(csv.DictReader(fh))


def test_chart_has_a_row_per_run_with_the_runs_numbers(chart):
    out, code, _, _ = chart
    assert code == 0
    rows = _rows(out)
    names = [c.name for c in P.with_tight_runs(P.QUICK_GRID)]
    assert sorted((r["configuration"], r["seed"]) for r in rows) == sorted(
        (n, s) for n in names for s in ("1", "2"))
    ref = {r["seed"]: json.loads((out / "runs" / "reference" / f"seed{r['seed']}" / "summary.json")
                                 .read_text()) for r in rows}
    exp = paper.values("experiment")
    for r in rows:
        if r["status"] not in FINISHED:
            continue
        slug = P.Configuration(r["configuration"], None).slug
        s = json.loads((out / "runs" / slug / f"seed{r['seed']}" / "summary.json").read_text())
        assert float(r["T1"]) == pytest.approx(s["T1"], rel=1e-5)
        assert float(r["seconds_per_simulated_second"]) == pytest.approx(
            s["seconds_per_simulated_second"], rel=1e-5)
        assert float(r["err_c_T1"]) == pytest.approx(abs(s["T1"] - exp["T1"]) / exp["T1"], rel=1e-5)
        if r["configuration"] == "reference":
            assert r["err_b_T1"] == "" and r["err_a_T1"] == ""
            continue
        t1_ref = ref[r["seed"]]["T1"]
        assert float(r["err_b_T1"]) == pytest.approx(abs(s["T1"] - t1_ref) / t1_ref, rel=1e-5)
        if r["tight"] == "True":
            assert r["err_a_T1"] == ""
        if r["model"] == "1":
            assert float(r["err_b_fluid_velocity"]) == 1.0       # u = 0 against the fluid's
    m4 = [r for r in rows if r["configuration"] == "model 4"]
    assert all(0 < float(r["err_a_fluid_velocity"]) < float(r["err_b_fluid_velocity"]) for r in m4)


def test_lagged_update_is_a_failed_point_with_its_reason(chart):
    out, _, _, _ = chart
    name = "model 4, lagged"
    failed = [r for r in _rows(out) if r["configuration"] == name]
    assert len(failed) == 2
    assert all(r["status"] == "failed" and "lagged Stokeslet update" in r["message"]
               and r["preflight"] == "warn [disturbance] solve" for r in failed)
    rep = json.loads((out / "pareto.json").read_text())
    pt = rep["points"][name]
    assert pt["status"] == "failed" and pt["failed_seeds"] == 2 and "diverged" in pt["reason"]
    assert all(name not in f for panel in rep["fronts"].values() for f in panel.values())
    md = (out / "report.md").read_text()
    assert f"- {name}: failed on 2 of 2 seeds: the paper's lagged" in md
    others = [p for n, p in rep["points"].items() if n != name]
    assert all(p["status"] == "ok" for p in others)


def test_fronts_are_the_non_dominated_configurations(chart):
    out, _, _, _ = chart
    rep = json.loads((out / "pareto.json").read_text())
    for panel in ("a", "b", "c"):
        pts = {n: (p["cost"]["mean"], p["errors"][panel]["outcome"]["mean"])
               for n, p in rep["points"].items() if panel in p["errors"]}
        front = rep["fronts"][panel]["outcome"]
        assert front and set(front) <= set(pts)
        for n in front:
            c, e = pts[n]
            assert not any(c2 <= c and e2 <= e and (c2, e2) != (c, e) for c2, e2 in pts.values())
    md = (out / "report.md").read_text()
    assert "The Pareto front, cheapest first: " + rep["fronts"]["b"]["outcome"][0] in md
    for name in ("pareto.png", "pareto_quantities.png"):
        assert (out / name).stat().st_size > 10_000


def test_rerun_redoes_no_finished_run(chart):
    out, _, code_again, mtimes = chart
    assert code_again == 0 and len(mtimes) == 2 * len(P.with_tight_runs(P.QUICK_GRID))
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes
    rep = json.loads((out / "pareto.json").read_text())
    assert rep["run_wall_seconds"] == 0.0
    assert all(r["cached"] for r in rep["runs"] if r["status"] in FINISHED | {"failed"})


def test_bad_arguments_get_a_message_naming_them(tmp_path, capsys):
    (tmp_path / "tiny.toml").write_text(TINY)
    assert cli.main(["pareto", str(tmp_path / "tiny.toml"), "--seeds", "0"]) == 2
    assert "--seeds 0: the chart needs at least one prepared bed" in capsys.readouterr().err
    assert cli.main(["pareto", str(tmp_path / "tiny.toml"), "--workers", "0"]) == 2
    assert "--workers 0: at least one worker process" in capsys.readouterr().err
    assert not (tmp_path / "beds").exists()                 # refused before any work


def _crowded_report():
    """A pareto.json dict by hand: eight configurations, five of them crowded within a few
    per cent of one another in cost and error (names as long as the real ones), two failed
    side by side, one on the front alone."""
    def stats(v):
        return {"mean": v, "min": 0.9 * v, "max": 1.1 * v, "n": 2}
    crowd = [(3.0, 0.60), (3.1, 0.61), (3.2, 0.60), (3.05, 0.62), (3.15, 0.59)]
    points = {}
    for k, (cost, err) in enumerate(crowd + [(1.5, 0.02)]):
        points[f"model {k % 6 + 1}, coupling {10 * k} and dt 0.3 T_R"] = {
            "model": k % 6 + 1, "fluid": "model", "tight": k == 2, "status": "ok",
            "cost": stats(cost),
            "errors": {p: {P.OUTCOME: stats(err * f)} for p, f in (("a", 1), ("b", 1.2), ("c", 1.5))}}
    for k in range(2):
        points[f"model 4, lagged {k}"] = {"model": 4, "fluid": "model", "tight": False,
                                          "status": "failed", "cost": stats(20.0 + k),
                                          "errors": {}}
    names = list(points)
    return {"case": "crowded", "grains": 9, "seeds": [1, 2], "good_enough": 0.05,
            "panels": dict(P.PANELS), "quantities": [P.OUTCOME],
            "reference_vs_experiment": {P.OUTCOME: 0.3},
            "fronts": {p: {P.OUTCOME: [names[5]]} for p in "abc"}, "points": points}


def test_chart_numbers_do_not_overprint_and_every_panel_has_a_y_label():
    """pareto.png: each point carries its key number (hybrid.studies.pareto_report.key_numbers),
    placed so that no two numbers overlap and none leaves its panel, even in a crowd of
    five points; every panel has a y label; the key below names every configuration and
    what each marker means (before: names overprinted each other and ran into the next
    panel, only panel (a) had a y label, the markers were explained in the title only)."""
    from matplotlib.text import Text

    from hybrid.studies.pareto_report import chart_figure, key_numbers
    report = _crowded_report()
    fig = chart_figure(report)
    renderer = fig.canvas.get_renderer()
    number = key_numbers(report)
    assert sorted(number.values()) == list(range(1, len(report["points"]) + 1))
    for ax in fig.axes:
        assert ax.get_ylabel()
        # the numbers' own boxes (an Annotation's extent includes its leader line)
        for t in ax.texts:
            t.update_positions(renderer)
        boxes = [Text.get_window_extent(t, renderer) for t in ax.texts]
        assert sorted(int(t.get_text()) for t in ax.texts) == sorted(number.values())
        frame = ax.get_window_extent(renderer)
        for i, a in enumerate(boxes):
            assert frame.x0 <= a.x0 and a.x1 <= frame.x1 and frame.y0 <= a.y0 and a.y1 <= frame.y1
            assert not any(a.overlaps(b) for b in boxes[i + 1:])
    key = " ".join(t.get_text() for legend in fig.legends for t in legend.get_texts())
    for name, k in number.items():
        assert f"{k}  {name}" in key
    assert "tight run" in key and "failed" in key and "Pareto front" in key
