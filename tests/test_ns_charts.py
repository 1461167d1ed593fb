"""The charts and the advice against the reference [reference] physics chooses (issue 17, item 4).

* The Navier-Stokes reference's self-mobility (hybrid.studies.fluid_errors.reference_mobility): from
  rest, one step's response to a force is exactly proportional to the step (the explicit terms
  vanish at u = 0 and the projection is linear), which is what lets it be measured once per
  second of step and scaled by the step the run last took; the Stokes physics keeps the Stokes
  solver's value unchanged.
* ``hybrid compare --reference`` on ten grains at Re ~ 120: the report names the Navier-Stokes
  physics and why, the experiment's row carries hybrid.core.paper's numbers, each snapshot's
  self-mobility is the per-second value times a fluid step no longer than [reference] dt.
* In 3D compare is refused (exit 2) naming `hybrid run CASE --fluid reference`.
* ``hybrid pareto`` (run_pareto on a grid of the reference alone, one seed, in a thread):
  panel (b) is named Navier-Stokes, and the experiment's line on it is the reference run's
  own distance from the experiment, recomputed here from its summary.json and Table 5.
"""
import json

import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid.core import paper
from hybrid.cli import main
from hybrid.studies.fluid_errors import _NavierStokesProbe, reference_mobility, self_mobility
from hybrid.core.scene import reference_solver

from scenes import TINY_REFERENCE

CASE = TINY_REFERENCE


def _case(tmp_path, text=CASE, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_navier_stokes_self_mobility_scales_with_the_step_and_stokes_is_unchanged(tmp_path):
    case = casefile.load(_case(tmp_path))
    mob = reference_mobility(case)
    assert mob.physics == "navier-stokes" and "Reynolds number" in mob.why
    from hybrid.core import ns_reference
    point = np.array([0.0, 0.5 * case.reference.height])
    at = {dt: self_mobility(lambda: _NavierStokesProbe(ns_reference.source_of(case, mob.why), dt),
                            point) for dt in (2e-4, 8e-4)}
    assert at[2e-4] > 0
    assert at[8e-4] / at[2e-4] == pytest.approx(4.0, rel=1e-6)
    assert mob.value == pytest.approx(at[8e-4] / 8e-4, rel=1e-6)
    # a short step's response is inertial: s / dt = (kept by the projection, ~1/2 in 2D) /
    # (rho x the kernel's area, ~h^2 here where the kernel is narrower than a cell): its order
    h = 0.03 / 10
    assert 0.05 < mob.value * case.fluid.density * h * h < 5.0
    stokes = casefile.load(_case(tmp_path, CASE + 'physics = "stokes"\n', "stokes.toml"))
    ms = reference_mobility(stokes)
    assert ms.physics == "stokes"
    assert ms.value == self_mobility(lambda: reference_solver(stokes), point)
    assert ms.at(None) == ms.value


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A folder with CASE, shared so that compare and pareto prepare its bed once."""
    root = tmp_path_factory.mktemp("ns-charts")
    _case(root)
    return root


@pytest.fixture(scope="module")
def compared(root):
    path = root / "case.toml"
    code = main(["compare", str(path), "--reference", "--models", "1", "--snapshot-interval",
                 "0.01", "--quiet", "--out", str(root / "cmp")])
    return code, root / "cmp"


def test_compare_reports_the_navier_stokes_physics_and_the_experiment(compared):
    code, out = compared
    assert code == 0
    r = json.loads((out / "report.json").read_text())
    assert r["physics"]["reference"] == "navier-stokes"
    assert "exceeds 1" in r["physics"]["why"]
    assert "navier-stokes(" in r["reference"]
    t1, t2, _ = paper.TABLE3["experiment"]
    (ra_lo, ra_hi), (r9_lo, r9_hi) = paper.TABLE5["experiment"]
    assert r["experiment"]["T1"] == t1 == 0.47
    md = (out / "report.md").read_text()
    assert "Reference physics: Navier-Stokes" in md
    assert (f"| experiment (paper, 3D release) | {t1:g} | {t2:g} | {ra_lo * 1e3:g}-{ra_hi * 1e3:g} | "
            f"{r9_lo * 1e3:g}-{r9_hi * 1e3:g} |") in md
    assert "carries that inertia" in md
    # each snapshot's s is the per-second value times the step the fluid last took
    assert len(r["snapshots"]) == 2
    for s in r["snapshots"]:
        step = s["self_mobility"] / r["self_mobility"]
        assert 0 < step <= 1e-3 * (1 + 1e-12)          # [reference] dt's default cap


def test_compare_in_3d_is_refused_naming_the_3d_reference_run(tmp_path, capsys):
    path = _case(tmp_path, CASE.replace("[scene]", "[scene]\ndimension = 3"))
    assert main(["compare", str(path), "--reference", "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "hybrid run CASE --fluid reference" in err and "--model auto need a 2D scene" in err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_pareto_names_the_navier_stokes_reference_and_draws_the_experiment(root, monkeypatch):
    from concurrent.futures import ThreadPoolExecutor

    from hybrid.studies import pareto as P
    from hybrid.studies.pareto_report import experiment_line, markdown
    # the two figures cost ~10x the runs here; what they draw for the experiment is
    # experiment_line's value, checked below
    monkeypatch.setattr(P, "write_report", lambda report, out: [])
    case = casefile.load(root / "case.toml")
    grid = (P._c("reference", None, P.REFERENCE_FLUID),)      # no model: no tight run either
    with ThreadPoolExecutor(1) as pool:
        r = P.run_pareto(case, root, root / "pareto", seeds=1, grid=grid, executor=pool,
                         workers=1, progress=lambda msg: None)
    assert r["reference_physics"]["physics"] == "navier-stokes"
    assert "Navier-Stokes" in r["panels"]["b"] and "Navier-Stokes" not in r["panels"]["a"]
    summary = json.loads(next((root / "pareto" / "runs").glob("reference/seed1/summary.json"))
                         .read_text())
    assert "navier-stokes(" in summary["force_model"]
    lo, hi = paper.TABLE5["experiment"][0]
    ra = summary["radius_all"]
    expected = (lo - ra) / lo if ra < lo else max(0.0, (ra - hi) / hi)
    assert r["reference_vs_experiment"]["radius_all"] == pytest.approx(expected, rel=1e-12)
    assert experiment_line(r, "b", "radius_all") == r["reference_vs_experiment"]["radius_all"]
    assert experiment_line(r, "c", "radius_all") is None
    # not settled in 0.02 s: no T1, so no outcome error and no line for it
    assert "outcome" not in r["reference_vs_experiment"] and summary["T1"] is None
    md = markdown({**r, "reference_vs_experiment": {"outcome": 0.25}})
    assert "Against the two-way coupled Navier-Stokes reference (modelling error)" in md
    assert "is 25 % from the experiment" in md
    assert "from the experiment" not in markdown(r)           # no outcome error, no sentence


# -- advise: the finite-Re section -----------------------------------------------------------
def test_oseen_lengths_of_a_hand_case():
    """Water (nu = 1.08e-3 / 1030), d = 1 mm, w = 0.1 m/s, spacing 1.2 d, a cloud 10 mm wide at
    0.2 m/s: Re = 1e-3 x 0.1 / nu = 95.4, l = nu / w = 10.5 um < 1.2 mm, nu / U = 5.24 um <
    10 mm; and a syrup 1000x as viscous at 1 mm/s, where every length exceeds its distance."""
    from hybrid.studies.finite_re import oseen_lengths
    case = casefile.validate({"fluid": {"viscosity": 1.08e-3, "density": 1030.0},
                              "grains": {"diameter": 1e-3}})
    diag = {"terminal_speed_hydrodynamic_lone": 0.1, "cloud_speed": 0.2, "cloud_width": 0.01,
            "nearest_spacing_diameters": 1.2}
    nu = 1.08e-3 / 1030.0
    v = oseen_lengths(case, diag)
    assert v["grain_reynolds"] == pytest.approx(1e-4 / nu) == pytest.approx(95.37, rel=1e-3)
    assert v["grain_oseen_length"] == pytest.approx(nu / 0.1)
    assert v["spacing"] == pytest.approx(1.2e-3)
    assert v["cloud_oseen_length"] == pytest.approx(nu / 0.2)
    assert v["cloud_reynolds"] == pytest.approx(0.01 * 0.2 / nu)
    assert v["grain_reynolds_outside"] and v["spacing_outside"] and v["cloud_outside"]
    syrup = case.replace({"fluid": {"viscosity": 1.08}})
    slow = {**diag, "terminal_speed_hydrodynamic_lone": 1e-3, "cloud_speed": 1e-3}
    v = oseen_lengths(syrup, slow)
    assert v["grain_reynolds"] == pytest.approx(1e-6 / (nu * 1e3))        # 9.5e-4
    assert v["grain_oseen_length"] == pytest.approx(1.048, rel=1e-3)      # m: >> spacing, cloud
    assert not v["outside"]


def test_advise_names_the_finite_re_alternatives_with_their_costs(tmp_path, monkeypatch, capsys):
    """hybrid advise on ten grains in water: the Stokeslet superposition is outside its
    validity at the lone grain's Re, the Navier-Stokes reference's cost is its timed step over
    the step the CFL rule gives at the impact speed, plus the cheapest piloted configuration's
    cost; the oseenlet law is named exactly when it is registered."""
    from hybrid.studies import finite_re
    from scenes import TINY_POUR
    path = _case(tmp_path, TINY_POUR + "[run]\nt_end = 0.4\n", "adv.toml")
    assert main(["advise", str(path), "--out", str(tmp_path / "adv")]) == 0
    out = capsys.readouterr().out
    assert "finite Reynolds number" in out and "is outside its validity here" in out
    a = json.loads((tmp_path / "adv" / "advice.json").read_text())
    fr, d = a["finite_reynolds"], a["diagnostics"]
    assert fr["validity"]["grain_reynolds"] > 50 and fr["validity"]["outside"]
    ns = fr["alternatives"][0]["detail"]
    h = 2.5e-3                                           # [reference] cell_size's default
    assert ns["shape"] == [round(0.03 / h), round(0.16 / h)]
    step = min(0.5 / (d["impact_speed"] * 2 / h), 1e-3)
    assert ns["fluid_step"] == pytest.approx(step, rel=1e-9)
    costs = [c["cost"] for c in a["candidates"] if c.get("cost") is not None]
    assert ns["seconds_per_simulated_second"] == pytest.approx(
        ns["seconds_per_fluid_step"] / step + min(costs), rel=1e-9)
    names = [x["name"] for x in fr["alternatives"]]
    assert any("cloud model" in n for n in names)
    assert ('disturbance = "oseenlet"' in " ".join(names)) == ("oseenlet" in finite_re.FLUID_VELOCITY_SOURCES)
    # both cases of the registry, from the same diagnostics (no rerun)
    bed = np.zeros((1, 2))
    for registered in (set(), {"oseenlet"}):
        monkeypatch.setattr(finite_re, "FLUID_VELOCITY_SOURCES", registered)
        monkeypatch.setattr(finite_re, "navier_stokes_cost", lambda *args: {"available": False, "why": "-"})
        alts = finite_re.finite_reynolds(casefile.load(path), bed, d, None, 5.0, 1.0)["alternatives"]
        oseen = [x for x in alts if "oseenlet" in x["name"]]
        assert len(oseen) == len(registered)
        # the Stokeslet pilot's cost x the ratio measured on the paper bed, said so
        assert all(x["cost"] == 5.0 * finite_re.OSEENLET_COST_RATIO and "estimate" in x["how"]
                   for x in oseen)
