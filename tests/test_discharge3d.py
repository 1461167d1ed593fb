"""A continuous discharge in 3D ([source] with [scene] dimension = 3; docs/discharge.md),
through one real ``hybrid run`` of 200 grains from a round opening (a disc in the x-z plane).

The numbers the run is held to are computed here: each grain's mass rho pi d^3 / 6, its
due time k m / rate and the coupling boundary after it, the disc's extent, Stokes' terminal
speed (rho - rho_f) g d^2 / (18 mu); positions, speeds and contacts are read from the
frames (one a coupling interval, written after that boundary's entries) and final_state.npz.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from hybrid.cli import EXIT_USER_ERROR
from scenes import SOFT_RUN

RHO, D, RHO_F, MU, G = 2400.0, 1.0e-3, 1030.0, 1.08e-3, 9.81
M = RHO * math.pi * D ** 3 / 6.0                         # grain mass (kg)
V_STOKES = (RHO - RHO_F) * G * D ** 2 / (18.0 * MU)      # ~0.69 m/s
COUNT, DURATION = 200, 0.17                              # grains, s
RATE = COUNT * M / DURATION                              # kg/s
X0, Z0, HEIGHT, WIDTH = 0.002, -0.003, 0.02, 0.006       # the opening (m)
DT, COUPLING = 5.0e-5, 10                                # SOFT_RUN's dt, the default coupling
CHUNK = DT * COUPLING                                    # a coupling interval (s)
#: the soft material of tests/scenes.py in 3D on an 80 mm square base patch (41 x 41 grains:
#: the bouncing grains spread over 28 mm in x); an output sample and a frame every coupling
#: interval
CASE = """
[grains]
youngs_modulus = 3.0e5
[scene]
dimension = 3
base_width = 0.08
""" + SOFT_RUN.format(model=5, t_end=0.6).replace(
    "output_interval = 4.0e-3", f"output_interval = {CHUNK!r}").replace(
    "frame_interval = 2.0e-2", f"frame_interval = {CHUNK!r}") + f"""
[source]
rate = {RATE!r}
duration = {DURATION}
x = {X0}
z = {Z0}
height = {HEIGHT}
width = {WIDTH}
"""
#: generous (s): the machine may be loaded (3D kernels compile on the first run)
TIMEOUT = 600


def hybrid(*args, cwd):
    return subprocess.run([sys.executable, "-m", "hybrid.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=TIMEOUT)


@pytest.fixture(scope="module")
def discharged(tmp_path_factory):
    """The run's folder, its summary, discharge.csv and frames (time, pos, vel, contacts)."""
    root = tmp_path_factory.mktemp("discharge3d")
    (root / "source.toml").write_text(CASE)
    run = hybrid("run", "source.toml", "--quiet", "--out", "out", cwd=root)
    assert run.returncode == 0, run.stderr
    out = root / "out"
    frames = []
    for path in sorted((out / "frames").glob("grains_*.npz")):
        with np.load(path) as z:
            frames.append({k: z[k] for k in ("time", "pos", "vel", "contacts")})
    csv = np.genfromtxt(out / "discharge.csv", delimiter=",", names=True)
    return out, json.loads((out / "summary.json").read_text()), csv, frames


def test_every_grain_enters_once_on_time_inside_the_disc_clear_of_the_others(discharged):
    """Grain k appears (frames hold the entered grains, in index order) at the first
    coupling boundary at or after k m / rate, at the opening's height, wholly inside the
    disc of diameter WIDTH about (X0, Z0), and at least d from every grain already in; once
    in it stays in (the count never drops) and never enters again (it is never back at the
    opening's height)."""
    _, summary, _, frames = discharged
    assert summary["source"]["entered"] == COUNT and summary["source"]["waits"] == 0
    due = np.arange(COUNT) * M / RATE
    first = np.full(COUNT, np.nan)
    seen = 0
    for f in frames:
        pos, t = f["pos"], float(f["time"])
        k = len(pos)
        assert pos.shape[1] == 3 and k >= seen
        new = np.arange(seen, k)
        first[new] = t
        assert np.all(pos[new, 1] == HEIGHT)
        assert np.all(np.hypot(pos[new, 0] - X0, pos[new, 2] - Z0) <= 0.5 * (WIDTH - D) + 1e-15)
        for i in new:
            gap = np.sqrt(np.sum((np.delete(pos, i, axis=0) - pos[i]) ** 2, axis=1))
            assert gap.min(initial=np.inf) >= D * (1 - 1e-12)
        assert np.all(pos[:seen, 1] < HEIGHT)             # no earlier grain enters again
        seen = k
    assert seen == COUNT
    assert np.all((first >= due - 1e-9 * DT) & (first < due + CHUNK))
    assert summary["source"]["late_max"] < CHUNK


def test_mass_delivered_stays_within_one_grain_of_rate_times_t(discharged):
    """discharge.csv: mass_delivered = entered m, between rate t and rate t + m at every
    sample before the source's end (m = rho pi d^3 / 6 here), all of it after; mass_set is
    rate min(t, duration)."""
    _, _, csv, _ = discharged
    t = csv["time"]
    assert np.allclose(csv["mass_delivered"], csv["entered"] * M, rtol=1e-8, atol=0)
    assert np.allclose(csv["mass_set"], RATE * np.minimum(t, DURATION), rtol=1e-8, atol=1e-15)
    during = t <= DURATION
    excess = csv["entered"][during] * M - RATE * t[during]     # the csv's masses have 9 digits
    assert during.sum() > 300
    assert np.all(excess > -1e-9 * M) and np.all(excess <= M * (1 + 1e-9))
    assert np.all(csv["entered"][~during] == COUNT)


def test_each_grain_falls_at_stokes_terminal_speed_until_it_meets_the_pile(discharged):
    """Model 5, default exit speed: every grain leaves straight down at Stokes' speed and
    keeps it (its weight, buoyancy and drag act from its entry on) until it first touches
    something, while it is well above the base; the first 20 grains are seen so in many frames."""
    _, _, _, frames = discharged
    falls = np.zeros(COUNT, int)
    touched = np.zeros(COUNT, bool)
    for f in frames:
        pos, vel, contacts = f["pos"], f["vel"], f["contacts"]
        touched[:len(pos)] |= contacts > 0
        free = ~touched[:len(pos)] & (pos[:, 1] > 0.5 * HEIGHT)
        assert np.allclose(-vel[free, 1], V_STOKES, rtol=1e-6, atol=0)
        assert np.all(np.abs(vel[free][:, [0, 2]]) <= 1e-12)
        falls[:len(pos)] += free
    assert np.all(falls[:20] > 5)


def test_pile_and_plume_columns_are_top_view_in_3d(discharged):
    """Every discharge.csv row at a frame's time, recomputed from that frame: the pile
    (touching something, slower than 0.1 x Stokes' speed), its height (top of the highest
    grain above y = 0), its radii (top-view circles about its centroid in x-z holding all
    and ceil(0.9 n) grains), and the plume's full width at 25, 50, 75 % of the opening's
    height (twice the largest top-view distance from the opening's axis of the grains not
    in the pile within 2.5 d of the level).  At the end the pile holds nearly every grain
    and final_state.npz's radii are the summary's."""
    out, summary, csv, frames = discharged
    by_time = {round(t / DT): i for i, t in enumerate(csv["time"])}
    grew = []
    for f in frames:
        row = csv[by_time[round(float(f["time"]) / DT)]]
        pos, vel, contacts = f["pos"], f["vel"], f["contacts"]
        pile = (contacts > 0) & (np.sqrt(np.sum(vel ** 2, axis=1)) < 0.1 * V_STOKES)
        assert row["pile_grains"] == pile.sum()
        if pile.any():
            p = pos[pile]
            dist = np.sort(np.hypot(p[:, 0] - p[:, 0].mean(), p[:, 2] - p[:, 2].mean()))
            expect = (p[:, 1].max() + 0.5 * D, dist[-1], dist[math.ceil(0.9 * len(p)) - 1])
            grew.append(pile.sum())
        else:
            expect = (0.0, 0.0, 0.0)
        got = (row["pile_height"], row["pile_radius_all"], row["pile_radius_90"])
        assert np.allclose(got, expect, rtol=1e-8, atol=1e-15)
        off_axis = np.hypot(pos[:, 0] - X0, pos[:, 2] - Z0)
        for level in (25, 50, 75):
            band = ~pile & (np.abs(pos[:, 1] - level / 100 * HEIGHT) < 2.5 * D)
            width = row[f"plume_width_{level}"]
            if band.any():
                assert width == pytest.approx(2 * off_axis[band].max(), rel=1e-8)
            else:
                assert np.isnan(width)
    assert grew[-1] >= 0.95 * COUNT and max(grew) == grew[-1]
    with np.load(out / "final_state.npz") as z:
        pos = z["pos"]
    assert pos.shape == (COUNT, 3)
    dist = np.sort(np.hypot(*(pos[:, [0, 2]] - pos[:, [0, 2]].mean(axis=0)).T))
    assert summary["radius_all"] == pytest.approx(dist[-1], rel=1e-12)


def test_particle_steps_count_only_the_grains_in_play(discharged):
    """summary.json's particle_steps_per_second x wall_seconds is the sum over the grains of
    the steps since each one's entry (at the boundary after k m / rate), not grains x steps:
    the parked grains, not yet released, are not integrated."""
    _, summary, _, _ = discharged
    steps = summary["steps"]
    entry_step = np.ceil(np.arange(COUNT) * M / RATE / CHUNK - 1e-9) * COUPLING
    in_play = float(np.sum(steps - entry_step))
    measured = summary["particle_steps_per_second"] * summary["wall_seconds"]
    assert measured == pytest.approx(in_play, rel=1e-9)
    assert in_play < 0.9 * COUNT * steps


def test_an_opening_beyond_the_base_in_z_is_refused(tmp_path):
    """In 3D the disc must lie on the square base patch in z as in x: exit 2, the field
    and the fix named, no traceback, nothing run."""
    (tmp_path / "bad.toml").write_text(CASE.replace(f"z = {Z0}", "z = 0.039"))
    run = hybrid("run", "bad.toml", "--out", "out", cwd=tmp_path)
    assert run.returncode == EXIT_USER_ERROR and "Traceback" not in run.stderr
    assert "[source] z = 0.039" in run.stderr and "base_width" in run.stderr
    assert not (tmp_path / "out").exists()
