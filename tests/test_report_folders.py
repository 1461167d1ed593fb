"""`hybrid study` and `hybrid compare` write only results folders, as `hybrid run` does
(docs/formats.md, "The results folder"; issue 8, item 3).

Observable behaviour of the real commands: the exit code, the message, the files on disk.
A report folder is marked (hybrid-results.json), and so is each of a study's model<N>/ runs;
a second command into it refuses, naming --overwrite, and leaves it as it was; --overwrite
replaces hybrid's files only -- a model<N>/ of an earlier, larger study goes, so the folder
never mixes two studies, and a user's notes stay; a folder of the user's own, or a file, is
never written, with or without --overwrite.
"""
import json

import pytest

from hybrid.core.layout import Folder
from hybrid.cli import EXIT_USER_ERROR, main

from scenes import TINY_REFERENCE

CASE = TINY_REFERENCE
COMMANDS = {"study": ["study", "--models", "{models}"],
            "compare": ["compare", "--reference", "--models", "{models}",
                        "--snapshot-interval", "0.01"]}


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    path = tmp_path_factory.mktemp("report-folders") / "case.toml"
    path.write_text(CASE)
    return path


def command(kind, case, out, models="1,5", *extra):
    argv = [a.format(models=models) for a in COMMANDS[kind]]
    return main([argv[0], str(case), *argv[1:], "--quiet", "--out", str(out), *extra])


@pytest.mark.parametrize("kind", ["study", "compare"])
def test_report_folder_is_marked_refused_again_and_overwritten_cleanly(kind, case, tmp_path, capsys):
    out = tmp_path / kind
    assert command(kind, case, out) == 0
    assert Folder(out).is_marked()
    first = (out / "report.json").read_bytes()
    if kind == "study":
        assert Folder(out / "model1").is_marked() and Folder(out / "model5").is_marked()
    capsys.readouterr()

    assert command(kind, case, out) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert "--overwrite" in err and str(out) in err and "Traceback" not in err
    assert "--resume" not in err                       # a report is not resumed
    assert (out / "report.json").read_bytes() == first

    (out / "notes.txt").write_text("mine")
    assert command(kind, case, out, "1", "--overwrite") == 0
    report = json.loads((out / "report.json").read_text())
    assert report["models"] == [1]
    assert (out / "notes.txt").read_text() == "mine"
    if kind == "study":
        assert not (out / "model5").exists()             # the earlier study's run is gone
        assert Folder(out / "model1").is_marked()
        assert set(report["runs"]) == {"1"}
    else:
        assert set(report["outcomes"]) == {"reference", "model 1"}
    assert (out / "report.md").is_file()
    assert not list(out.rglob(".*.tmp"))


@pytest.mark.parametrize("kind", ["study", "compare"])
def test_a_folder_of_the_users_own_is_never_written(kind, case, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "report.md").write_text("my own report")
    for target in (mine, mine / "report.md"):
        for extra in ([], ["--overwrite"]):
            assert command(kind, case, target, "1", *extra) == EXIT_USER_ERROR
            err = capsys.readouterr().err
            assert str(target) in err and "Traceback" not in err
    assert [p.name for p in mine.iterdir()] == ["report.md"]
    assert (mine / "report.md").read_text() == "my own report"
