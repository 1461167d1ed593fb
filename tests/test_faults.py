"""Faults a user meets: real signals to a running ``hybrid run``, SIGKILL, damaged or crafted
files, a full disk, results folders that must not be overwritten (issue 8, items 1-3).

Each case asserts the exit code, the message (the file named, no traceback) and that nothing
earlier was lost: a resumed run ends bit for bit like an uninterrupted one.
"""
import errno
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hybrid.core import results
from hybrid.core.layout import RunFolder
from hybrid.cli import EXIT_INTERRUPTED, EXIT_USER_ERROR, EXIT_WRITE_FAILED, main
from hybrid.core.runner import SceneRun
from scenes import LATTICE_40
from subprocesses import signalled

#: a 40-grain lattice bed falling 1 cm (T1 ~ 0.07 s); 0.6 s simulated (settle_hold keeps it
#: running to t_end) take ~1.5 s of wall time.  The tight hold tolerance makes the adaptive
#: clock of model 4 reject and redo intervals (7 in this run), so its redo marks are
#: exercised.  (It ran 2.5 s while the signals came after a random delay; fixed moments
#: need no such margin.)
CASE = LATTICE_40.format(base_width=0.04) + """
[run]
model = {model}
dt = 5.0e-5
t_end = 0.6
settle_hold = 5.0
output_interval = 4.0e-3
frame_interval = 2.0e-2
[disturbance]
hold_tolerance = 0.002
"""
#: generous limits (s): the machine may be loaded; nothing below sleeps a fixed time
TIMEOUT = 120.0
#: s of wall time between periodic checkpoints, the first as early: well inside the run
CHECKPOINT_INTERVAL = "0.05"


def hybrid(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "hybrid.cli", *map(str, args)],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, **kw)


def finished(proc) -> str:
    _, err = proc.communicate(timeout=TIMEOUT)
    return err


def same_results(a: Path, b: Path) -> None:
    """final_state.npz arrays and series.csv equal bit for bit."""
    assert (a / "series.csv").read_bytes() == (b / "series.csv").read_bytes()
    with np.load(a / "final_state.npz") as za, np.load(b / "final_state.npz") as zb:
        assert set(za.files) == set(zb.files)
        for k in za.files:
            assert np.array_equal(za[k], zb[k]), k


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    """{model: (case file, results of an uninterrupted run)} for models 4 and 1."""
    root = tmp_path_factory.mktemp("faults")
    out = {}
    procs = {}
    for model in (4, 1):
        path = root / f"m{model}.toml"
        path.write_text(CASE.format(model=model))
        procs[model] = (path, root / f"whole{model}", hybrid("run", path, "--quiet", "--out",
                                                             root / f"whole{model}"))
    for model, (path, whole, proc) in procs.items():
        err = finished(proc)
        assert proc.returncode == 0, err
        out[model] = (path, whole)
    return out


#: (model, signals, simulated time at which they are raised): the moments spread over the run
#: (0.6 s simulated), each one fixed
@pytest.mark.slow
@pytest.mark.parametrize("model,how,at", [
    (4, "SIGINT", 0.11), (4, "SIGTERM", 0.37), (4, "SIGINT,SIGINT", 0.23), (4, "SIGKILL", 0.2),
    (1, "SIGINT", 0.47),
])
def test_interrupted_run_resumes_bit_for_bit(cases, tmp_path, model, how, at):
    """A real signal at a fixed simulated time (tests/signal_child.py): SIGINT/SIGTERM stop
    at the next output boundary (exit 130, status interrupted, the series up to the stop, a
    second SIGINT only says it is stopping); SIGKILL after the first periodic checkpoint
    (mid-run: before t_end) loses what followed it, and the resumed run starts there.
    hybrid run --resume then ends exactly as the uninterrupted run."""
    path, whole = cases[model]
    out = tmp_path / "run"
    proc = signalled(how, at, "run", path, "--out", out, "--checkpoint-interval",
                     CHECKPOINT_INTERVAL)
    err = finished(proc)
    if how == "SIGKILL":
        assert proc.returncode == -signal.SIGKILL, err
        kept = SceneRun.resume(out)                  # the periodic checkpoint is whole ...
        assert 0 < kept.sim.step < kept.n_end        # ... and from inside the run, not its end
        kept_at = f"at t = {kept.sim.time:.4f} s"
    else:
        assert proc.returncode == EXIT_INTERRUPTED, err
        assert "Traceback" not in err and "stopping at the next output boundary" in err
        if how == "SIGINT,SIGINT":
            assert "already stopping" in err
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] == "interrupted" and "--resume" in summary["message"]
        part = np.loadtxt(out / "series.csv", delimiter=",", skiprows=1)
        full = np.loadtxt(whole / "series.csv", delimiter=",", skiprows=1)
        assert 1 < len(part) < len(full)
        assert np.array_equal(part, full[:len(part)])             # the row at the stop too
        assert np.isclose(part[-1, 0], summary["simulated_time"])
        # the next output boundary after the signal (intervals of 4 ms)
        assert at <= summary["simulated_time"] < at + 4.0e-3 + 1e-9
    resumed = hybrid("run", "--resume", out, "--quiet")
    err = finished(resumed)
    assert resumed.returncode == 0 and "Traceback" not in err, err
    if how == "SIGKILL":
        assert kept_at in err                        # it went on from there, not from t = 0
    same_results(whole, out)


def payload_pickle(marker: Path) -> bytes:
    """A pickle that, if loaded, creates ``marker``."""
    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))
    return pickle.dumps(Payload())


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A short finished results folder (in-process), with checkpoint, frames and bed."""
    root = tmp_path_factory.mktemp("finished")
    path = root / "case.toml"
    path.write_text(CASE.format(model=1).replace("t_end = 0.6", "t_end = 0.05"))
    assert main(["run", str(path), "--quiet", "--out", str(root / "run")]) == 0
    return path, root / "run"


def damage(kind: str, target: Path, tmp_path: Path) -> None:
    if kind == "truncated":
        data = target.read_bytes()
        target.write_bytes(data[:len(data) // 2])
    elif kind == "garbage":
        target.write_bytes(os.urandom(3000))
    elif kind == "foreign":
        np.savez(target, x=np.arange(3))            # an npz, not hybrid's
    elif kind == "empty":
        target.write_bytes(b"")
    elif kind == "pickle":
        target.write_bytes(payload_pickle(tmp_path / "payload-ran"))


@pytest.mark.parametrize("file,kind", [
    (RunFolder.CHECKPOINT, "truncated"), (RunFolder.CHECKPOINT, "garbage"),
    (RunFolder.CHECKPOINT, "foreign"), (RunFolder.CHECKPOINT, "empty"),
    (RunFolder.CHECKPOINT, "pickle"), (RunFolder.LEGACY_CHECKPOINT, "pickle"),
    ("frames/grains_000001.npz", "truncated"), ("frames/grains_000001.npz", "garbage"),
    ("frames/grains_000001.npz", "pickle"), ("frames/base.npz", "foreign"),
])
def test_damaged_or_crafted_files_are_refused(finished_run, tmp_path, capsys, file, kind):
    """--resume (checkpoint) and export/render (frames) exit 2 with one message naming the
    file and no traceback; a pickle is never loaded (its payload file does not appear)."""
    _, run = finished_run
    out = tmp_path / "run"
    shutil.copytree(run, out)
    if file == RunFolder.LEGACY_CHECKPOINT:
        (out / RunFolder.CHECKPOINT).unlink()
    damage(kind, out / file, tmp_path)
    commands = ([["run", "--resume", str(out), "--quiet"]] if "checkpoint" in file else
                [["export", str(out)], ["render", str(out), "--frames", "0,1"]])
    for argv in commands:
        assert main(argv) == EXIT_USER_ERROR, argv
        err = capsys.readouterr().err
        assert str(out / file) in err and "Traceback" not in err, err
        assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "payload-ran").exists()


@pytest.mark.parametrize("kind", ["truncated", "garbage", "pickle"])
def test_damaged_cached_bed_is_prepared_anew(finished_run, tmp_path, capsys, kind):
    """A damaged cached bed is named and regenerated; the run goes on (exit 0) and the
    cache holds a good bed again."""
    path, _ = finished_run
    bed = next((path.parent / "beds").glob("bed-*.npz"))
    good = np.load(bed)["pos"]
    damage(kind, bed, tmp_path)
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert str(bed) in err and "anew" in err and "Traceback" not in err
    assert np.array_equal(np.load(bed)["pos"], good)
    assert not (tmp_path / "payload-ran").exists()


def test_results_folder_is_never_overwritten_or_mixed(finished_run, tmp_path, capsys):
    """A second run into a results folder refuses (naming --overwrite); --overwrite removes
    only hybrid's files (an extra frame of the earlier run goes, the user's notes stay); a
    folder that is not a results folder, or a file, is never written."""
    path, run = finished_run
    out = tmp_path / "run"
    shutil.copytree(run, out)
    (out / "frames" / "grains_000099.npz").write_bytes(b"an earlier, longer run's frame")
    (out / "notes.txt").write_text("mine")
    assert main(["run", str(path), "--quiet", "--out", str(out)]) == EXIT_USER_ERROR
    err = capsys.readouterr().err
    assert "--overwrite" in err and str(out) in err and "Traceback" not in err
    assert (out / "frames" / "grains_000099.npz").exists()
    assert main(["run", str(path), "--quiet", "--out", str(out), "--overwrite"]) == 0
    assert not (out / "frames" / "grains_000099.npz").exists()
    assert (out / "notes.txt").read_text() == "mine" and (out / "summary.json").is_file()

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "summary.json").write_text("my own")
    for target in (mine, mine / "summary.json"):
        for extra in ([], ["--overwrite"]):
            assert main(["run", str(path), "--quiet", "--out", str(target), *extra]) == 2
            err = capsys.readouterr().err
            assert str(target) in err and "Traceback" not in err
    assert [p.name for p in mine.iterdir()] == ["summary.json"]
    assert (mine / "summary.json").read_text() == "my own"


def test_full_disk_keeps_the_last_checkpoint(finished_run, tmp_path, capsys, monkeypatch):
    """A write failing with ENOSPC after the first checkpoint: exit 4, a message naming the
    file and saying the last checkpoint is intact, no temporary file left, and that
    checkpoint resumes."""
    path, _ = finished_run
    real_sync = results._sync

    def full_disk(fh, target):
        if target.name == RunFolder.CHECKPOINT and target.exists():
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_sync(fh, target)

    monkeypatch.setattr(results, "_sync", full_disk)
    out = tmp_path / "out"
    code = main(["run", str(path), "--quiet", "--out", str(out), "--t-end", "1.0",
                 "--checkpoint-interval", "0.05"])
    err = capsys.readouterr().err
    assert code == EXIT_WRITE_FAILED, err
    assert str(out / RunFolder.CHECKPOINT) in err and "intact" in err and "Traceback" not in err
    assert not list(out.glob(".*.tmp"))
    monkeypatch.setattr(results, "_sync", real_sync)
    assert SceneRun.resume(out).sim.step > 0


def test_ctrl_c_during_bed_preparation(finished_run, tmp_path, capsys, monkeypatch):
    """Ctrl-C while the bed is prepared: exit 130 and a message, no traceback."""
    import hybrid.core.scene

    def interrupted(*_a, **_k):
        raise KeyboardInterrupt

    path, _ = finished_run
    monkeypatch.setattr(hybrid.core.scene, "make_bed", interrupted)
    monkeypatch.setattr(hybrid.core.scene, "bed_path", lambda case, d: tmp_path / "no-bed.npz")
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "o")]) == EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert "bed preparation" in err and "Traceback" not in err
