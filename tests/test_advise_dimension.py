"""hybrid advise's dimension choice (2D against 3D, docs/advise.md "Dimension").

The counterpart's grain count is checked against a hand computation from the measured packing
(and against cases/experiment3d.toml, made by the same rule from the paper's bed), a lattice
counterpart against the height of the lattice it builds; the cost model against the measured
tables it quotes (docs/scale/*.json, read here); the outcome differences against
docs/three_d.md's table (parsed here); the advice through real ``hybrid advise`` processes on
a small 2D cloud and a small 3D bed.
"""
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid.studies import dimension
from hybrid.studies.advise import REFERENCE, Configuration
from hybrid.core.scene import bed_path, lattice_bed
from scenes import LATTICE_40

ROOT = Path(__file__).resolve().parents[1]
D = 1.0e-3
SOFT_ADVISE = """
[run]
model = 4
dt = 5.0e-5
t_end = 0.3
output_interval = 4.0e-3
"""
TIMEOUT = 600


def measured_cpu_us(name: str) -> dict:
    """(dimension, model) -> [(grains, CPU us per particle-step)] from a bench_scale table."""
    out = {}
    for r in json.loads((ROOT / "docs" / "scale" / name).read_text()):
        key = (r.get("dimension") or 2, r["model"])
        out.setdefault(key, []).append((r["n"], 1e6 * r["cpu"] / (r["n"] * r["steps"])))
    return out


def three_d_table() -> dict:
    """docs/three_d.md's results table: {(model, dim): (T1, T2, R_all, R_90)} (first bed)."""
    rows = {}
    for line in (ROOT / "docs" / "three_d.md").read_text().splitlines():
        m = re.match(r"\| ([1-6]) \| ([23])D[^|]* \|(.*)", line)
        if m:
            cells = m.group(3).split("|")[:4]
            rows[int(m.group(1)), int(m.group(2))] = tuple(
                float(re.split(r" \+- |, ", c.strip())[0]) for c in cells)
    return rows


def test_paper_counterpart_is_the_experiment3d_count():
    """The paper's bed (seed 1, cached in cases/beds/) rebuilt in 3D: a square container of
    its width filled to its height at the 3D pour's volume fraction 0.538 -- the count
    cases/experiment3d.toml holds (4620) within 0.5 %; the lid's force per grain kept."""
    paper = casefile.load(ROOT / "cases" / "paper.toml")
    bed = np.load(bed_path(paper, ROOT / "cases"))["pos"]
    height = bed[:, 1].max() + 0.5 * D
    hand = round(0.538 * 0.01 ** 2 * height / (math.pi / 6 * D ** 3))
    other = dimension.counterpart(paper, bed)
    assert other.grains.count == hand
    assert abs(hand / casefile.load(ROOT / "cases" / "experiment3d.toml").grains.count
               - 1) < 0.005
    assert other.scene.dimension == 3
    assert other.preparation.compression_force == pytest.approx(0.05 * hand / 450)
    a, b = paper.to_dict(), other.to_dict()
    changed = {(s, k) for s in a for k in a[s] if a[s][k] != b[s][k]}
    assert changed == {("scene", "dimension"), ("grains", "count"),
                       ("preparation", "compression_force")}


def test_3d_counterpart_back_to_2d_is_the_paper_count():
    """The 3D case with a bed 45.0 mm high (the 2D paper bed's height) rebuilt in 2D at the
    2D pour's area fraction 0.786: round(0.786 * 10 mm * 45 mm / (pi/4 d^2)) = 450 grains."""
    case3 = casefile.load(ROOT / "cases" / "experiment3d.toml")
    bed = np.array([[0.0, 0.045 - 0.5 * D, 0.0]])           # only the top counts
    other = dimension.counterpart(case3, bed)
    assert other.grains.count == round(0.786 * 0.01 * 0.045 / (math.pi / 4 * D ** 2)) == 450
    assert other.scene.dimension == 2


def test_lattice_counterpart_reaches_the_same_height(tmp_path):
    """40 grains on a 5-wide hex lattice (8 rows: 7.06 d high) in 3D: 5 x 5 per fcc layer, 10
    layers (1 + round(6.06 / 0.707)), 250 grains, whose lattice stands within half a layer
    pitch of the 2D bed's height."""
    path = tmp_path / "lat.toml"
    path.write_text(LATTICE_40.format(base_width=0.03) + SOFT_ADVISE)
    case = casefile.load(path)
    bed2 = lattice_bed(40, D, 5)
    other = dimension.counterpart(case, bed2)
    assert other.grains.count == 250
    bed3 = lattice_bed(250, D, 5, dimension=3)
    h2, h3 = (b[:, 1].max() + 0.5 * D for b in (bed2, bed3))
    assert abs(h3 - h2) <= 0.5 * D / math.sqrt(2)


def test_cost_model_is_the_measured_tables():
    """The particle-step costs are bench_scale's measurements (docs/scale/*.json); at the
    paper's scale (450 / 4620 grains) the 3D/2D ratio is the measured full runs' ratio of CPU
    per simulated second (model 4, docs/advise.md "Dimension": 3D 483.2 CPU s for 0.565 s, 2D
    7.10 CPU s for 0.604 s); at 40 / 250 grains (below the tables' 450) it
    is scaled by grains x CPU per particle-step, log-log interpolated here by hand."""
    two = measured_cpu_us("scaling_models15.json")
    three = measured_cpu_us("scaling3d.json")
    for (dim, drag), table in dimension.PARTICLE_STEP_CPU_US.items():
        model = 1 if drag == "hydrodynamic" else 5
        measured = sorted((two if dim == 2 else three)[dim, model])
        assert [n for n, _ in table] == [n for n, _ in measured]
        assert [us for _, us in table] == pytest.approx([us for _, us in measured], rel=3e-3)
    measured = (483.2 / 0.565) / (7.10 / 0.604)
    assert dimension.cost_ratio(REFERENCE, 450, 4620)["ratio"] == pytest.approx(measured)
    (n_a, c_a), (n_b, c_b) = sorted(three[3, 1])[1:3]                # 2000 and 10^4 grains
    c3_4620 = c_a * (c_b / c_a) ** (math.log(4620 / n_a) / math.log(n_b / n_a))
    c3_450, c2_450 = sorted(three[3, 1])[0][1], sorted(two[2, 1])[0][1]
    paper_scale = 4620 * c3_4620 / (450 * c2_450)
    assert dimension.cost_ratio(REFERENCE, 40, 250)["ratio"] == pytest.approx(
        measured * (250 * c3_450 / (40 * c2_450)) / paper_scale, rel=3e-3)


def test_paper_scale_3d_cost_is_estimated_from_the_2d_pilot():
    """A pour of 450 grains (a 3D counterpart of 4623) is not piloted in 3D: the estimate is
    the 2D pilot's cost times model 4's measured full-run ratio, scaled from 4620 to 4623
    grains by the particle-step tables (a factor within 0.1 % of 1)."""
    paper = casefile.load(ROOT / "cases" / "paper.toml")
    bed = np.load(bed_path(paper, ROOT / "cases"))["pos"]
    cost = dimension.advice(paper, bed, REFERENCE, 0.05, cost_2d=10.0)["cost"]
    measured = (483.2 / 0.565) / (7.10 / 0.604)
    assert cost["ratio"] == pytest.approx(measured, rel=1e-3)
    assert cost["cost_3d_estimate"] == pytest.approx(10.0 * cost["ratio"])
    assert cost["source"].startswith("cost model from measured numbers")


def test_measured_outcomes_are_docs_three_d_table():
    table = three_d_table()
    for model, outcomes in dimension.MEASURED.items():
        assert tuple(v[0] for v in outcomes.values()) == table[model, 2]
        assert tuple(v[2] for v in outcomes.values()) == table[model, 3]


def hybrid(*args, cwd):
    return subprocess.run([sys.executable, "-m", "hybrid.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=TIMEOUT)


@pytest.mark.slow
def test_advise_on_a_2d_cloud_says_what_3d_costs_and_changes(tmp_path):
    """hybrid advise on the 40-grain lattice cloud: exit 0; the dimension advice names the
    outcomes whose measured 3D difference (docs/three_d.md, the advised preset or its drag and
    disturbance) is at least the tolerance, 3D's cost measured by pilots (a small lattice),
    and writes counterpart3d.toml, a loadable case of 250 grains in 3D."""
    (tmp_path / "lat.toml").write_text(LATTICE_40.format(base_width=0.03) + SOFT_ADVISE)
    proc = hybrid("advise", "lat.toml", "--tolerance", "10%", "--out", "adv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    advice = json.loads((tmp_path / "adv" / "advice.json").read_text())
    dim = advice["dimension"]
    chosen = Configuration(*(advice["chosen"][k] for k in ("drag", "added_mass", "disturbance")))
    preset = chosen.preset if chosen.preset in dimension.MEASURED else (
        4 if chosen.drag == "hydrodynamic" and chosen.disturbance else
        6 if chosen.disturbance else 1 if chosen.drag == "hydrodynamic" else 5)
    table = three_d_table()
    needs = [name for name, v2, v3 in zip(dimension.OUTCOMES, table[preset, 2], table[preset, 3])
             if abs(v3 / v2 - 1) >= 0.10]
    assert dim["measured_preset"] == preset and dim["needs_3d"] == needs
    assert needs and "radius_all" in needs            # the radii differ by 14-64 % in 3D
    assert f"3D is needed for {', '.join(needs)} at 10 %" in proc.stdout
    cost = dim["cost"]                  # 250 grains on a lattice: piloted, not modelled
    assert cost["source"].startswith("measured by pilots")
    assert cost["ratio"] == pytest.approx(cost["cost_3d"] / cost["cost_2d"])
    assert cost["ratio"] > 1.0          # 6 times the grains
    assert cost["model"]["ratio"] == pytest.approx(dimension.cost_ratio(chosen, 40, 250)["ratio"])
    other = casefile.load(tmp_path / "adv" / dim["counterpart_file"])
    assert (other.scene.dimension, other.grains.count) == (3, 250)
    assert "## Dimension" in (tmp_path / "adv" / "advice.md").read_text()


def test_advise_on_a_3d_case_says_what_2d_would_save(tmp_path):
    """hybrid advise on a 40-grain 3D lattice (two fcc layers of 5 x 5, 1.71 d high) with
    model 4: exit 0; its 2D counterpart is 5 columns in 2 rows (10 grains); the saving is
    1 - 1 / the ratio of the two measured pilot costs (10 against 40 grains: fixed costs per
    step dominate, so the ratio is near 1 and its sign not asserted); --model auto still
    refuses 3D (exit 2)."""
    (tmp_path / "b3.toml").write_text(
        LATTICE_40.format(base_width=0.02).replace("[scene]", "[scene]\ndimension = 3")
        + SOFT_ADVISE)
    proc = hybrid("advise", "b3.toml", "--out", "adv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    dim = json.loads((tmp_path / "adv" / "advice.json").read_text())["dimension"]
    assert (dim["grains_2d"], dim["grains_3d"]) == (10, 40)
    ratio = dim["cost"]["ratio"]
    assert ratio == pytest.approx(dim["cost"]["cost_3d"] / dim["cost"]["cost_2d"])
    assert dim["cost"]["model"]["ratio"] == pytest.approx(
        dimension.cost_ratio(REFERENCE, 10, 40)["ratio"])
    assert (f"2D would save ~{1 - 1 / ratio:.0%} of the cost" if ratio > 1 else
            "2D would save nothing measurable") in proc.stdout
    other = casefile.load(tmp_path / "adv" / "counterpart2d.toml")
    assert (other.scene.dimension, other.grains.count) == (2, 10)
    auto = hybrid("run", "b3.toml", "--model", "auto", cwd=tmp_path)
    assert auto.returncode == 2 and "--model auto need a 2D scene" in auto.stderr
