"""The typed, frozen Case: one declaration per key (default, kind, check, unit, help) gives the
attribute, the validation, `hybrid keys` and docs/case_keys.md."""
import dataclasses
import json
from pathlib import Path

import pytest

from hybrid.core import case as casefile
from hybrid.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_the_key_table_in_docs_is_the_declarations():
    """docs/case_keys.md is generated: equal to keys_markdown() of today's SCHEMA."""
    committed = (ROOT / "docs" / "case_keys.md").read_text()
    assert committed == casefile.keys_markdown(), (
        f"docs/case_keys.md is not the declarations' table; write it anew with "
        f"{casefile.KEYS_DOC_COMMAND}")


def test_every_key_declares_its_help_a_number_its_si_unit_and_a_name_none():
    """A name (a choice among registered laws, a switch) has no unit; "-" is a dimensionless
    number's, "d" a length in grain diameters."""
    for section, fields in casefile.SCHEMA.items():
        for key, fld in fields.items():
            assert fld.help.strip(), f"[{section}] {key} declares no help"
            if fld.kind in (int, float):
                assert fld.unit, f"[{section}] {key} declares no unit"
            else:
                assert fld.unit == "", f"[{section}] {key} is a name and has no unit"


def test_sections_are_frozen_dataclasses_typed_and_defaulted_as_declared():
    case = casefile.validate({})
    for section, fields in casefile.SCHEMA.items():
        sec = getattr(case, section)
        got = {f.name: (f.type, f.default) for f in dataclasses.fields(sec)}
        assert got == {k: (f.kind, f.default) for k, f in fields.items()}
        assert sec.to_dict() == {k: f.default for k, f in fields.items()}
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.grains.count = 10
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.grains = case.fluid
    # the scripts' read (hybrid.case, tests/test_script_interface.py) is a read only
    assert case["grains"] is case.grains and case["grains"]["count"] == case.grains.count
    with pytest.raises(TypeError):
        case["grains"] = case.fluid
    with pytest.raises(TypeError):
        case.grains["count"] = 10


def test_values_are_parsed_as_the_file_gives_them_and_case_json_keeps_its_text():
    """An int for a float key is a float (1 -> 1.0 in case.json), an int stays an int; the
    JSON of to_dict() is the merged dict of defaults and file, section and key order kept."""
    raw = {"grains": {"density": 2500, "count": 40}, "run": {"t_end": 2}}
    case = casefile.validate(raw)
    assert type(case.grains.density) is float and type(case.grains.count) is int
    merged = casefile.defaults()
    merged["grains"] |= {"density": 2500.0, "count": 40}
    merged["run"]["t_end"] = 2.0
    assert json.dumps(case.to_dict(), indent=2) == json.dumps(merged, indent=2)
    assert '"density": 2500.0,' in json.dumps(case.to_dict(), indent=2)


def test_replace_checks_again_and_leaves_the_original():
    case = casefile.validate({})
    small = case.replace({"grains": {"count": 10}, "run": {"t_end": 0.5}})
    assert (small.grains.count, small.run.t_end, case.grains.count) == (10, 0.5, 450)
    assert small.fluid is case.fluid or small.fluid == case.fluid
    with pytest.raises(casefile.CaseError, match=r"\[grains\] restitution = 2.0 is out of range"):
        case.replace({"grains": {"restitution": 2.0}})
    with pytest.raises(casefile.CaseError, match=r"Did you mean 'diameter'"):
        case.replace({"grains": {"diamter": 1e-3}})
    with pytest.raises(casefile.OptionError, match=r"^--t-end 1e-07: \[run\] t_end"):
        case.replace({"run": {"t_end": 1e-7}}, "--t-end")      # below dt: the cross-key check


def test_a_stored_case_rebuilds_equal_with_the_count_its_source_set():
    """case.json / a checkpoint hold the [grains] count a [source] set; from_dict takes it back
    (a case file giving count with a source is refused)."""
    case = casefile.load(ROOT / "cases" / "discharge.toml")
    again = casefile.Case.from_dict(json.loads(json.dumps(case.to_dict())))
    assert again == case and hash(again) == hash(case)
    with pytest.raises(casefile.CaseError, match="is given with a \\[source\\]"):
        casefile.validate(case.to_dict())


def test_a_case_pickles_for_worker_processes():
    import pickle
    case = casefile.validate({"grains": {"count": 12}})
    assert pickle.loads(pickle.dumps(case)) == case


def test_hybrid_keys_lists_a_section_with_units(capsys):
    assert main(["keys", "fluid"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("[fluid]\n") and "  viscosity = 0.00108 Pa s\n" in out
    assert "[grains]" not in out
    assert main(["keys", "fluids"]) == 2
    assert "Did you mean [fluid]?" in capsys.readouterr().err


def test_the_options_that_stand_for_a_case_key_take_its_declared_help():
    """--t-end and --seed: their --help is the declaration's (help and unit), in every
    command that has them."""
    from hybrid.cli import build_parser
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    expect = {"--t-end": ("run", "t_end"), "--seed": ("preparation", "seed")}
    seen = 0
    for sub in commands.values():
        for action in sub._actions:
            for flag in set(action.option_strings) & set(expect):
                section, key = expect[flag]
                fld = casefile.SCHEMA[section][key]
                assert action.help == casefile.option_help(section, key)
                assert action.help.startswith(fld.help) and f"[{section}] {key}" in action.help
                seen += 1
    assert seen >= 6                 # run, compare, study carry both; prepare, advise --seed
