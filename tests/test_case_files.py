"""Case files and the command line: bad input gets a one-paragraph message naming the field
and the fix (exit code 2, no traceback); the shipped cases validate; the paper case holds the
paper's numbers (SPEC.md, paper Table 1 / sect. 3.2)."""
from pathlib import Path

import pytest

from hybrid.core import case as casefile
from hybrid.cli import main

SHIPPED = sorted((Path(__file__).resolve().parents[1] / "cases").glob("*.toml"))
#: sweep files (hybrid sweep, docs/sweep.md) beside the cases; the rest are case files
SWEEPS = [p for p in SHIPPED if p.name.startswith("sweep_")]
CASES = [p for p in SHIPPED if p not in SWEEPS]


def run_cli(tmp_path, monkeypatch, capsys, text, *extra):
    monkeypatch.chdir(tmp_path)              # results/ and beds/ land in the temporary folder
    path = tmp_path / "case.toml"
    path.write_text(text)
    code = main(["run", str(path), "--quiet", *extra])
    out = capsys.readouterr()
    return code, out.out, out.err


def error_paragraph(err):
    lines = [ln for ln in err.splitlines() if ln.startswith(("error in ", "error: "))]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("text,extra,needles", [
    ("[grains]\ndiamter = 1e-3\n", (), ["diamter", "[grains]", "Did you mean 'diameter'"]),
    ("[gains]\ncount = 3\n", (), ["[gains]", "Did you mean [grains]"]),
    ("[grains]\ndiameter = \"1mm\"\n", (), ["[grains] diameter", "wrong type", "a number"]),
    ("[grains]\ncount = 4.5\n", (), ["[grains] count", "wrong type", "whole number"]),
    ("[grains]\nrestitution = true\n", (), ["[grains] restitution", "wrong type"]),
    ("[grains]\ndiameter = -1e-3\n", (), ["[grains] diameter", "-0.001", "positive"]),
    ("[run]\nmodel = 7\n", (), ["[run] model", "1 to 6"]),
    ("[run]\nmodel = 2\n", ("--model", "0"), ["--model 0", "1 to 6"]),   # the option named
    ("[run]\ndt = -5e-6\n", (), ["[run] dt", "positive"]),
    ("[fluid]\ndensity = 3000.0\n", (), ["[fluid] density", "[grains] density", "sink"]),
    ("[grains]\nrestitution = 0.01\n", (), ["[grains] restitution", "(0.05, 1]"]),
    ("[disturbance]\nkernel = \"stokes\"\n", (), ["[disturbance] kernel", "'oseen'", "'rpy'"]),
])
def test_bad_input_is_one_paragraph_naming_the_field(tmp_path, monkeypatch, capsys, text, extra,
                                                     needles):
    """Exit code 2, one 'error in ...' line (an option's: 'error: ...') on stderr containing
    the field and the fix, nothing on stdout, no traceback, and nothing prepared or written."""
    code, out, err = run_cli(tmp_path, monkeypatch, capsys, text, *extra)
    assert code == 2
    msg = error_paragraph(err)
    for needle in needles:
        assert needle in msg, (needle, msg)
    assert "Traceback" not in err and out == ""
    assert not (tmp_path / "results").exists() and not (tmp_path / "beds").exists()


@pytest.mark.parametrize("method", ["pour", "lattice"])
def test_unstable_time_step_is_refused(tmp_path, monkeypatch, capsys, method):
    """dt = 1e-4 s with E = 30 MPa, d = 1 mm: the limit 0.3 T_R is 7.34e-6 s, T_R computed here
    as pi R sqrt(rho/G) / (0.1631 nu + 0.8766) with G = E / (2 (1 + nu)).  The message names
    [run] dt and the largest allowed value."""
    import math
    g_mod = 3e7 / (2 * 1.3)
    limit = 0.3 * math.pi * 5e-4 * math.sqrt(2400 / g_mod) / (0.1631 * 0.3 + 0.8766)
    text = f"[preparation]\nmethod = \"{method}\"\n[run]\ndt = 1e-4\n"
    code, out, err = run_cli(tmp_path, monkeypatch, capsys, text)
    assert code == 2
    msg = error_paragraph(err)
    assert "[run] dt" in msg and f"{limit:.3g}" in msg
    assert "Traceback" not in err
    assert not (tmp_path / "results").exists()


def test_missing_case_file(tmp_path, monkeypatch, capsys):
    """A path that does not exist: exit 2 and a message naming it."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(tmp_path / "nope.toml"), "--quiet"]) == 2
    assert "nope.toml" in error_paragraph(capsys.readouterr().err)


def test_invalid_toml(tmp_path, monkeypatch, capsys):
    """Broken TOML syntax: exit 2, a message, no traceback."""
    code, _, err = run_cli(tmp_path, monkeypatch, capsys, "[grains\ncount = 3\n")
    assert code == 2 and "not valid TOML" in error_paragraph(err) and "Traceback" not in err


@pytest.mark.parametrize("path", CASES, ids=[p.name for p in CASES])
def test_shipped_cases_validate(path):
    """Every case in cases/ loads and validates; its model builds."""
    case = casefile.load(path)
    assert 1 <= case.run.model <= 6
    from hybrid.core.scene import force_model
    force_model(case)


@pytest.mark.parametrize("path", SWEEPS, ids=[p.name for p in SWEEPS])
def test_shipped_sweeps_validate(path):
    """Every sweep file in cases/ loads: its base case and every value validate."""
    from hybrid.studies import sweep
    assert len(sweep.load(path).points()) >= 2


def test_paper_case_holds_the_paper_scene():
    """cases/paper.toml = SPEC's scene: 450 grains, d = 1 mm, rho = 2400, E = 30 MPa, nu = 0.3,
    rho_f = 1030, mu = 1.08e-3, g = 9.81, dt = 5 us, 0.1 m release, 0.01 x 0.1 m container,
    five 2 mm wall grains, 2 mm base grains; and it equals the built-in defaults."""
    case = casefile.load(Path(__file__).resolve().parents[1] / "cases" / "paper.toml")
    g, f, s, p, r = case.grains, case.fluid, case.scene, case.preparation, case.run
    assert (g.count, g.diameter, g.density) == (450, 1e-3, 2400.0)
    assert (g.youngs_modulus, g.poisson_ratio) == (3e7, 0.3)
    assert (f.density, f.viscosity) == (1030.0, 1.08e-3)
    assert (s.gravity, s.release_height, s.base_grain_diameter) == (9.81, 0.1, 2e-3)
    assert (p.container_width, p.container_height) == (0.01, 0.1)
    assert (p.wall_grain_count, p.wall_grain_diameter) == (5, 2e-3)
    assert r.dt == 5e-6
    assert case == casefile.validate({}) and case.to_dict() == casefile.defaults()


def test_preset_models_follow_table2():
    """Paper Table 2: drag (hydrodynamic 1-4, Stokes 5-6), added mass (none 1, 5; constant 0.5 in
    2, 4, 6; concentration-dependent in 3), Stokeslets in 4 and 6."""
    from hybrid.core.scene import force_model
    case = casefile.validate({})
    expect = {1: ("hydrodynamic", "none", False), 2: ("hydrodynamic", "constant", False),
              3: ("hydrodynamic", "paper", False), 4: ("hydrodynamic", "constant", True),
              5: ("stokes", "none", False), 6: ("stokes", "constant", True)}
    for k, (drag, am, dist) in expect.items():
        fm = force_model(case, k)
        assert (fm.drag.name, fm.added_mass.law, fm.disturbance is not None) == (drag, am, dist)
        if am == "constant":
            assert fm.added_mass.coefficient == 0.5
