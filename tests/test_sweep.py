"""hybrid sweep: a tiny sweep on a LocalCluster of 2 workers, run as the user runs it.

* 2 models x 2 seeds of a 10-grain poured case, with the paper's lagged update for the
  disturbance (it diverges on a packed bed, so model 4 fails at run time, model 1 has no
  disturbance and finishes): one row per run with the varied key and the seed; the failed runs
  are listed with their reason and the others finish (exit 3: some runs failed);
* the rows of model 1 equal, to the digit, the summary.json of ``hybrid run`` of the same
  case and seed;
* every worker saw NUMBA_NUM_THREADS = 1 (a column of the table, read from numba in the run);
* the same command again runs nothing (the runs' summary.json are not rewritten) and gives
  the same table; a folder holding something else is refused;
* bad sweep files are refused with exit 2 and the key named.
"""
import csv
import json
import os
import shutil
import subprocess
import sys

import pytest

from hybrid import cli
from scenes import TINY_POUR

CASE = TINY_POUR + """
[run]
model = 1
t_end = 0.4
"""
SWEEP = """
case = "tiny.toml"
seeds = [1, 2]
[grid]
"run.model" = [1, 4]
[set]
disturbance.solve = "lagged"
"""
#: generous (s): the machine may be loaded
LIMIT = 300


def hybrid(*args, cwd):
    return subprocess.run([sys.executable, "-m", "hybrid.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=LIMIT)


def table(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    (root / "tiny.toml").write_text(CASE)
    (root / "sweep.toml").write_text(SWEEP)
    proc = hybrid("sweep", "sweep.toml", "--workers", 2, "--out", "out", cwd=root)
    return root, proc


def test_sweep_table_failed_runs_and_worker_threads(swept):
    root, proc = swept
    assert proc.returncode == 3, proc.stderr            # model 4 with the lagged update fails
    rows = table(root / "out" / "sweep.csv")
    assert [(r["run.model"], r["seed"]) for r in rows] == [("1", "1"), ("1", "2"),
                                                            ("4", "1"), ("4", "2")]
    assert [r["status"] for r in rows] == ["settled", "settled", "failed", "failed"]
    for r in rows[2:]:
        assert "lagged Stokeslet update" in r["message"] and "diverged" in r["message"]
        assert r["folder"] in proc.stdout                 # listed with the reason
    assert {r["numba_threads"] for r in rows} == {"1"}
    assert "sweep runs: 4/4 done, 2 failed" in proc.stderr and "ETA" in proc.stderr
    assert rows[0]["T1"] != rows[1]["T1"]                 # two beds: the seeds reach the runs
    assert (root / "out" / "sweep_run.model.png").stat().st_size > 0


def test_sweep_rows_equal_hybrid_run(swept):
    root, _ = swept
    rows = {r["seed"]: r for r in table(root / "out" / "sweep.csv") if r["run.model"] == "1"}
    for seed in ("2",):                                     # one suffices; each costs ~7 s
        run = hybrid("run", "tiny.toml", "--seed", seed, "--quiet", "--out", f"run{seed}",
                     cwd=root)
        assert run.returncode == 0, run.stderr
        s = json.loads((root / f"run{seed}" / "summary.json").read_text())
        for k in ("T1", "T2", "T2-T1", "radius_all", "radius_90", "simulated_time"):
            assert float(rows[seed][k]) == s[k], k
        for k in ("bouncing", "concentration_faster", "wall_effect"):
            assert rows[seed][k] == str(s["features"][k]["yes"])


def test_rerun_redoes_nothing_and_foreign_folder_refused(swept):
    root, _ = swept
    out = root / "out"
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/summary.json")}
    before = (out / "sweep.csv").read_text()
    again = hybrid("sweep", "sweep.toml", "--workers", 2, "--out", "out", cwd=root)
    assert again.returncode == 3
    assert "4 finished before (reused), 0 to run" in again.stderr
    assert {p: p.stat().st_mtime_ns for p in out.glob("runs/*/*/summary.json")} == stamps
    assert (out / "sweep.csv").read_text() == before
    (root / "foreign").mkdir()
    (root / "foreign" / "notes.txt").write_text("mine")
    refused = hybrid("sweep", "sweep.toml", "--out", "foreign", cwd=root)
    assert refused.returncode == 2 and "not a hybrid results folder" in refused.stderr
    assert os.listdir(root / "foreign") == ["notes.txt"]


def test_extend_reuses_the_runs_the_new_sweep_shares_and_drops_the_others(swept):
    """The sweep file changed (model 4 dropped, a third seed added): refused without --extend,
    naming it; with --extend the two model-1 runs are reused untouched, seed 3 is run, and
    the model-4 runs, which the new sweep lacks, are removed from the folder."""
    root, _ = swept
    shutil.copytree(root / "out", root / "ext")
    (root / "sweep2.toml").write_text(SWEEP.replace("seeds = [1, 2]", "seeds = [1, 2, 3]")
                                      .replace("[1, 4]", "[1]"))
    stamps = {p: p.stat().st_mtime_ns for p in (root / "ext").glob("runs/*1/*/summary.json")}
    assert len(stamps) == 2
    refused = hybrid("sweep", "sweep2.toml", "--out", "ext", cwd=root)
    assert refused.returncode == 2 and "--extend" in refused.stderr, refused.stderr
    ext = hybrid("sweep", "sweep2.toml", "--workers", 2, "--out", "ext", "--extend", cwd=root)
    assert ext.returncode == 0, ext.stderr
    assert "3 in all, 2 finished before (reused), 1 to run" in ext.stderr
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    rows = table(root / "ext" / "sweep.csv")
    assert [(r["run.model"], r["seed"], r["status"]) for r in rows] == [
        ("1", "1", "settled"), ("1", "2", "settled"), ("1", "3", "settled")]
    assert sorted(p.relative_to(root / "ext").as_posix()
                  for p in (root / "ext").glob("runs/*/*")) == [r["folder"] for r in rows]


@pytest.mark.parametrize("text,needle", [
    ('case = "tiny.toml"\n[grid]\n"disturbance.zones" = ["i", "vi"]\n',
     '[grid] "disturbance.zones" value \'vi\''),
    ('case = "tiny.toml"\n[grid]\n"disturbance.zone" = ["i"]\n', 'Did you mean "disturbance.zones"'),
    ('case = "tiny.toml"\n[grid]\n"grains.restitution" = 0.5\n', "give a non-empty list"),
    ('case = "tiny.toml"\nseed = 3\n', "unknown key 'seed'"),
    ('case = "tiny.toml"\n[grid]\n"preparation.seed" = [1, 2]\n', "top-level key seeds"),
    ('case = "tiny.toml"\n[ensemble]\n"grains.friction" = [0.1, 0.2]\n'
     '"grains.restitution" = [0.5]\n', "must have one length"),
    ('case = "tiny.toml"\n[ensemble]\n"grains.friction" = [0.1, 0.1]\n'
     '"grains.restitution" = [0.6, 0.6]\n', "names a point twice"),
    ('case = "missing.toml"\n', "missing.toml"),
    ('case = "tiny.toml"\n[grid]\n"run.dt" = [5e-6, 1e-3]\n', "run.dt = 0.001"),
])
def test_bad_sweep_file_is_refused_naming_the_key(tmp_path, capsys, text, needle):
    (tmp_path / "tiny.toml").write_text(CASE)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert cli.main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()                # refused before any run


def test_bad_sweep_file_exit_code_in_a_subprocess(tmp_path):
    (tmp_path / "tiny.toml").write_text(CASE)
    (tmp_path / "bad.toml").write_text('case = "tiny.toml"\n[grid]\n"run.model" = [1, 9]\n')
    proc = hybrid("sweep", "bad.toml", cwd=tmp_path)
    assert proc.returncode == 2 and '[grid] "run.model" value 9' in proc.stderr
    assert "Traceback" not in proc.stderr


def test_study_over_seeds_gives_mean_and_sd_of_the_runs(swept):
    """hybrid study --seeds 2: Table 3 and 5 are the mean and sample sd of the two runs, which
    are the sweep's runs of model 1 (same case, same beds) to the digit."""
    root, _ = swept
    proc = hybrid("study", "tiny.toml", "--seeds", 2, "--models", 1, "--workers", 2, "--quiet",
                  "--out", "study", cwd=root)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((root / "study" / "report.json").read_text())
    rows = [r for r in table(root / "out" / "sweep.csv") if r["run.model"] == "1"]
    for table_name, key in (("table3", "T1"), ("table3", "T2"), ("table5", "radius_90")):
        a, b = (float(r[key]) for r in rows)
        cell = report[table_name]["1"][key]
        assert cell["n"] == 2
        assert cell["mean"] == pytest.approx((a + b) / 2, rel=1e-12)
        assert cell["sd"] == pytest.approx(abs(a - b) / 2 ** 0.5, rel=1e-9)
    assert "+-" in (root / "study" / "report.md").read_text()
    lone = hybrid("study", "tiny.toml", "--workers", 2, cwd=root)
    assert lone.returncode == 2 and "only with --seeds" in lone.stderr


def test_grid_is_a_product_and_ensemble_a_zip(tmp_path):
    """Two grid values x two ensemble pairs = four points; dotted and quoted keys alike; [set]
    reaches every run's case, the seed each run's [preparation] seed."""
    from hybrid.studies import sweep
    (tmp_path / "tiny.toml").write_text(CASE)
    (tmp_path / "s.toml").write_text(
        'case = "tiny.toml"\nseeds = [3, 5]\n[grid]\nrun.model = [1, 4]\n[ensemble]\n'
        '"grains.friction" = [0.1, 0.2]\n"grains.restitution" = [0.6, 0.6]\n'
        '[set]\n"run.t_end" = 0.25\n')
    s = sweep.load(tmp_path / "s.toml")          # a value may repeat in an ensemble's list
    assert s.varied == ("run.model", "grains.friction", "grains.restitution")
    assert [tuple(p.values()) for p in s.points()] == [(1, 0.1, 0.6), (1, 0.2, 0.6),
                                                        (4, 0.1, 0.6), (4, 0.2, 0.6)]
    case = s.case_of(s.points()[3], 5)
    assert (case.run.model, case.grains.friction, case.grains.restitution,
            case.run.t_end, case.preparation.seed) == (4, 0.2, 0.6, 0.25, 5)
    assert len({t.key for t in sweep.tasks(s, {(sweep.slug(p), k): tmp_path / "bed.npz"
                                               for p in s.points() for k in s.seeds})}) == 8


# -- one at a time: [vary] ----------------------------------------------------------------------
VARY = """
case = "tiny.toml"
seeds = [1]
[grid]
"run.model" = [1, 5]
[vary]
"contact.rolling" = ["sds"]
"drag.cd_form" = ["dallavalle"]
"disturbance.wall" = ["blake"]
"""


def test_vary_is_one_at_a_time_around_the_base_and_leaves_out_what_a_model_does_not_read(
        tmp_path):
    """Per grid point: the base case, then each [vary] value alone (the other keys at the base
    case's values, written in every point). Model 1 has no disturbance (the wall is left out);
    model 5's Stokes drag reads no Cd and it has no disturbance (both left out)."""
    from hybrid.studies import sweep
    (tmp_path / "tiny.toml").write_text(CASE)
    (tmp_path / "s.toml").write_text(VARY)
    s = sweep.load(tmp_path / "s.toml")
    assert s.varied == ("run.model", "contact.rolling", "drag.cd_form",
                        "disturbance.wall")
    assert [tuple(p.values()) for p in s.points()] == [
        (1, "none", "paper", "mirror"), (1, "sds", "paper", "mirror"),
        (1, "none", "dallavalle", "mirror"), (5, "none", "paper", "mirror"),
        (5, "sds", "paper", "mirror")]
    assert [s.shown(p) for p in s.not_applicable()] == [
        {"run.model": 1, "disturbance.wall": "blake"},
        {"run.model": 5, "drag.cd_form": "dallavalle"}, {"run.model": 5, "disturbance.wall": "blake"}]
    assert [sweep.slug(s.shown(p)) for p in s.points()][:2] == [
        "run.model=1", "run.model=1_contact.rolling=sds"]
    assert s.values("contact.rolling") == ["none", "sds"]
    case = s.case_of(s.points()[2], 1)
    assert (case.drag.cd_form, case.contact.rolling) == ("dallavalle", "none")


def test_vary_sweep_runs_the_base_and_each_change_and_a_left_out_change_is_the_base_run(swept):
    """The vary sweep as the user runs it: its base point of model 1 is the grid sweep's model 1
    run to the digit; rolling resistance changes the run; the left-out wall change is listed,
    and `hybrid run` with it gives the base run's numbers (it was rightly left out)."""
    root, _ = swept
    (root / "vary.toml").write_text(VARY)
    proc = hybrid("sweep", "vary.toml", "--workers", 2, "--out", "vary", cwd=root)
    assert proc.returncode == 0, proc.stderr
    rows = table(root / "vary" / "sweep.csv")
    assert [(r["run.model"], r["contact.rolling"], r["drag.cd_form"]) for r in rows] == [
        ("1", "none", "paper"), ("1", "sds", "paper"), ("1", "none", "dallavalle"),
        ("5", "none", "paper"), ("5", "sds", "paper")]
    grid = {(r["run.model"], r["seed"]): r for r in table(root / "out" / "sweep.csv")}
    keys = ("T1", "T2", "radius_all", "radius_90", "simulated_time")
    assert all(rows[0][k] == grid["1", "1"][k] for k in keys)
    assert any(rows[1][k] != rows[0][k] for k in keys)
    report = (root / "vary" / "report.md").read_text()
    assert "run.model = 1, disturbance.wall = 'blake'" in report and "Left out" in report
    assert (root / "vary" / "sweep_contact.rolling.png").stat().st_size > 0
    (root / "blake.toml").write_text(CASE + '[disturbance]\nwall = "blake"\n')
    run = hybrid("run", "blake.toml", "--seed", 1, "--quiet", "--out", "blake", cwd=root)
    assert run.returncode == 0, run.stderr
    s = json.loads((root / "blake" / "summary.json").read_text())
    assert all(float(rows[0][k]) == s[k] for k in keys)


def test_vary_value_of_the_base_case_is_refused(tmp_path, capsys):
    (tmp_path / "tiny.toml").write_text(CASE)
    (tmp_path / "s.toml").write_text('case = "tiny.toml"\n[vary]\n"grains.friction" = [0.5, 0.2]\n')
    assert cli.main(["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "[vary] \"grains.friction\" value 0.5 is the base case's value" in err
    assert not (tmp_path / "out").exists()
