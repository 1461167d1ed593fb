"""The results layout and its rules (hybrid.core.layout, docs/formats.md "The results folder").

* docs/formats.md's tables are the layout's (generated from it), and no module of hybrid/ or
  benchmarks/ but hybrid/core/layout.py spells a results file name in its code;
* writes are atomic: a write that fails, by the disk or by the writer itself, leaves the
  previous file whole and no temporary file behind;
* a folder that holds results is refused without --overwrite, with a message naming the flag
  (and --resume for a run), touching nothing; --overwrite removes hybrid's files only; a run
  that stopped before its first checkpoint leaves the folder free;
* --resume finds the checkpoint, and says what to run where there is none;
* the marker carries the format version; a folder of a later version is refused, even with
  --overwrite, with a message naming both versions and the fix.
"""
import ast
import json
import re
from pathlib import Path

import pytest

from hybrid.core import layout, results
from hybrid.cli import EXIT_USER_ERROR, main
from hybrid.core.layout import MARKER, Folder, RunFolder, StudyFolder
from hybrid.core.results import FORMAT_VERSION, DataFileError, ResultsWriteError

from scenes import TINY_POUR

ROOT = Path(__file__).resolve().parent.parent
CASE = TINY_POUR + "[run]\nmodel = 1\nt_end = 0.01\n"


# -- one home for the names ----------------------------------------------------------------
def test_the_docs_tables_are_the_layouts():
    text = (ROOT / "docs" / "formats.md").read_text()
    assert layout.markdown() in text, "run: python -m hybrid.core.layout docs/formats.md"


def _layout_names() -> set[str]:
    """Every literal file name of the layout (no globs), as its last path part."""
    names = {n.rsplit("/", 1)[-1] for kind in Folder.KINDS for e in kind.ENTRIES
             for n in e.names if "<" not in n and not n.endswith("/")}
    assert {"summary.json", "series.csv", "checkpoint.npz", MARKER, "task.json",
            "report.md", "sweep.json", "advice.json"} <= names          # the scan sees them
    return names


def _code_strings(path: Path):
    """(line, text) of the string constants of a module's code, docstrings left out."""
    tree = ast.parse(path.read_text())
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            yield node.lineno, node.value


def test_no_module_but_the_layout_spells_a_results_file_name():
    names = _layout_names()
    word = re.compile(r"(?<![\w.-])(" + "|".join(map(re.escape, sorted(names))) + r")(?![\w.])")
    suffix = re.compile(r"^\.(npz|vtu|vtr|vtp|pvd|h5)$")      # of f"grains_{k:06d}.vtu"
    found = []
    for path in sorted((ROOT / "hybrid").rglob("*.py")) + sorted((ROOT / "benchmarks").rglob("*.py")):
        if path.relative_to(ROOT) == Path(*layout.__name__.split(".")).with_suffix(".py"):
            continue                        # the layout itself (installed or not: by its name)
        for line, text in _code_strings(path):
            if word.search(text) or suffix.search(text):
                found.append(f"{path.relative_to(ROOT)}:{line}: {text!r}")
    assert not found, "ask a hybrid.core.layout folder for the path instead:\n" + "\n".join(found)


# -- atomic writes -------------------------------------------------------------------------
def test_a_failed_write_leaves_the_previous_file_whole_and_no_temporary_file(tmp_path):
    target = tmp_path / "summary.json"
    results.write_text(target, "previous")

    def half_then_bug(fh):
        fh.write(b"half of the new")
        raise ValueError("the writer's own error")

    def half_then_full_disk(fh):
        fh.write(b"half of the new")
        raise OSError(28, "No space left on device")

    with pytest.raises(ValueError, match="the writer's own error"):
        results.write_atomic(target, half_then_bug)
    with pytest.raises(ResultsWriteError, match="No space left on device"):
        results.write_atomic(target, half_then_full_disk)
    with pytest.raises(ValueError):
        results.write_atomic_path(target, lambda tmp: (tmp.write_text("half"),
                                                       int("not a number")))
    assert target.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


# -- overwrite -----------------------------------------------------------------------------
def _finished_run(path: Path, status="settled") -> RunFolder:
    folder = RunFolder(path).open()
    results.write_text(folder.summary, json.dumps({"status": status}))
    results.write_text(folder.series, "time\n0\n")
    folder.frames.mkdir()
    results.write_text(folder.grains_frame(0), "frame")
    return folder


def test_a_folder_with_results_is_refused_without_overwrite_naming_the_flag(tmp_path):
    folder = _finished_run(tmp_path / "run")
    before = sorted(p.relative_to(folder.path) for p in folder.path.rglob("*"))
    with pytest.raises(DataFileError, match="add --overwrite") as refused:
        folder.check_claim(overwrite=False, resumable=True)
    assert str(folder.path) in str(refused.value) and "--resume" in str(refused.value)
    with pytest.raises(DataFileError, match="add --overwrite") as refused:
        StudyFolder(folder.path).claim(overwrite=False)
    assert "--resume" not in str(refused.value)              # a report is not resumed
    assert sorted(p.relative_to(folder.path) for p in folder.path.rglob("*")) == before

    (folder.path / "notes.txt").write_text("mine")
    folder.claim(overwrite=True)
    assert sorted(p.name for p in folder.path.iterdir()) == [MARKER, "notes.txt"]


def test_the_cli_refuses_a_second_run_into_a_results_folder(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(CASE)
    folder = _finished_run(tmp_path / "run")
    assert main(["run", str(case), "--quiet", "--out", str(folder.path)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert "--overwrite" in err and f"--resume {folder.path}" in err and "Traceback" not in err
    assert json.loads(folder.summary.read_text()) == {"status": "settled"}


def test_a_run_stopped_before_its_first_checkpoint_leaves_the_folder_free(tmp_path):
    started = RunFolder(tmp_path / "started").open()                  # Ctrl-C at the start
    assert not started.holds_results()
    started.check_claim(overwrite=False)
    interrupted = _finished_run(tmp_path / "interrupted", status="interrupted")
    assert not interrupted.holds_results()
    for status in ("failed", "settled"):                               # kept: refused
        kept = _finished_run(tmp_path / status, status=status)
        assert kept.holds_results()
        with pytest.raises(DataFileError, match="--overwrite"):
            kept.check_claim(overwrite=False)


# -- resume --------------------------------------------------------------------------------
def test_resume_finds_the_checkpoint_or_says_what_to_run(tmp_path):
    folder = _finished_run(tmp_path / "run")
    with pytest.raises(DataFileError, match="no checkpoint"):
        folder.check_resume()
    results.save_npz(folder.checkpoint, results.CHECKPOINT_FORMAT, {"x": [1.0]})
    assert folder.check_resume() == tmp_path / "run" / "checkpoint.npz"

    started = RunFolder(tmp_path / "started").open()
    with pytest.raises(DataFileError, match=rf"hybrid run CASE --out {re.escape(str(started))}"):
        started.check_resume()
    folder.checkpoint.unlink()
    folder.legacy_checkpoint.write_bytes(b"\x80\x04pickle")
    with pytest.raises(DataFileError, match="pickle format of earlier versions"):
        folder.check_resume()


# -- format versions -----------------------------------------------------------------------
def _set_version(folder: Folder, version) -> None:
    head = json.loads(folder.marker.read_text())
    folder.marker.write_text(json.dumps(head | {"version": version}))


def test_the_marker_carries_the_format_version(tmp_path):
    folder = RunFolder(tmp_path / "run").open()
    head = json.loads(folder.marker.read_text())
    assert head["format"] == "hybrid-results" and head["version"] == FORMAT_VERSION
    assert head["hybrid"] == results.code_version()
    assert folder.format_version() == FORMAT_VERSION


def test_a_later_format_version_is_refused_even_with_overwrite(tmp_path, capsys):
    folder = _finished_run(tmp_path / "run")
    results.save_npz(folder.checkpoint, results.CHECKPOINT_FORMAT, {"x": [1.0]})
    _set_version(folder, FORMAT_VERSION + 1)
    later = rf"format version {FORMAT_VERSION + 1}.*reads up to version {FORMAT_VERSION}"
    for overwrite in (False, True):
        with pytest.raises(DataFileError, match=later):
            folder.claim(overwrite=overwrite)
    with pytest.raises(DataFileError, match="upgrade hybrid"):
        folder.check_resume()
    assert main(["run", "--resume", str(folder.path)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert f"format version {FORMAT_VERSION + 1}" in err and "Traceback" not in err
    assert folder.summary.is_file() and folder.checkpoint.is_file()     # nothing removed


def test_an_older_or_foreign_marker(tmp_path):
    folder = _finished_run(tmp_path / "run")
    _set_version(folder, 0)
    with pytest.raises(DataFileError, match="older format.*add --overwrite"):
        folder.check_claim(overwrite=False)
    folder.claim(overwrite=True)                                       # its files are known
    assert folder.format_version() == FORMAT_VERSION and not folder.summary.exists()

    folder.marker.write_text(json.dumps({"format": "someone-else"}))
    for overwrite in (False, True):
        with pytest.raises(DataFileError, match="not the marker of a hybrid results folder"):
            folder.check_claim(overwrite=overwrite)
