"""The paper's figures (hybrid.post.figures) from synthetic series and frames with known values.

Checks that each PNG is written, is a real PNG of the size the module promises (fixed
figure sizes, no tight bounding box), that the snapshot rows are the distinct frames nearest
the times asked for, that a missing frames/ folder gives no snapshots rather than an error,
that empty input is refused with a clear ValueError, and that no pyplot figure is left open.
"""
import json
import struct

import numpy as np
import pytest

from hybrid.post import figures
from hybrid.core.metrics import SERIES_COLUMNS


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


def series(t_end=0.5, n=101, v=-0.1, y0=0.1, spread=0.004):
    """A cloud falling at constant v_y from mean height y0, spreading linearly."""
    t = np.linspace(0.0, t_end, n)
    mean_y = np.maximum(y0 + v * t, 0.001)
    cols = {"time": t, "xrange": spread * (1 + t), "mean_y": mean_y,
            "mean_vy": np.where(mean_y > 0.001, v, 0.0), "max_y": mean_y + 0.005,
            "min_y": mean_y - 0.005, "kinetic_energy": np.full(n, 1e-6),
            "max_speed": np.full(n, abs(v))}
    return np.column_stack([cols[c] for c in SERIES_COLUMNS])


def write_results(d, n_frames=7, grains=30, with_frames=True, model=4):
    d.mkdir(parents=True, exist_ok=True)
    s = series()
    np.savetxt(d / "series.csv", s, delimiter=",", header=",".join(SERIES_COLUMNS), comments="")
    (d / "summary.json").write_text(json.dumps({"model": model}))
    if not with_frames:
        return d
    f = d / "frames"
    f.mkdir()
    rng = np.random.default_rng(0)
    x = np.linspace(-0.003, 0.003, grains)
    for k in range(n_frames):
        t = 0.05 * k
        pos = np.column_stack([x * (1 + k), 0.05 - 0.1 * t + 0.002 * rng.random(grains)])
        vel = np.column_stack([np.zeros(grains), -0.1 + 0.01 * np.cos(x / 0.003)])
        np.savez(f / f"grains_{k:06d}.npz", time=t, pos=pos, vel=vel,
                 radius=np.full(grains, 5e-4), solid_fraction=0.2 * np.exp(-(x / 0.003) ** 2),
                 fluid_velocity=np.zeros((grains, 2)), drag=np.zeros((grains, 2)),
                 contacts=np.zeros(grains, int))
    bx = (np.arange(41) - 20) * 2e-3
    np.savez(f / "base.npz", base_pos=np.column_stack([bx, np.full(41, -1e-3)]),
             base_radius=np.full(41, 1e-3))
    return d


def test_fig5_and_fig6_sizes(tmp_path):
    runs = [(f"model {m}", series(v=-0.05 * m)) for m in range(1, 7)]
    p5 = figures.fig5(runs, tmp_path / "fig5.png")
    p6 = figures.fig6(runs, tmp_path / "fig6.png")
    assert png_size(p5) == figures.pixel_size("fig5")
    assert png_size(p6) == figures.pixel_size("fig6", 6)
    w6, h6 = figures.pixel_size("fig6", 6)
    assert w6 > h6 > 500            # a 2 x 3 grid of panels
    for p in (p5, p6):
        assert p.stat().st_size > 20_000       # drawn, not blank


def test_single_row_series_is_drawn(tmp_path):
    p = figures.fig5([("one row", series(n=1))], tmp_path / "f.png")
    assert png_size(p) == figures.pixel_size("fig5")


@pytest.mark.parametrize("fn", [figures.fig5, figures.fig6])
def test_empty_series_rejected(tmp_path, fn):
    empty = np.zeros((0, len(SERIES_COLUMNS)))
    with pytest.raises(ValueError, match="model 3.*empty"):
        fn([("model 1", series()), ("model 3", empty)], tmp_path / "x.png")
    with pytest.raises(ValueError, match="no runs"):
        fn([], tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_run_figures_with_frames(tmp_path):
    d = write_results(tmp_path / "run")
    paths = figures.run_figures(d)
    assert [p.name for p in paths] == ["fig5.png", "fig6.png", "snapshots.png"]
    assert all(p.parent == d and p.stat().st_size > 10_000 for p in paths)
    assert png_size(d / "fig6.png") == figures.pixel_size("fig6", 1)
    # default times 1/6, 1/2, 5/6 of 0..0.3 s: frames 0.05, 0.15, 0.25 s, three distinct rows
    assert png_size(d / "snapshots.png") == figures.pixel_size("snapshots", 3)


def test_snapshots_nearest_distinct_frames(tmp_path):
    d = write_results(tmp_path / "run")
    # 0.01 and 0.02 are both nearest the frame at 0 s: one row for them, one for 0.3 s
    p = figures.snapshots(d, times=[0.01, 0.02, 0.31], path=tmp_path / "s.png")
    assert png_size(p) == figures.pixel_size("snapshots", 2)


def test_missing_frames(tmp_path):
    d = write_results(tmp_path / "run", with_frames=False)
    assert [p.name for p in figures.run_figures(d)] == ["fig5.png", "fig6.png"]
    with pytest.raises(FileNotFoundError, match="frames"):
        figures.snapshots(d)


def test_no_pyplot_state_left():
    import matplotlib.pyplot as plt
    assert plt.get_fignums() == []


def test_an_advised_configuration_is_named_by_its_parts_not_its_start_preset(tmp_path):
    """--model auto applies the advice as [force_model] overrides on [run] model = 4: a run of
    Stokes drag without added mass with the Stokeslet (no preset) is named by those parts in
    the figures and the summary, not "model 4"; overrides that make another preset (4 without
    its disturbance is model 2) name that preset; a folder without case.json keeps its
    summary's "model N"."""
    from hybrid.core import case as casefile
    from hybrid.post.report import run_label
    case = casefile.validate({})
    assert run_label(case) == f"model {case.run.model}"
    case = case.replace({"run": {"model": 4}, "force_model": {
        "drag": "stokes", "added_mass": "none", "disturbance": "stokeslet"}})
    assert run_label(case) == "stokes drag, no added mass, Stokeslet disturbance"
    d = write_results(tmp_path / "auto", with_frames=False, model=4)
    assert figures.run_label(d) == "model 4"                        # no case.json: summary's
    (d / "case.json").write_text(json.dumps(case.to_dict()))
    assert figures.run_label(d) == "stokes drag, no added mass, Stokeslet disturbance"
    case = case.replace({"force_model": {
        "drag": "hydrodynamic", "added_mass": "preset", "disturbance": "none"}})
    assert run_label(case) == "model 2"


def test_summary_table_heads_with_the_runs_name():
    """The table printed after a run starts with the run's name (run_label), else "model N"."""
    from hybrid.post.report import summary_table
    features = {k: {"yes": False, "value": 0.1} for k in ("bouncing", "concentration_faster",
                                                           "wall_effect")}
    times = {"T1": 0.3, "T2": 0.6, "T2-T1": 0.3, "radius_all": 0.03, "radius_90": 0.02}
    s = {"model": 4, "force_model": "drag=stokes", "status": "settled", "message": "settled",
         "features": features, "radii_final": True, "wall_seconds": 9.0, "simulated_time": 0.6,
         "steps": 1000, "particle_steps_per_second": 1e5, **times,
         "paper": {**times, "bouncing": False, "concentration_faster": True, "wall_effect": True},
         "experiment": {**times, "radius_all": [0.03, 0.04], "radius_90": [0.02, 0.03],
                        "bouncing": False, "concentration_faster": True, "wall_effect": True}}
    named = "stokes drag, no added mass, Stokeslet disturbance"
    assert summary_table(s, named).splitlines()[0] == f"{named}: drag=stokes"
    assert summary_table(s).splitlines()[0] == "model 4: drag=stokes"


def test_snapshot_rows_share_one_x_range_and_scale(tmp_path):
    """snapshots.png: a cloud spreading from row to row (write_results: x grows with the
    frame) is drawn over one x range in every row, left (the grains, equal aspect, every
    row as high) and right (v_y against x, the same range in 2D), so the spreading shows;
    the range holds the widest row's grains (before, each row framed its own cloud)."""
    d = write_results(tmp_path / "run")
    fig = figures.snapshots_figure(d)
    left = [ax for ax in fig.axes if ax.get_aspect() == 1.0]
    right = [ax for ax in fig.axes if ax.get_ylabel().startswith("v_y")]
    assert len(left) == len(right) == 3
    xlims = {tuple(np.round(ax.get_xlim(), 9)) for ax in left + right}
    assert len(xlims) == 1
    (x0, x1), = xlims
    widest = 0.003 * (1 + 5) * 1e3                 # frame 5 (0.25 s): x * 6, in mm
    assert x0 < -widest and x1 > widest
    heights = {round(float(np.diff(ax.get_ylim())[0]), 9) for ax in left}
    assert len(heights) == 1
