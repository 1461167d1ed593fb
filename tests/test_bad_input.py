"""Bad input is refused before the run, naming the field and the fix; every shipped case passes
the up-front checks of every command the docs give it (docs/release.md, "Bad input").

* Every case of cases/ and every documented command line "hybrid CMD cases/NAME.toml ..."
  (README.md, docs/*.md) passes ``--check``: the case loads and validates, and the checks the
  command makes before any work pass (options, memory, the cached bed against the resolved
  fluid); nothing is prepared, run or written.
* The resolved reference refuses, each naming its fields: grains above the water surface
  ([reference] height), a bed within a cell of the surface or the side walls, a cell under
  1.5 d or wider than the cloud.
* The dilute cloud as it was shipped (released 0.1 m up, its top at 0.194 m) is refused by
  hybrid compare --reference with exit 2 and the fix, never "a bug in hybrid".
* An input error that another exception carries is still reported as the input error.
"""
import re
import shlex
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid import cli
from hybrid.core.reference_checks import MIN_CELL_DIAMETERS, check_reference
from hybrid.core.scene import make_bed

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTED = re.compile(r"hybrid ([a-z]+) (cases/[\w.-]+\.toml)((?: --?[\w-]+(?: [\w.,%/-]+)?)*)")
#: option values in the docs that are placeholders, not values
PLACEHOLDER = re.compile(r"^[A-Z]+$")


def documented_commands() -> set[tuple[str, str, tuple[str, ...]]]:
    """(command, case, options) of every "hybrid CMD cases/X.toml [options]" in the docs, and
    hybrid run of every case (the command every case is for); placeholders (N, DIR) dropped,
    --out and --overwrite left out (the test gives its own folder)."""
    found = set()
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for cmd, case, opts in DOCUMENTED.findall(doc.read_text()):
            words = shlex.split(opts)
            kept, i = [], 0
            while i < len(words):
                word = words[i]
                value = words[i + 1] if i + 1 < len(words) and not words[i + 1].startswith("-") else None
                if word in ("--out", "--overwrite") or (value and PLACEHOLDER.match(value)):
                    pass
                else:
                    kept += [word] + ([value] if value else [])
                i += 2 if value else 1
            found.add((cmd, case, tuple(kept)))
    for path in sorted((ROOT / "cases").glob("*.toml")):
        if not path.name.startswith("sweep_"):
            found.add(("run", f"cases/{path.name}", ()))
    return found


COMMANDS = sorted(documented_commands())


def test_the_docs_name_the_commands_of_the_shipped_cases():
    """The grep finds what it should: the paper's compare against the reference, the dilute
    cloud's, a sweep file, a 3D run with its model."""
    names = {(c, case) for c, case, _ in COMMANDS}
    for expected in [("compare", "cases/paper.toml"), ("compare", "cases/dilute.toml"),
                     ("sweep", "cases/sweep_zones.toml"), ("run", "cases/experiment3d.toml"),
                     ("pareto", "cases/quick.toml"), ("advise", "cases/dilute.toml")]:
        assert expected in names
    assert all((ROOT / case).is_file() for _, case, _ in COMMANDS)


@pytest.mark.parametrize("command,case,options", COMMANDS,
                         ids=[" ".join([c, Path(p).stem, *o]) for c, p, o in COMMANDS])
def test_every_documented_command_passes_its_checks(command, case, options, tmp_path,
                                                     monkeypatch, capsys):
    """``hybrid CMD CASE ... --check`` exits 0, with the bed at hand (every pour case's bed
    of seed 1 ships), and writes nothing."""
    monkeypatch.chdir(ROOT)
    out = ["--out", str(tmp_path / "out")] if command not in ("prepare",) else []
    beds = sorted((ROOT / "cases" / "beds").iterdir())
    code = cli.main([command, case, *options, *out, "--check"])
    said = capsys.readouterr()
    assert code == 0, said.err
    assert "checks passed" in said.out and "not prepared yet" not in said.out
    assert not (tmp_path / "out").exists() and sorted((ROOT / "cases" / "beds").iterdir()) == beds


def _cloud(**changes) -> tuple[dict, np.ndarray]:
    """The dilute cloud (cases/dilute.toml) with [section] key changes, and its bed."""
    raw = tomllib.loads((ROOT / "cases" / "dilute.toml").read_text())
    for key, value in changes.items():
        section, name = key.split("__")
        raw.setdefault(section, {})[name] = value
    case = casefile.validate(raw)
    return case, make_bed(case)


def test_shipped_dilute_cloud_fits_the_reference_fluid():
    """Its top at 0.1445 m: inside the paper's 0.145 m of water and a cell below the 0.16 m
    fluid."""
    check_reference(*_cloud())


@pytest.mark.parametrize("changes,named", [
    ({"scene__release_height": 0.1},                # the cloud as it shipped: top at 0.194 m
     ["above the water surface", "0.1945 m", "[scene] release_height", "[reference] height = 0.16",
      "at most 0.063 m", "at least 0.197 m"]),
    ({"scene__release_height": 0.064,               # top 0.1585 m: under 0.16, within a cell
      "reference__physics": "stokes"},
     ["within one cell", "[reference] cell_size = 0.0025", "[reference] height"]),
    ({"scene__base_width": 0.18, "reference__physics": "stokes"},   # the cloud is 0.175 m wide
     ["the domain cuts the cloud", "[scene] base_width", "at least 0.186 m"]),
    ({"reference__cell_size": 1.4e-3},
     ["[reference] cell_size = 0.0014", "1.4 grain diameters", f"at least {MIN_CELL_DIAMETERS:g} d"]),
    ({"reference__cell_size": 0.2},
     ["[reference] cell_size = 0.2", "wider than the released cloud", "0.175"]),
])
def test_reference_refuses_a_scene_it_cannot_hold(changes, named):
    case, bed = _cloud(**changes)
    with pytest.raises(casefile.CaseError) as err:
        check_reference(case, bed)
    for text in named:
        assert text in str(err.value)


def test_one_grain_needs_no_cell_narrower_than_itself():
    """A single grain (or a one-grain-wide column) is narrower than any admissible cell: the
    cloud-width bound does not apply, the 1.5 d bound does."""
    case = casefile.load(ROOT / "cases" / "single.toml")
    check_reference(case, make_bed(case))


def test_compare_of_the_old_dilute_cloud_is_an_input_error(tmp_path, capsys):
    """The issue's reproduction: exit 2 with the fields and the fix, not exit 3 "a bug in
    hybrid"; refused before any run (no report written)."""
    text = (ROOT / "cases" / "dilute.toml").read_text().replace(
        "release_height = 0.05 ", "release_height = 0.1  ")
    assert "release_height = 0.1 " in text
    (tmp_path / "dilute.toml").write_text(text)
    code = cli.main(["compare", str(tmp_path / "dilute.toml"), "--reference", "--out",
                     str(tmp_path / "cmp")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "above the water surface" in err and "[scene] release_height" in err
    assert "bug in hybrid" not in err and not (tmp_path / "cmp" / "report.md").exists()


def test_an_input_error_inside_another_error_is_reported_as_input(monkeypatch, capsys):
    """A CaseError that another exception carries (raised from it) exits 2 with its message."""
    def carried(_args):
        try:
            raise casefile.CaseError("[grains] count = 0 is out of range; the fix")
        except casefile.CaseError as exc:
            raise RuntimeError("wrapped") from exc
    monkeypatch.setattr(cli, "cmd_models", carried)
    assert cli.main(["models"]) == 2
    err = capsys.readouterr().err
    assert "[grains] count = 0 is out of range; the fix" in err and "bug in hybrid" not in err


def test_navier_stokes_reference_holds_a_bed_right_under_the_surface():
    """The Navier-Stokes kernel folds back at the surface (fluid_ref.particle_grid), so a bed
    whose top is within a cell of the water but inside it is accepted there (the Stokes
    reference refuses it, above); one above the water is refused by both."""
    check_reference(*_cloud(scene__release_height=0.064, reference__physics="navier-stokes"))
    with pytest.raises(casefile.CaseError, match="above the water surface"):
        check_reference(*_cloud(scene__release_height=0.07, reference__physics="navier-stokes"))
