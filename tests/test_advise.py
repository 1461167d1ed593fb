"""hybrid advise: the advice against independent physics, screens by their numbers, the CLI.

A single grain's terminal speed under each drag law is computed here independently (brentq on
drag = buoyant weight, eqs. 6-9 written out as in test_single_grain.py, and Stokes' law).
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from scipy.optimize import brentq

from hybrid.core import case as casefile
from hybrid.studies.advise import CANDIDATES, COST_TIE, advise, chosen_configuration
from hybrid.cli import main
from hybrid.core.scene import load_or_prepare_bed

G = 9.81
PHI_LONE = math.pi / 400.0          # eq. 3: a lone grain counts itself
SINGLE = """
[grains]
count = 1
youngs_modulus = 1.0e5      # soft: contacts play no part, dt can be large
[fluid]
viscosity = {mu}
[scene]
release_height = 0.05
base_width = 0.02
[preparation]
method = "lattice"
[drag]
cd_form = "{cd_form}"
[run]
model = 1
dt = 1.0e-4
t_end = 0.5
output_interval = 1.0e-3
"""


def write_case(tmp_path: Path, mu: float = 1.08e-3, cd_form: str = "paper") -> Path:
    path = tmp_path / "single.toml"
    path.write_text(SINGLE.format(mu=mu, cd_form=cd_form))
    return path


def terminal_speeds(case) -> dict:
    """Independent terminal speeds (m/s) of a lone grain: hydrodynamic (eqs. 6-9), Stokes."""
    g, f = case.grains, case.fluid
    d, rho_f, mu = g.diameter, f.density, f.viscosity
    weight = (g.density - rho_f) * math.pi / 6.0 * d ** 3 * G
    squared = case.drag.cd_form == "dallavalle"

    def hydro(v):
        re = rho_f * d * v / mu
        cd = 0.63 + 4.8 / math.sqrt(re)
        cd = cd * cd if squared else cd
        beta = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
        return 0.5 * cd * rho_f * math.pi * d ** 2 / 4.0 * (1 - PHI_LONE) ** -beta * v * v - weight

    return {"hydrodynamic": brentq(hydro, 1e-9, 10.0, xtol=1e-14),
            "stokes": weight / (3.0 * math.pi * mu * d)}


def advice_for(path: Path, tol: float) -> tuple[dict, dict]:
    case = casefile.load(path)
    return advise(case, load_or_prepare_bed(case, path.parent), tol), case


@pytest.mark.slow
def test_single_grain_gets_the_cheapest_model_within_tolerance(tmp_path):
    """Among the configurations whose (independent) terminal speed is within 5 % of the
    reference's, the advice has the fewest parts, and no piloted one within is cheaper by more
    than the cost tie; in water that is model 1 (Stokes drag is 5x off at Re 120)."""
    tol = 0.05
    advice, case = advice_for(write_case(tmp_path), tol)
    v = terminal_speeds(case)
    image = 1.0 + advice["diagnostics"]["self_image"]         # the reference's mirror image
    v_ref = v["hydrodynamic"] * image
    within = [c for c in CANDIDATES
              if abs(v[c.drag] * (image if c.disturbance else 1.0) / v_ref - 1.0) < tol]
    chosen = chosen_configuration(advice)
    assert chosen in within
    assert chosen.parts == min(c.parts for c in within)
    assert chosen.preset == 1
    costs = [r["cost"] for r in advice["candidates"] if r.get("within")]
    assert advice["chosen"]["cost"] <= min(costs) * (1.0 + COST_TIE)
    assert advice["chosen"]["error"] == pytest.approx(abs(v["hydrodynamic"] / v_ref - 1), rel=1e-3)


def test_tiny_reynolds_number_picks_stokes_drag(tmp_path):
    """A 1 mm grain in a 0.3 Pa s fluid (Re ~ 1e-2, above the 1e-3 floor of [drag] re_min;
    Dallavalle's Cd): Stokes drag's terminal
    speed is within 5 % of the hydrodynamic law's (the screen's number is that difference),
    so the advice is model 5."""
    advice, case = advice_for(write_case(tmp_path, mu=0.3, cd_form="dallavalle"), 0.05)
    v = terminal_speeds(case)
    drag = next(s for s in advice["screens"] if s["part"] == "drag")
    assert drag["estimate"] == pytest.approx(abs(v["stokes"] / v["hydrodynamic"] - 1), rel=1e-4)
    assert drag["decision"] == "drop" and drag["estimate"] < 0.05
    assert chosen_configuration(advice).preset == 5


def test_huge_tolerance_drops_every_part(tmp_path):
    """mu = 0.02 Pa s (Re ~ 1): Stokes drag is ~40 % off, kept at 5 %, dropped at 90 %."""
    path = write_case(tmp_path, mu=0.02)
    strict, _ = advice_for(path, 0.05)
    loose, _ = advice_for(path, 0.9)
    assert 0.05 < next(s for s in strict["screens"] if s["part"] == "drag")["estimate"] < 0.9
    assert chosen_configuration(strict).preset == 1
    assert chosen_configuration(loose).preset == 5
    assert {n["part"] for n in loose["not_needed"]} == {"disturbance", "added_mass", "drag"}


def test_model_auto_through_the_cli(tmp_path, monkeypatch, capsys):
    """hybrid run CASE --model auto exits 0, says what it chose, and summary.json names it;
    a second run reads the cached advice."""
    path = write_case(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(path), "--model", "auto", "--quiet", "--t-end", "0.05"]) == 0
    assert "--model auto chose model 1" in capsys.readouterr().err
    summary = json.loads((tmp_path / "results" / "single-auto" / "summary.json").read_text())
    assert summary["advice"]["preset"] == 1
    assert summary["advice"]["case_keys"]["force_model"]["disturbance"] == "none"
    assert summary["force_model"].startswith("drag=hydrodynamic, added_mass=none")
    assert main(["run", str(path), "--model", "auto", "--quiet", "--t-end", "0.05",
                 "--overwrite"]) == 0
    assert summary["advice"]["source"] == "computed for this run"
    again = json.loads((tmp_path / "results" / "single-auto" / "summary.json").read_text())
    assert again["advice"]["source"] == "cached advice.json"


@pytest.mark.parametrize("argv,option", [
    (["advise", "CASE", "--tolerance", "150%"], "--tolerance"),
    (["advise", "CASE", "--tolerance", "five"], "--tolerance"),
    (["run", "CASE", "--model", "best"], "--model"),
    (["run", "CASE", "--tolerance", "5%"], "--tolerance"),
])
def test_bad_options_exit_2_naming_the_option(tmp_path, argv, option):
    path = write_case(tmp_path)
    argv = [str(path) if a == "CASE" else a for a in argv]
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", *argv], capture_output=True,
                          text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert option in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("cost, other_cost, words", [
    (1.0, 0.89, "1.12x slower than the reference"),   # a speed-up of 0.89: slower
    (1.0, 1.3, "1.3x faster than the reference"),
    (2.0, 2.0005, "as fast as the reference"),          # equal to the 3 digits shown
    (0.1, 1.0, "10x faster than the reference"),
    (5.0, 1.0, "5x slower than the reference")])
def test_time_ratio_says_slower_or_faster_by_the_ratio_above_one(cost, other_cost, words):
    """The advice's one wording of a cost against another: the ratio above 1 with the word
    that fits (before, a 0.89x speed-up was printed as "0.89x faster")."""
    from hybrid.studies.advise_report import time_ratio
    assert time_ratio(cost, other_cost, "the reference") == words
