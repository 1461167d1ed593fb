"""The corpus of bad inputs and faults a user meets (issue 8, item 7), table-driven.

Every row asserts the exit code, a fragment of the message, that neither stdout nor stderr
holds a traceback (nor "error in None"), and that nothing earlier was lost: the files of a
finished results folder, of a user's own folder and of the case files are byte for byte the
same after the refused command, no results folder or bed appears where none was asked for.

Most rows fail in validation, so they run in this process through ``hybrid.cli.main`` (an
argparse refusal is its SystemExit(2)); the signals, the start-up of the program and the
entry point run as real subprocesses.  The rows of tests/test_faults.py (signals during a
run and resume bit for bit, damaged and crafted files, overwrite, ENOSPC on the checkpoint)
and tests/test_resume_options.py are not repeated here.
"""
import errno
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from hybrid import cli
from hybrid.core import results
from hybrid.core.layout import RunFolder
from test_faults import CASE
from subprocesses import signalled

#: the 40-grain lattice scene of the fault corpus, model 1, to 0.05 s (< 1 s once compiled)
GOOD = CASE.format(model=1).replace("t_end = 0.6", "t_end = 0.05")
#: generous limit for a subprocess on a loaded machine (s); nothing below sleeps a fixed time
TIMEOUT = 120.0


def with_(section: str, line: str, base: str = GOOD) -> str:
    """GOOD with ``line`` added to (or replacing its key in) [section]."""
    key = line.split("=")[0].strip()
    out, current = [], None
    for row in base.splitlines():
        if row.startswith("["):
            current = row.strip("[]")
        elif current == section and row.split("=")[0].strip() == key:
            continue
        out.append(row)
        if row == f"[{section}]":
            out.append(line)
    if f"[{section}]" not in base:
        out += [f"[{section}]", line]
    return "\n".join(out) + "\n"


def digest(root: Path) -> dict:
    """{relative path: sha256} of every file under root (the folders listed too)."""
    return {str(p.relative_to(root)): (hashlib.sha256(p.read_bytes()).hexdigest()
                                       if p.is_file() else "dir")
            for p in sorted(root.rglob("*"))}


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A folder as a user has it: a good case file, a finished run of it (results folder),
    the user's own folder with a summary.json, a plain file."""
    root = tmp_path_factory.mktemp("corpus")
    (root / "case.toml").write_text(GOOD)
    code = cli.main(["run", str(root / "case.toml"), "--quiet", "--out", str(root / "run")])
    assert code == cli.EXIT_OK
    (root / "mine").mkdir()
    (root / "mine" / "summary.json").write_text("my own notes")
    (root / "afile").write_text("a file")
    (root / "dir.png").mkdir()
    return root


@dataclass(frozen=True)
class Row:
    """``argv`` (with {root}: the world, {bad}: a case file written from ``case``), the exit
    ``code`` and a ``fragment`` of stderr; ``env``: environment variables set for the row."""
    argv: str
    code: int
    fragment: str
    case: str | bytes | None = None
    env: tuple = ()


def case_row(text: str | bytes, fragment: str, *extra: str, env=()) -> Row:
    """A case file refused by ``hybrid run`` (exit 2) before anything is prepared."""
    return Row(" ".join(["run {bad} --quiet --out {root}/new", *extra]), 2, fragment, text, env)


E2, E4 = cli.EXIT_USER_ERROR, cli.EXIT_WRITE_FAILED
ROWS = {
    # -- case files: keys, types, ranges, NaN/inf, TOML, encoding, consistency, size ------------
    "unknown key": case_row(with_("grains", "colour = 1"), "unknown key 'colour' in [grains]"),
    "unknown section": case_row("[grain]\ncount = 3\n", "Did you mean [grains]"),
    "section not a table": case_row("grains = 3\n", "'grains' must be a table"),
    "count a string": case_row(with_("grains", 'count = "many"'), "[grains] count = 'many'"),
    "count a float": case_row(with_("grains", "count = 4.5"), "whole number"),
    "diameter a bool": case_row(with_("grains", "diameter = true"), "[grains] diameter = True"),
    "count zero": case_row(with_("grains", "count = 0"), "[grains] count = 0 is out of range"),
    "diameter negative": case_row(with_("grains", "diameter = -1e-3"), "a positive number"),
    "diameter nan": case_row(with_("grains", "diameter = nan"), "[grains] diameter = nan must be a finite"),
    "viscosity inf": case_row(with_("fluid", "viscosity = inf"), "[fluid] viscosity = inf must be a finite"),
    "t_end -inf": case_row(with_("run", "t_end = -inf"), "[run] t_end = -inf must be a finite"),
    "poisson 0.5": case_row(with_("grains", "poisson_ratio = 0.5"), "in [0, 0.5)"),
    "restitution 2": case_row(with_("grains", "restitution = 2.0"), "in (0.05, 1]"),
    "model 0 in file": case_row(with_("run", "model = 0"), "[run] model = 0"),
    "drag misspelt": case_row(with_("force_model", 'drag = "stokess"'), "[force_model] drag = 'stokess'"),
    "kernel unknown": case_row(with_("disturbance", 'kernel = "stokes"'), "[disturbance] kernel = 'stokes'"),
    "toml syntax": case_row("[grains\ncount = 3\n", "is not valid TOML"),
    "toml duplicate key": case_row("[grains]\ncount = 3\ncount = 4\n", "is not valid TOML"),
    "binary file": case_row(random.Random(8).randbytes(2000), "is not UTF-8 text"),
    "latin-1 file": case_row(GOOD.replace("[grains]", "[grains] # café").encode("latin-1"),
                             "is not UTF-8 text"),
    "nul bytes": case_row(b"\x00\x01\x02", "is not valid TOML"),
    "unstable dt": case_row(with_("run", "dt = 1e-3"), "Hertz contacts would be unstable"),
    "dt 1e-300": case_row(with_("run", "dt = 1e-300"), "steps per output interval"),
    "t_end under dt": case_row(with_("run", "t_end = 1e-5"), "shorter than one time step"),
    "output under dt": case_row(with_("run", "output_interval = 1e-6"), "[run] output_interval"),
    "fluid denser": case_row(with_("fluid", "density = 3000.0"), "the grains would not sink"),
    "container too narrow": case_row(with_("preparation", "container_width = 0.001",
                                           with_("preparation", 'method = "pour"')),
                                     "narrower than two grains"),
    "pour cannot fit": case_row(with_("grains", "count = 100000", with_("preparation", 'method = "pour"')),
                                "a random pour jams"),
    "fixed clock, hold tolerance": case_row(with_("disturbance", 'clock = "fixed"'), "remove hold_tolerance"),
    "1e9 grains": case_row(with_("grains", "count = 1000000000"), "most of it is the grains' arrays"),
    "1e20 grains": case_row(with_("grains", "count = 100000000000000000000"), "TiB of memory"),
    "memory limit": case_row(GOOD, "HYBRID_MEMORY_LIMIT=200M", env=(("HYBRID_MEMORY_LIMIT", "200M"),)),
    "memory limit, disturbance": case_row(with_("run", "model = 4", with_("grains", "count = 200000")),
                                          "most of it is the disturbance",
                                env=(("HYBRID_MEMORY_LIMIT", "1G"),)),
    "memory limit malformed": case_row(GOOD, "HYBRID_MEMORY_LIMIT='lots'",
                                       env=(("HYBRID_MEMORY_LIMIT", "lots"),)),
    "case is a folder": Row("run {root}/mine --quiet", E2, "is a folder"),
    "case missing": Row("run {root}/nope.toml --quiet", E2, "'{root}/nope.toml' does not exist"),
    # -- hybrid run: every option ---------------------------------------------------------------
    "out empty": Row("run {root}/case.toml --out=", E2, "argument --out: the path is empty"),
    "out a file": Row("run {root}/case.toml --out {root}/afile", E2, "{root}/afile is a file"),
    "out under a file": Row("run {root}/case.toml --out {root}/afile/sub", E2, "cannot be created"),
    "out the user's folder": Row("run {root}/case.toml --out {root}/mine --overwrite", E2,
                                 "is not a hybrid results folder"),
    "out a results folder": Row("run {root}/case.toml --out {root}/run", E2, "add --overwrite"),
    "t-end under dt": Row("run {root}/case.toml --t-end 1e-9", E2, "--t-end 1e-09: [run] t_end"),
    "t-end negative": Row("run {root}/case.toml --t-end -1", E2, "--t-end -1.0 is out of range"),
    "t-end nan": Row("run {root}/case.toml --t-end nan", E2, "--t-end nan must be a finite number"),
    "t-end inf": Row("run {root}/case.toml --t-end inf", E2, "--t-end inf must be a finite number"),
    "t-end text": Row("run {root}/case.toml --t-end soon", E2, "argument --t-end: invalid float"),
    "seed negative": Row("run {root}/case.toml --seed -1", E2, "--seed -1 is out of range"),
    "seed float": Row("run {root}/case.toml --seed 1.5", E2, "argument --seed: invalid int"),
    "model 7": Row("run {root}/case.toml --model 7", E2, "--model 7 is out of range"),
    "model text": Row("run {root}/case.toml --model four", E2, "neither a model number"),
    "tolerance without auto": Row("run {root}/case.toml --tolerance 5%", E2, "--tolerance applies only"),
    "tolerance zero": Row("run {root}/case.toml --model auto --tolerance 0", E2, "argument --tolerance"),
    "checkpoint interval 0": Row("run {root}/case.toml --checkpoint-interval 0", E2,
                                 "'0' is not a positive number of seconds"),
    "checkpoint interval inf": Row("run {root}/case.toml --checkpoint-interval inf", E2,
                                   "'inf' is not a positive number of seconds"),
    "fluid unknown": Row("run {root}/case.toml --fluid water", E2, "argument --fluid: invalid choice"),
    "no case": Row("run --quiet", E2, "hybrid run needs a case file"),
    "unknown option": Row("run {root}/case.toml --frobnicate", E2, "unrecognized arguments"),
    # -- --resume -------------------------------------------------------------------------------
    "resume no folder": Row("run --resume {root}/nowhere", E2, "no checkpoint in {root}/nowhere"),
    "resume empty": Row("run --resume=", E2, "argument --resume: the path is empty"),
    "resume user's folder": Row("run --resume {root}/mine", E2, "no checkpoint in {root}/mine"),
    "resume with tolerance": Row("run --resume {root}/run --tolerance 5%", E2, "--tolerance cannot"),
    "resume t-end nan": Row("run --resume {root}/run --t-end nan", E2, "--t-end nan must be a finite"),
    "resume t-end under dt": Row("run --resume {root}/run --t-end 1e-9", E2, "shorter than one time step"),
    "resume t-end before": Row("run --resume {root}/run --t-end 0.01", E2, "before the resumed run's time"),
    # -- the other commands ---------------------------------------------------------------------
    "compare no reference": Row("compare {root}/case.toml", E2, "needs --reference"),
    "compare snapshot 0": Row("compare {root}/case.toml --reference --snapshot-interval 0", E2,
                              "--snapshot-interval"),
    "compare snapshot nan": Row("compare {root}/case.toml --reference --snapshot-interval nan", E2,
                                "'nan' is not a positive number of seconds"),
    "compare models gap": Row("compare {root}/case.toml --reference --models 1,,4", E2, "--models '1,,4'"),
    "compare out empty": Row("compare {root}/case.toml --reference --out=", E2, "the path is empty"),
    "compare t-end nan": Row("compare {root}/case.toml --reference --t-end nan", E2, "--t-end nan"),
    "study model 7": Row("study {root}/case.toml --models 1,7", E2, "model 7 is not in 1-6"),
    "study t-end negative": Row("study {root}/case.toml --t-end -1", E2, "--t-end -1.0"),
    "study seed negative": Row("study {root}/case.toml --seed -3", E2, "--seed -3"),
    "study out empty": Row("study {root}/case.toml --out=", E2, "the path is empty"),
    "pareto seeds 0": Row("pareto {root}/case.toml --seeds 0", E2, "--seeds 0: the chart needs"),
    "pareto workers 0": Row("pareto {root}/case.toml --workers 0", E2, "--workers 0: at least one"),
    "pareto seeds text": Row("pareto {root}/case.toml --seeds five", E2, "argument --seeds: invalid int"),
    "pareto out empty": Row("pareto {root}/case.toml --out=", E2, "the path is empty"),
    "stability missing case": Row("stability {root}/nope.toml", E2, "does not exist"),
    "stability out empty": Row("stability {root}/case.toml --out=", E2, "the path is empty"),
    "prepare seed negative": Row("prepare {root}/case.toml --seed -1", E2, "--seed -1"),
    "prepare binary case": Row("prepare {bad}", E2, "is not UTF-8 text", b"\xff\xfe\x00["),
    "advise tolerance 150%": Row("advise {root}/case.toml --tolerance 150%", E2, "argument --tolerance"),
    "advise seed text": Row("advise {root}/case.toml --seed one", E2, "argument --seed: invalid int"),
    "advise out empty": Row("advise {root}/case.toml --out=", E2, "the path is empty"),
    "export missing": Row("export {root}/nowhere", E2, "{root}/nowhere does not exist"),
    "export user's folder": Row("export {root}/mine", E2, "{root}/mine"),
    "render frames gap": Row("render {root}/run --frames 0,,1", E2, "--frames '0,,1'"),
    "render frame 99": Row("render {root}/run --frames 99", E2, "frame 99 does not exist"),
    "render field": Row("render {root}/run --field temperature", E2, "argument --field: invalid choice"),
    "render out jpg": Row("render {root}/run --out {root}/x.jpg", E2, "must name a .png file"),
    "render out folder": Row("render {root}/run --out {root}/dir.png", E2, "is a folder"),
    "render out under a file": Row("render {root}/run --out {root}/afile/x.png", E4,
                                   "could not write or read {root}/afile"),
    "models extra": Row("models 4", E2, "unrecognized arguments"),
    "no command": Row("", E2, "required: command"),
    "unknown command": Row("simulate {root}/case.toml", E2, "invalid choice: 'simulate'"),
}


def call(argv: list[str]) -> int:
    """hybrid.cli.main's exit code; an argparse refusal (SystemExit) counted as its code."""
    try:
        return cli.main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("name", list(ROWS))
def test_bad_input_is_refused_and_nothing_is_lost(world, tmp_path, monkeypatch, capsys, name):
    row = ROWS[name]
    monkeypatch.chdir(tmp_path)                  # default results/ and beds/ would land here
    for key, value in row.env:
        monkeypatch.setenv(key, value)
    bad = tmp_path / "bad.toml"
    if row.case is not None:
        bad.write_bytes(row.case if isinstance(row.case, bytes) else row.case.encode())
    before = digest(world)
    argv = [a.format(root=world, bad=bad) for a in row.argv.split()]
    code = call(argv)
    out = capsys.readouterr()
    text = out.out + out.err
    assert code == row.code, text
    assert row.fragment.format(root=world) in out.err, out.err
    assert "Traceback" not in text and "error in None" not in text, text
    assert digest(world) == before                              # nothing earlier was lost
    assert sorted(p.name for p in tmp_path.iterdir()) == (["bad.toml"] if row.case else [])
    if "matplotlib.pyplot" in sys.modules:                      # no figure left open either
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


def test_the_corpus_holds_sixty_rows():
    assert len(ROWS) >= 60


# -- a damaged checkpoint of another kind or a later version ----------------------------------
@pytest.mark.parametrize("change, fragment", [
    ({"version": 99}, "format version 99"), ({"format": "hybrid-frame"}, "'hybrid-frame' file"),
])
def test_checkpoint_of_later_version_or_other_kind(world, tmp_path, capsys, change, fragment):
    """--resume refuses (exit 2) a checkpoint whose meta says a later format or another kind,
    naming the file; the checkpoint is left as it was."""
    import shutil
    out = tmp_path / "run"
    shutil.copytree(world / "run", out)
    path = out / RunFolder.CHECKPOINT
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("meta"))) | change
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    data = path.read_bytes()
    assert call(["run", "--resume", str(out), "--quiet"]) == E2
    err = capsys.readouterr().err
    assert str(path) in err and fragment in err and "Traceback" not in err, err
    assert path.read_bytes() == data


# -- disk full at the end of a run (an injected ENOSPC) ----------------------------------------
@pytest.mark.parametrize("target, fragment", [
    ("summary.json", "could not write"), ("fig5.png", "figures not written"),
])
def test_disk_full_when_the_outputs_are_written(world, tmp_path, capsys, monkeypatch, target,
                                                fragment):
    """ENOSPC writing summary.json (through the results module) or a figure (matplotlib):
    exit 4, a message naming what was not written and how to continue, no traceback, and no
    temporary file left."""
    out = tmp_path / "out"
    if target == "summary.json":
        real_sync = results._sync

        def full(fh, path):
            if path.name == target:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            real_sync(fh, path)
        monkeypatch.setattr(results, "_sync", full)
    else:
        import hybrid.post.figures

        def full(*_a, **_k):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(out / target))
        monkeypatch.setattr(hybrid.post.figures, "fig5", full)
    code = call(["run", str(world / "case.toml"), "--quiet", "--out", str(out)])
    text = "".join(capsys.readouterr())
    assert code == E4, text
    assert fragment in text and "--resume" in text and "Traceback" not in text, text
    assert not list(out.rglob(".*.tmp"))
    if target == "summary.json":
        assert str(out / target) in text and not (out / target).exists()


def test_a_bug_is_one_line_and_a_traceback_file(tmp_path, capsys, monkeypatch):
    """An exception no error path expects (a bug, planted in what ``hybrid models`` calls):
    exit 3, one line naming it and the file that holds its traceback, none on stderr."""
    import tempfile

    def broken(*_a, **_k):
        raise RuntimeError("planted")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(cli, "force_model", broken)
    assert call(["models"]) == cli.EXIT_RUN_FAILED
    err = capsys.readouterr().err
    assert "RuntimeError: planted" in err and "a bug in hybrid" in err and "Traceback" not in err
    saved = list(tmp_path.glob("hybrid-crash-*.txt"))
    assert len(saved) == 1 and "Traceback" in saved[0].read_text() and str(saved[0]) in err


# -- real processes: the entry point, signals at fixed moments ------------------------------------
def hybrid(*args, cwd=None):
    return subprocess.Popen([sys.executable, "-m", "hybrid.cli", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def library_mapped(proc, library: str) -> None:
    """Wait until the process has mapped ``library`` (a shared object of numpy, numba or
    scipy: hybrid.cli is importing its libraries, and goes on importing after it)."""
    maps = Path(f"/proc/{proc.pid}/maps")
    deadline = time.monotonic() + TIMEOUT
    while library not in maps.read_text():
        assert proc.poll() is None, f"hybrid ended before it mapped {library}"
        assert time.monotonic() < deadline, f"hybrid never mapped {library}"
        time.sleep(0.005)


def test_entry_point_refuses_a_binary_case_file(tmp_path):
    """The installed ``hybrid`` program: exit 2, the file named, no traceback."""
    bad = tmp_path / "bad.toml"
    bad.write_bytes(bytes(range(128, 256)))
    exe = Path(sys.executable).with_name("hybrid")
    proc = subprocess.run([str(exe) if exe.exists() else "hybrid", "run", str(bad)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == E2
    assert f"{bad}' is not UTF-8 text" in proc.stderr and "Traceback" not in proc.stdout + proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc/PID/maps")
@pytest.mark.parametrize("sig, library", [
    (signal.SIGINT, "_multiarray_umath"),              # numpy's core, the first to load
    (signal.SIGTERM, "_helperlib"),                    # numba's
    (signal.SIGINT, "_ufuncs"),                        # scipy.special's
])
def test_signal_while_the_program_starts(world, tmp_path, sig, library):
    """SIGINT or SIGTERM as soon as one of numpy, numba and scipy is mapped, while the others
    load: exit 130, one line, no traceback (it used to be an import traceback, or for SIGTERM
    an ImportError from numpy), and no results folder."""
    proc = hybrid("run", world / "case.toml", "--quiet", "--out", tmp_path / "out", cwd=tmp_path)
    library_mapped(proc, library)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert "Traceback" not in out + err and signal.Signals(sig).name in err + out, err
    assert not (tmp_path / "out").exists()


#: a pour of 600 grains at dt = 5 us: ~4 s of preparation after "pour: settling" (idle
#: machine); the signal comes at 0.01 s of the pour's simulated time and ends it at once
POUR = with_("run", "dt = 5.0e-6", with_("preparation", "container_width = 0.016", with_(
    "grains", "count = 600", with_("preparation", 'method = "pour"'))))


@pytest.mark.parametrize("command, sig, fragment", [
    ("run", "SIGINT", "interrupted during the bed preparation"),
    ("run", "SIGTERM", "interrupted during the bed preparation"),
    ("prepare", "SIGINT", "interrupted: hybrid prepare stopped"),
])
def test_signal_during_the_bed_preparation(tmp_path, command, sig, fragment):
    """A real signal raised by the process itself at 0.01 s of the pour (tests/signal_child.py):
    exit 130, a message, no traceback; no bed is cached and no results folder is made (the
    folder is claimed once the bed is there)."""
    path = tmp_path / "pour.toml"
    path.write_text(POUR)
    extra = ["--quiet", "--out", tmp_path / "out"] if command == "run" else []
    proc = signalled(sig, 0.01, command, path, *extra, cwd=tmp_path, stdout=subprocess.PIPE)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert fragment in err and "Traceback" not in out + err, err
    assert not (tmp_path / "out").exists()
    assert not list(tmp_path.glob("beds/*.npz"))
