"""The run loop and its observers (hybrid.core.run_loop, hybrid.core.observers): the status line's
estimate of the time left on a run that ends by settling, measured against the run's real end
on a clock the test drives; a new run stopped by Ctrl-C before its first checkpoint gives its
folder back (and, through the library, says that nothing can be resumed); every observer of the declared order is registered by that name."""
import itertools
import logging
import re

import pytest

from hybrid.core.layout import RunFolder
from hybrid.core import case as casefile
from hybrid.core import observers, results
from hybrid.cli import EXIT_INTERRUPTED, main
from hybrid.core.observers.progress import PROGRESS, RATE_MIN, RATE_SKIP, Progress, time_left
from hybrid.core.run_loop import OBSERVERS, RunLoop
from hybrid.core.runner import SceneRun, continue_run
from hybrid.core.scene import make_bed

from scenes import SOFT_LATTICE

CASE = SOFT_LATTICE.format(count=8, dimension=2) + """[run]
model = 1
dt = 5.0e-5
t_end = {t_end}
output_interval = 0.01
frame_interval = 0.01
settle_hold = 0.05
"""
#: simulated time (s) per output interval of CASE, and wall time (s) of each on the test's
#: clock: the rate an honest estimate divides by
INTERVAL, TICK = 0.01, 1.0
#: wall time (s) of the first interval on the test's clock: the kernels' compilation, which
#: is no measure of the rate (it made "at most 22893 s left" at the start of a real run)
FIRST = 1000.0
#: the status line prints whole seconds (%.0f), so a number read back is within this of its value
ROUNDING = 0.5
NUMBER = re.compile(r"(<?-?\d+(?:\.\d+)?) s\b")


def seconds(text: str) -> float:
    """A wall time as the status line writes it ("<1 s" counts as 0)."""
    return 0.0 if text == "<1" else float(text)


@pytest.mark.parametrize("remaining, rate, may_settle, hold_left", list(itertools.product(
    (-1e-3, -1e-9, 0.0, 1e-4, 0.5), (None, 0.0, 1e-5, 0.01), (False, True), (None, 0.0, 0.03))))
def test_time_left_is_never_negative(remaining, rate, may_settle, hold_left):
    """Whatever the state at the line (past t_end by round-off, no rate yet, the hold done),
    every wall time the estimate names is a non-negative number; "-0 s" was the last line."""
    text = time_left(remaining, rate, may_settle, hold_left)
    assert "-" not in text, text
    for value in NUMBER.findall(text):
        assert seconds(value) >= 0.0, text


def test_estimate_of_a_settling_run_is_honest(tmp_path, caplog):
    """A run that ends by settling, on a clock that gives the first interval FIRST s and every
    later one TICK s.  Every "at most N s" is the time to t_end at that rate (not inflated by
    the first interval) and is never less than the real time left; once the settling criterion
    holds to the end, "N s left if it stays settled" is the real time left within one interval;
    the last update line says that (not "at most ..."), and the final line names the end."""
    path = tmp_path / "tiny.toml"
    path.write_text(CASE.format(t_end=0.5))
    case = casefile.load(path)
    run = SceneRun(case, make_bed(case))
    ticks = itertools.chain([0.0, FIRST], (FIRST + TICK * k for k in itertools.count(1)))
    clock_now = []

    def clock():
        clock_now.append(next(ticks))
        return clock_now[-1]

    made = observers.build(run, show_progress=True)
    progress = next(obs for obs in made if isinstance(obs, Progress))
    progress.clock, progress.line_every = clock, 0.0
    lines = []                          # (message, wall time of the line, simulated time)

    class Taker(logging.Handler):
        def emit(self, record):
            lines.append((record.getMessage(), clock_now[-1], run.sim.time,
                          record.status_line))

    taker = Taker()
    PROGRESS.addHandler(taker)
    level = PROGRESS.level
    PROGRESS.setLevel(logging.INFO)
    try:
        loop = RunLoop(run, made)
        loop.advance()
        end = clock_now[-1]             # the wall time the last interval ended at
        loop.finish()
    finally:
        PROGRESS.removeHandler(taker)
        PROGRESS.setLevel(level)
    assert run.status == "settled" and run.sim.time < run.t_end - 5 * INTERVAL
    *updates, final = lines
    assert final[3] == "final" and "settled after" in final[0] and "left" not in final[0]
    assert [kind for *_, kind in updates] == ["update"] * len(updates)
    assert len(updates) >= RATE_SKIP + RATE_MIN + 3
    assert all("measuring the rate" in m for m, *_ in updates[:RATE_SKIP + RATE_MIN - 1])
    streak = []                         # the lines of the hold that ended the run
    for message, wall, t, _ in updates:
        real = end - wall
        bound = re.search(r"at most (<?\d+) s", message)
        if bound is None:
            assert "measuring the rate" in message, message
            continue
        assert abs(seconds(bound[1]) - (run.t_end - t) / (INTERVAL / TICK)) <= ROUNDING, message
        assert seconds(bound[1]) + ROUNDING >= real, message
        hold = re.search(r"(<?\d+) s left if it stays settled", message)
        streak = [] if hold is None else streak + [(seconds(hold[1]), real, message)]
    assert "if it stays settled" in updates[-1][0], updates[-1][0]   # not "at most ..."
    assert len(streak) >= 3
    for estimate, real, message in streak:
        assert abs(estimate - real) <= TICK + ROUNDING, message


def interrupt(*_a, **_k):
    """A hook of a run before its first step, raising what Ctrl-C raises there (before
    hybrid.cli.StopSignals is active, or inside an interval)."""
    raise KeyboardInterrupt


@pytest.mark.parametrize("where", ["while the run is built", "in the first interval"])
def test_ctrl_c_before_the_first_step_leaves_the_folder_free(tmp_path, capsys, monkeypatch,
                                                             where):
    """Ctrl-C after the folder is claimed and before the first checkpoint: exit 130, the
    folder given back empty (it used to keep only its marker, refused by --resume and by a
    new run alike) and a message saying to run the same command, which then runs."""
    path = tmp_path / "tiny.toml"
    path.write_text(CASE.format(t_end=0.02))
    out = tmp_path / "res"
    command = ["run", str(path), "--quiet", "--out", str(out)]
    with monkeypatch.context() as m:
        if where == "while the run is built":
            m.setattr(SceneRun, "__init__", interrupt)
        else:
            m.setattr(SceneRun, "run_interval", interrupt)
        assert main(command) == EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert "run the same command" in err and str(out) in err and "Traceback" not in err
    assert out.is_dir() and list(out.iterdir()) == []
    RunFolder(out).check_claim(overwrite=False)           # a new run is accepted
    assert main(command) == 0
    assert RunFolder(out).checkpoint.is_file() and (out / "summary.json").is_file()


def test_ctrl_c_inside_the_first_interval_says_nothing_can_be_resumed(tmp_path, monkeypatch):
    """Through the library: a KeyboardInterrupt in the first interval, before any checkpoint,
    leaves none, and the run's message says so instead of pointing to hybrid run --resume."""
    path = tmp_path / "tiny.toml"
    path.write_text(CASE.format(t_end=0.02))
    case = casefile.load(path)
    run = SceneRun(case, make_bed(case))
    monkeypatch.setattr(SceneRun, "run_interval", interrupt)
    summary = continue_run(run, tmp_path / "res", show_progress=False).summary
    assert summary["status"] == "interrupted"
    assert "nothing can be resumed" in summary["message"] and "--resume" not in summary["message"]
    assert not RunFolder(tmp_path / "res").checkpoint.exists()
    with pytest.raises(results.DataFileError, match="no checkpoint"):
        SceneRun.resume(tmp_path / "res")


def test_each_observer_of_the_order_is_registered_by_its_name():
    """ORDER names the registered observer kinds, each once: a kind left out of ORDER would
    never run, a name in ORDER without a kind would be a typo."""
    assert sorted(observers.ORDER) == sorted(OBSERVERS)
    assert all(OBSERVERS[name].name == name for name in observers.ORDER)
