"""A continuous discharge, [source] (issue 10 item 3; hybrid.core.discharge, docs/discharge.md).

The numbers the source is held to are computed here: each grain's mass rho pi d^3 / 6, its
due time k m / rate, the opening's extent, Stokes' terminal speed (rho - rho_f) g d^2 / (18 mu)
and relaxation time m / (3 pi mu d); overlaps are measured on the grains' positions.
"""
import json
import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from scipy.optimize import brentq

from hybrid.core import case as casefile
from hybrid.cli import EXIT_INTERRUPTED, EXIT_USER_ERROR
from hybrid.core.runner import SceneRun
from hybrid.core.scene import load_or_prepare_bed
from scenes import LATTICE_40, SOFT_RUN
from subprocesses import signalled
from test_single_grain import M_F, hydrodynamic_drag_force

RHO, D, RHO_F, MU, G = 2400.0, 1.0e-3, 1030.0, 1.08e-3, 9.81
M = RHO * math.pi * D ** 3 / 6.0              # grain mass (kg)
V_STOKES = (RHO - RHO_F) * G * D ** 2 / (18.0 * MU)     # ~0.69 m/s
TAU_STOKES = M / (3.0 * math.pi * MU * D)               # ~0.12 s
#: a soft material and a long step (the scenes of tests/scenes.py); model 5 by default
SCENE = """
[grains]
youngs_modulus = 3.0e5
[scene]
base_width = 0.04
""" + SOFT_RUN + """
[source]
"""
TIMEOUT = 120.0


def scene_run(tmp_path, source: str, model: int = 5, t_end: float = 0.1) -> SceneRun:
    case = casefile.validate(tomllib.loads(SCENE.format(model=model, t_end=t_end) + source))
    return SceneRun(case, load_or_prepare_bed(case, tmp_path), check_stability=False)


def hybrid(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "hybrid.cli", *map(str, args)],
                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, **kw)


@pytest.mark.parametrize("rate,width", [(1.0e-3, 0.01), (6.0e-3, 0.003)])
def test_every_grain_enters_once_on_time_in_the_opening_clear_of_the_others(tmp_path, caplog,
                                                                           rate, width):
    """Stepped one coupling interval at a time: the grains that entered in it are mobile,
    at the opening's height, wholly inside it and clear of every mobile grain; no grain
    enters twice or leaves; each enters at the first boundary after k m / rate (the slow
    source) or later (the fast one, whose opening is too narrow: grains wait, the summary
    says so, and warns).  The mass delivered at each boundary t is within one grain's mass of rate t
    (the slow source; the fast one stays below rate t + m)."""
    x0, height, duration = 0.002, 0.012, 0.04
    run = scene_run(tmp_path, f"rate = {rate}\nduration = {duration}\nx = {x0}\n"
                              f"height = {height}\nwidth = {width}\n")
    sim, n = run.sim, run.n
    assert n == round(rate * duration / M)
    chunk = sim.coupling_steps * sim.dt
    entered_at = np.full(n, np.nan)
    entered_at[0] = 0.0
    while sim.time < duration + 2 * chunk:
        before = sim.grains.fixed[:n].copy()
        run.advance(until_step=sim.step + sim.coupling_steps)
        fixed = sim.grains.fixed[:n]
        assert np.all(before[fixed == 0] >= fixed[fixed == 0])      # mobile stays mobile
        new = np.flatnonzero((before == 1) & (fixed == 0))
        k = run.source.entered
        assert np.all(fixed[:k] == 0) and np.all(fixed[k:] == 1)    # in index order
        assert np.all(np.isnan(entered_at[new]))
        entered_at[new] = sim.time
        pos = sim.grains.pos
        assert np.all(pos[new, 1] == height)
        assert np.all(np.abs(pos[new, 0] - x0) <= 0.5 * (width - D) + 1e-15)
        for i in new:
            others = np.delete(np.arange(k), i)
            gap = np.sqrt(np.sum((pos[others] - pos[i]) ** 2, axis=1))
            assert gap.min(initial=np.inf) >= D * (1 - 1e-12)
        if sim.time <= duration:
            excess = k * M - rate * sim.time
            assert excess <= M * (1 + 1e-9)
            if rate == 1.0e-3:
                assert excess > -1e-9 * M
    due = np.arange(n) * M / rate
    summary = run.result().summary["source"]
    if rate == 1.0e-3:
        assert run.source.entered == n and summary["waits"] == 0
        assert "opening was full" not in caplog.text
        assert np.all((entered_at >= due - 1e-9 * sim.dt) & (entered_at < due + chunk))
    else:
        late = entered_at[~np.isnan(entered_at)] - due[:run.source.entered]
        assert summary["waits"] > 0 and late.max() > chunk
        assert summary["rate_delivered"] < 0.95 * rate
        assert summary["late_max"] == pytest.approx(late.max())
        assert "opening was full" in caplog.text and "widen [source] width" in caplog.text


def hydrodynamic_terminal_speed() -> float:
    """Model 1's terminal speed of a lone grain (eqs. 6-9 at phi = pi/400, written out in
    test_single_grain), ~0.126 m/s."""
    return brentq(lambda v: hydrodynamic_drag_force(v, False, True) - (M - M_F) * G, 1e-4, 10.0,
                  xtol=1e-14)


@pytest.mark.parametrize("model,exit_speed", [(5, 0.0), (5, 0.2), (1, 0.0)])
def test_a_lone_grain_falls_at_terminal_speed_and_lands_below_the_opening(tmp_path, model,
                                                                          exit_speed):
    """Two grains (rate x duration = twice a grain's mass), 0.4 s apart, from an opening one
    grain wide, each falling alone (the second enters while the first rests on the base, more
    than eq. 3's half window below): with the default exit speed each leaves at its terminal
    speed (model 5: Stokes'; model 1: the paper's drag balanced against its weight) and keeps
    it, so its weight, drag and buoyancy act from its entry on; leaving at 0.2 m/s (model 5)
    each relaxes as v_t + (v_0 - v_t) exp(-(t - t_entry) / tau).  Both land at the opening's x
    (the first over a base grain's top or a dip between two, the second on the first: the
    symmetric support pushes them only down).  The first has settled (alone, at ~0.26 s with
    model 5, ~0.37 s with model 1) before the second enters: T2 waits for the source."""
    height, gap = 0.04, 0.4
    run = scene_run(tmp_path, f"rate = {M / gap!r}\nduration = {2 * gap}\nx = 0.004\n"
                              f"height = {height}\nwidth = {D}\nexit_speed = {exit_speed}\n",
                    model=model, t_end=1.0)
    assert run.n == 2
    sim = run.sim
    seen = []                  # (t, grain, y, v_y) while a grain falls, before it first lands
    landed = np.zeros(2, bool)
    while not run.done:
        run.advance(until_step=sim.step + run.per_output)
        y = sim.grains.pos[:run.source.entered, 1]
        landed[:len(y)] |= y < 0.5 * D + 0.006
        for i in np.flatnonzero(~landed[:len(y)]):
            clear = np.all(np.abs(np.delete(y, i) - y[i]) > 6 * D)    # out of eq. 3's window
            if clear and sim.time > run.source.entry_time[i]:
                seen.append((sim.time, i, y[i], sim.grains.vel[i, 1]))
    t, grain, _, vy = np.array(seen).T
    assert run.source.entry_time[1] == pytest.approx(gap, abs=1e-12)
    assert np.sum(grain == 0) > 3 and np.sum(grain == 1) > 3
    v_t = V_STOKES if model == 5 else hydrodynamic_terminal_speed()
    v0 = v_t if exit_speed == 0.0 else exit_speed
    expected = v_t + (v0 - v_t) * np.exp(-(t - gap * grain) / TAU_STOKES)
    assert np.allclose(-vy, expected, rtol=1e-6, atol=0)
    assert landed.all()
    assert run.recorder.t2 is None or run.recorder.t2 > gap      # not settled before the last
    final = run.result().final["pos"]
    assert final.shape == (2, 2)
    assert np.allclose(final[:, 0], 0.004, rtol=0, atol=1e-12)


@pytest.mark.parametrize("source,args,words", [
    ("rate = -1.0\n", (), ["[source] rate = -1.0", "zero or positive"]),
    ("rate = 1e-3\nrat = 2\n", (), ["unknown key 'rat' in [source]", "Did you mean 'rate'"]),
    ("rate = 1e-3\nwidth = 5e-4\n", (), ["[source] width = 0.0005", "widen"]),
    ("rate = 1e-3\nx = 0.019\nwidth = 0.004\n", (), ["[source] x = 0.019", "base_width"]),
    ("rate = 1e-3\nduration = 1e-4\n", (), ["[source] rate = 0.001", "less than one grain"]),
    ("rate = 1e-3\n", ("--model", "4"), ["--model 4", "[source]", "one of 1, 2, 3, 5"]),
    ("rate = 1e-3\n", ("--fluid", "reference"), ["[source] with --fluid reference"]),
    ("rate = 1e-3\n", ("--count",), ["[grains] count = 10 is given with a [source]"]),
])
def test_source_key_errors_exit_2_naming_the_field(tmp_path, source, args, words):
    """A real hybrid run: exit 2, the field (or option) and the fix named, no traceback."""
    path = tmp_path / "bad.toml"
    text = SCENE.format(model=5, t_end=0.1) + source
    if args == ("--count",):                   # not an option: [grains] count in the file
        text, args = text.replace("[grains]\n", "[grains]\ncount = 10\n"), ()
    path.write_text(text)
    proc = hybrid("run", path, "--out", tmp_path / "out", "--quiet", *args)
    _, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == EXIT_USER_ERROR, err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_prepare_of_a_source_case_says_there_is_no_bed_and_writes_nothing(tmp_path):
    """hybrid prepare on a case with a [source]: exit 0, it says the grains enter through
    the opening (no bed to prepare) and writes no bed cache beside the case."""
    path = tmp_path / "source.toml"
    path.write_text(SCENE.format(model=5, t_end=0.1) + "rate = 1e-3\nduration = 0.04\n")
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "prepare", path],
                          capture_output=True, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert "has a [source]" in proc.stdout and "no bed to prepare" in proc.stdout
    assert f"its {round(1e-3 * 0.04 / M)} grains enter" in proc.stdout
    assert "prepared bed" not in proc.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["source.toml"]


def test_overwrite_removes_an_earlier_discharge_csv(tmp_path):
    """A run without a source into the folder of a discharge (--overwrite) leaves no
    discharge.csv or discharge.png of the earlier run behind."""
    source, bed = tmp_path / "source.toml", tmp_path / "bed.toml"
    source.write_text(SCENE.format(model=5, t_end=0.02) + "rate = 1e-3\nduration = 0.01\n")
    bed.write_text(LATTICE_40.format(base_width=0.04) + SOFT_RUN.format(model=5, t_end=0.02))
    out = tmp_path / "out"
    for path, extra in ((source, ()), (bed, ("--overwrite",))):
        proc = hybrid("run", path, "--quiet", "--out", out, *extra)
        _, err = proc.communicate(timeout=TIMEOUT)
        assert proc.returncode == 0, err
        if path == source:
            assert (out / "discharge.csv").is_file() and (out / "discharge.png").is_file()
    assert json.loads((out / "summary.json").read_text())["grains"] == 40
    assert not (out / "discharge.csv").exists() and not (out / "discharge.png").exists()


#: a source of 80 grains over 0.8 s (85 000 steps of 1e-5 s; ~3 s of wall time on an idle
#: machine): a signal at 0.3 s of simulated time lands mid-discharge
RESUME_SOURCE = "rate = 1.2566370614359173e-4\nduration = 0.8\nheight = 0.015\nwidth = 0.006\n"


def same_files(a, b) -> None:
    for name in ("series.csv", "discharge.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    with np.load(a / "final_state.npz") as za, np.load(b / "final_state.npz") as zb:
        assert set(za.files) == set(zb.files)
        for k in za.files:
            assert np.array_equal(za[k], zb[k]), k


@pytest.mark.slow
def test_sigint_mid_discharge_resumes_bit_for_bit(tmp_path):
    """A real SIGINT while grains are still entering (raised by the run at t = 0.3 s): exit
    130 at the output boundary after it, before the source's end; hybrid run --resume then
    ends with the same final state, series and discharge.csv as an uninterrupted run (the
    source's state travels in the checkpoint)."""
    path = tmp_path / "discharge.toml"
    scene = SCENE.format(model=5, t_end=0.85).replace("base_width = 0.04", "base_width = 0.3")
    path.write_text(scene.replace("dt = 5.0e-5", "dt = 1.0e-5") + RESUME_SOURCE)
    whole = hybrid("run", path, "--quiet", "--out", tmp_path / "whole")
    _, err = whole.communicate(timeout=TIMEOUT)
    assert whole.returncode == 0, err
    out = tmp_path / "run"
    proc = signalled("SIGINT", 0.3, "run", path, "--out", out)    # tests/signal_child.py
    _, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == EXIT_INTERRUPTED, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert 0 < summary["simulated_time"] < 0.8                  # mid-discharge ...
    assert 1 < summary["source"]["entered"] < summary["source"]["grains"]   # ... truly
    resumed = hybrid("run", "--resume", out, "--quiet")
    _, err = resumed.communicate(timeout=TIMEOUT)
    assert resumed.returncode == 0 and "Traceback" not in err, err
    same_files(tmp_path / "whole", out)
