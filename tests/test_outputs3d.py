"""A 3D run's outputs (issue 10): metrics, figures, VTK and the summary, on hand-made 3D
point sets and a hand-made 3D results folder (the 3D DEM core is tested elsewhere).

Independent numbers:
* radii: grains placed on two circles of known radius about a known centre, a known count
  on each (the inner one holding exactly 90 %), so the top-view circles holding all / 90 %
  of them have those radii, wherever the set is shifted (the circles are about the pile's
  centroid); a 2D set gives the x half-widths counted by hand;
* series: xrange and the top-view spread of three hand-placed grains (3-4-5 triangles);
* the settle check sees a grain moving along z only;
* VTK: the arrays written into the frames come back from meshio.read and pyvista.read;
* figures: PNGs of the promised pixel size; the top view's red circle (all grains) lies at
  the radius (in pixels) of the hand-computed circle, read from the rendered image.
"""
import json
import math
import struct
import subprocess
import sys
from types import SimpleNamespace

import meshio
import numpy as np
import pytest
import pyvista as pv

from hybrid.post import figures, report
from hybrid.core import metrics
from hybrid.core.metrics import Recorder, pile_radii, series_columns, settled_now

D = 1.0e-3                                    # grain diameter (m)
CENTRE = (0.004, -0.003)                      # pile centre (x, z) (m), off the axis on purpose
R_IN, R_OUT = 0.006, 0.015                    # the two circles (m)


def ring(n, radius, centre=CENTRE, phase=0.0, y=0.5e-3):
    """n points evenly on a horizontal circle (their centroid is the circle's centre)."""
    a = phase + 2.0 * np.pi * np.arange(n) / n
    return np.column_stack([centre[0] + radius * np.cos(a), np.full(n, y),
                            centre[1] + radius * np.sin(a)])


def two_rings(n_in=27, n_out=3):
    """27 grains on the inner circle, 3 on the outer: 90 % of 30 is 27, inside R_IN."""
    return np.concatenate([ring(n_in, R_IN, phase=0.1), ring(n_out, R_OUT, phase=0.3,
                                                               y=1.5e-3)])


# -- metrics ----------------------------------------------------------------------------
def test_top_view_radii_of_two_circles():
    """All grains: the outer circle; 90 %: the inner one; both about the centroid."""
    r = pile_radii(two_rings())
    assert r["radius_all"] == pytest.approx(R_OUT, rel=1e-12)
    assert r["radius_90"] == pytest.approx(R_IN, rel=1e-12)
    assert r["pile_centre"] == pytest.approx(CENTRE, abs=1e-15)
    assert "top-view circle" in r["radii_measure"]


def test_top_view_radii_count_rounds_up():
    """28 inner + 2 outer: 90 % of 30 is 27 (inner) but 95 % is ceil(28.5) = 29 grains,
    which needs the outer circle (as enclosing_radius counts in 2D)."""
    dist = metrics.top_view_distance(two_rings(28, 2), CENTRE)
    assert metrics.circle_radius(dist, 0.9) == pytest.approx(R_IN)
    assert metrics.circle_radius(dist, 28 / 30) == pytest.approx(R_IN)
    assert metrics.circle_radius(dist, 0.95) == pytest.approx(R_OUT)


def test_top_view_radii_follow_the_pile_not_the_axis():
    """The same pile moved 20 mm along x and 7 mm along z, and 5 mm up: same radii, the
    centre moved with it (about the release axis the outer radius would be ~35 mm)."""
    shifted = two_rings() + [0.02, 0.005, 0.007]
    r = pile_radii(shifted)
    assert (r["radius_all"], r["radius_90"]) == pytest.approx((R_OUT, R_IN), rel=1e-9)
    assert r["pile_centre"] == pytest.approx((CENTRE[0] + 0.02, CENTRE[1] + 0.007), abs=1e-12)


def test_two_d_radii_are_the_half_widths():
    """A 2D set: points at x = 0..8 mm and one at 100 mm: 90 % (9 points) within [0, 8] mm
    -> 4 mm; all -> 50 mm; no centre."""
    x = np.r_[np.arange(9.0), 100.0] * 1e-3
    r = pile_radii(np.column_stack([x, np.full(10, 0.5e-3)]))
    assert (r["radius_all"], r["radius_90"]) == pytest.approx((0.050, 0.004))
    assert "pile_centre" not in r and "half-width" in r["radii_measure"]


def fake_sim(pos, vel, t=0.0, contacts=None, fixed=None):
    n = len(pos)
    grains = SimpleNamespace(pos=np.asarray(pos, float), vel=np.asarray(vel, float),
                             mass=np.full(n, 2.0))
    zeros = np.zeros(n, np.int64)
    return SimpleNamespace(time=t, grains=grains,
                           n_contacts=zeros if contacts is None else np.asarray(contacts),
                           n_fixed_contacts=zeros if fixed is None else np.asarray(fixed))


def test_series_row_of_a_three_d_set():
    """Grains at (3, 10, 4), (-1, 20, 0), (0, 0, -2) mm: xrange 4 mm (the x-extent), mean y
    10 mm, spread 5 mm (the 3-4-5 grain); speeds (0, -1, 0), (0, -2, 0), (3, 0, 4) m/s:
    mean v_y -1, kinetic energy 1/2 * 2 kg * (1 + 4 + 25) = 30 J, max speed 5 m/s."""
    pos = np.array([[3.0, 10.0, 4.0], [-1.0, 20.0, 0.0], [0.0, 0.0, -2.0]]) * 1e-3
    vel = np.array([[0.0, -1.0, 0.0], [0.0, -2.0, 0.0], [3.0, 0.0, 4.0]])
    rec = Recorder(3, D, settle_speed=5e-3, settle_hold=0.05)
    rec.sample(fake_sim(pos, vel, t=0.25), None)
    s = rec.series()
    assert s.shape == (1, len(series_columns(3))) and series_columns(3)[-1] == "spread_radius"
    row = dict(zip(series_columns(3), s[0]))
    expected = {"time": 0.25, "xrange": 0.004, "mean_y": 0.010, "mean_vy": -1.0,
                "max_y": 0.020, "min_y": 0.0, "kinetic_energy": 30.0, "max_speed": 5.0,
                "spread_radius": 0.005}
    assert row == pytest.approx(expected, rel=1e-12, abs=1e-15)
    rec2 = Recorder(3, D, settle_speed=5e-3, settle_hold=0.05)
    rec2.sample(fake_sim(pos[:, :2], vel[:, :2]), None)
    assert rec2.series().shape == (1, len(metrics.SERIES_COLUMNS))      # 2D: 8 columns


def test_settled_check_sees_motion_along_z():
    """Every grain touching, one moving 10 mm/s along z only: not settled at 5 mm/s; at rest
    it is (a check of x and y alone would call the moving pile settled)."""
    vel = np.zeros((3, 3))
    vel[1, 2] = 0.01
    touching = np.ones(3, np.int64)
    assert not settled_now(vel, touching, 5e-3)
    assert settled_now(np.zeros((3, 3)), touching, 5e-3)


def test_t1_and_bounce_in_three_d():
    """T1 and the rebound use y, the height, in 3D as in 2D: a grain touches the base at
    0.1 s, then flies free 3 d above its lowest point while moving along z."""
    rec = Recorder(1, D, settle_speed=5e-3, settle_hold=0.05)
    rec.observe(fake_sim([[0.0, 0.01, 0.0]], [[0, -0.1, 0]], t=0.05))
    rec.observe(fake_sim([[0.0, 0.5e-3, 0.0]], [[0, 0, 0]], t=0.1, contacts=[1], fixed=[1]))
    rec.observe(fake_sim([[0.0, 3.5e-3, 0.02]], [[0, 0, 0.2]], t=0.15))
    assert rec.t1 == pytest.approx(0.1)
    assert rec.max_rebound == pytest.approx(3e-3)


# -- a hand-made 3D results folder ------------------------------------------------------
N = 4
TIMES = [0.0, 0.1, 0.2]
BASE_POS = np.array([[-0.002, -0.001, -0.002], [0.002, -0.001, 0.0], [0.0, -0.001, 0.002]])
BASE_R = np.full(3, 1e-3)


def frame(k):
    pos = np.array([[0.001, 0.012, 0.002], [-0.0015, 0.010, 0.0], [0.0, 0.008, -0.001],
                    [0.0005, 0.0095, 0.0025]]) + [0.0, -0.003 * k, 0.0]
    vel = np.array([[0.01, -0.2, 0.03], [0.0, -0.3, -0.02], [-0.05, -0.1, 0.0],
                    [0.02, -0.25, 0.04]]) * (k + 1)
    pairs = np.array([[0, 1], [2, N + 1]][:k], dtype=np.int64).reshape(-1, 2)
    return {"time": TIMES[k], "pos": pos, "vel": vel,
            "omega": np.arange(3 * N, dtype=float).reshape(N, 3) * (k + 1),
            "radius": np.full(N, 0.5e-3), "solid_fraction": np.array([0.1, 0.2, 0.3, 0.4]),
            "fluid_velocity": -0.5 * vel, "drag": np.arange(3 * N, dtype=float).reshape(N, 3) * 1e-6,
            "contacts": np.array([k >= 1, k >= 1, k >= 2, 0], dtype=np.int64),
            "contact_pairs": pairs, "contact_normal_force": 1e-4 * (np.arange(len(pairs)) + 1)}


def series3d(n=51):
    t = np.linspace(0.0, 0.5, n)
    y = np.maximum(0.1 - 0.2 * t, 0.001)
    cols = {"time": t, "xrange": 0.004 * (1 + t), "mean_y": y, "mean_vy": np.full(n, -0.2),
            "max_y": y + 0.004, "min_y": y - 0.004, "kinetic_energy": np.full(n, 1e-6),
            "max_speed": np.full(n, 0.3), "spread_radius": 0.003 * (1 + 2 * t)}
    return np.column_stack([cols[c] for c in series_columns(3)])


@pytest.fixture()
def run3d(tmp_path):
    d = tmp_path / "run3d"
    (d / "frames").mkdir(parents=True)
    np.savez(d / "frames" / "base.npz", base_pos=BASE_POS, base_radius=BASE_R)
    for k in range(len(TIMES)):
        np.savez(d / "frames" / f"grains_{k:06d}.npz", **frame(k))
    np.savetxt(d / "series.csv", series3d(), delimiter=",",
               header=",".join(series_columns(3)), comments="", fmt="%.9g")
    (d / "summary.json").write_text(json.dumps({"model": 4}))
    final = two_rings()
    np.savez(d / "final_state.npz", time=np.array(0.9), pos=final,
             vel=np.zeros_like(final), radius=np.full(len(final), 0.5e-3))
    return d


def hybrid_cli(*args):
    return subprocess.run([sys.executable, "-m", "hybrid.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_export_three_d_frames(run3d):
    """hybrid export: the points are the 3D positions as written (the mobile grains, then
    the base grains at a contact's end; base.vtu holds the whole base once), the vectors
    have their three components, omega is a 3-vector, contacts are lines with their normal
    force between the grains the ids name; pyvista reads the same file with the same points
    and arrays."""
    p = hybrid_cli("export", run3d)
    assert p.returncode == 0, p.stderr
    np.testing.assert_array_equal(meshio.read(run3d / "vtk" / "base.vtu").points, BASE_POS)
    for k in range(len(TIMES)):
        ref = frame(k)
        ends = [1] if k == 2 else []            # frame 2: grain 2 touches base grain 1
        path = run3d / "vtk" / f"grains_{k:06d}.vtu"
        m = meshio.read(path)
        np.testing.assert_array_equal(m.points, np.concatenate([ref["pos"], BASE_POS[ends]]))
        pd = m.point_data
        np.testing.assert_array_equal(pd["id"], list(range(N)) + [N + j for j in ends])
        np.testing.assert_array_equal(pd["radius"], np.r_[ref["radius"], BASE_R[ends]])
        for name, key in (("velocity", "vel"), ("drag", "drag"), ("omega", "omega")):
            np.testing.assert_array_equal(pd[name][:N], ref[key])
            np.testing.assert_array_equal(pd[name][N:], np.zeros((len(ends), 3)))
        np.testing.assert_array_equal(pd["fluid_velocity"][:N], ref["fluid_velocity"])
        assert np.isnan(pd["fluid_velocity"][N:]).all()
        np.testing.assert_allclose(pd["speed"][:N], np.linalg.norm(ref["vel"], axis=1), rtol=1e-15)
        lines = [c.data for c in m.cells if c.type == "line"]
        if k:
            np.testing.assert_array_equal(pd["id"][lines[0]], ref["contact_pairs"])
            line_force = dict(zip([c.type for c in m.cells], m.cell_data["normal_force"]))["line"]
            np.testing.assert_array_equal(line_force, ref["contact_normal_force"])
        else:
            assert lines == []
        g = pv.read(path)
        assert g.n_points == N + len(ends)
        np.testing.assert_array_equal(g.points, m.points)
        np.testing.assert_array_equal(g.point_data["velocity"], pd["velocity"])
        assert g.point_data.active_vectors_name == "velocity"


def test_export_refuses_a_base_of_another_dimension(run3d):
    """A 2D base.npz beside 3D grain frames (two runs' files mixed): exit 2, the message
    names the frame and base.npz, no traceback."""
    np.savez(run3d / "frames" / "base.npz", base_pos=BASE_POS[:, :2], base_radius=BASE_R)
    p = hybrid_cli("export", run3d)
    assert p.returncode == 2, p.stderr
    assert "base.npz" in p.stderr and "grains_000000.npz" in p.stderr and "3D" in p.stderr
    assert "Traceback" not in p.stderr


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


def test_three_d_figures_are_written(run3d):
    """fig5, fig6, snapshots (side view) and the top view, each a PNG of its promised size;
    hybrid render draws the 3D frames in side view at the size asked for."""
    written = figures.run_figures(run3d)
    assert [p.name for p in written] == ["fig5.png", "fig6.png", "snapshots.png", "top_view.png"]
    for p, (kind, n) in zip(written, [("fig5", 1), ("fig6", 1), ("snapshots", 3),
                                      ("top_view", 1)]):
        assert png_size(p) == figures.pixel_size(kind, n)
    p = hybrid_cli("render", run3d, "--frames", "0,-1", "--field", "vel_y")
    assert p.returncode == 0, p.stderr
    assert png_size(run3d / "render_vel_y.png") == (1600, 900)


def test_top_view_circle_at_the_radius(run3d):
    """The top view's red circle (all grains) is drawn, in the rendered image, R_OUT from
    the pile's centre: the pure-red pixels lie at R_OUT * (pixels per metre of the x axis)
    from the centre's pixel, to within 2 px; the blue circle at R_IN likewise."""
    fig = figures.top_view_figure(two_rings(), np.full(30, 0.5e-3))
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
    h = img.shape[0]
    ax = fig.axes[0]
    (cx, cy), (ex, _) = ax.transData.transform([[CENTRE[0] * 1e3, CENTRE[1] * 1e3],
                                                [CENTRE[0] * 1e3 + 1.0, CENTRE[1] * 1e3]])
    px_per_mm = ex - cx
    x0, y0, x1, y1 = ax.bbox.extents
    for colour, radius in (((255, 0, 0), R_OUT), ((0, 0, 255), R_IN)):
        rows, cols = np.nonzero(np.all(img == colour, axis=-1))
        inside = (cols > x0) & (cols < x1) & (h - rows > y0) & (h - rows < y1)
        dist = np.hypot(cols[inside] + 0.5 - cx, (h - rows[inside] - 0.5) - cy)
        assert len(dist) > 100
        assert np.median(dist) == pytest.approx(radius * 1e3 * px_per_mm, abs=2.0)
    labels = [p.get_gid() for p in ax.patches]
    assert labels == ["radius_all", "radius_90"]


def test_series_of_a_three_d_run_reads_back(run3d):
    """series.csv of a 3D run, 9 columns by its header, reads back as written (an 8-column
    reader would fold its rows)."""
    np.testing.assert_allclose(figures.load_series(run3d / "series.csv"), series3d(), rtol=1e-8)


def summary(**over):
    paper4 = {"T1": 0.23, "T2": 0.83, "T2-T1": 0.6, "radius_all": 0.062, "radius_90": 0.046,
              "bouncing": False, "concentration_faster": True, "wall_effect": True}
    exp = {"T1": 0.47, "T2": 0.95, "T2-T1": 0.47, "radius_all": [0.038, 0.042],
           "radius_90": [0.032, 0.036], "bouncing": False, "concentration_faster": True,
           "wall_effect": True}
    feat = {k: {"yes": False, "value": 0.1} for k in ("bouncing", "concentration_faster",
                                                       "wall_effect")}
    s = {"model": 4, "force_model": "drag=hydrodynamic", "status": "settled", "message": "ok",
         "T1": 0.41, "T2": 0.9, "T2-T1": 0.49, "radii_final": True, "features": feat,
         "paper": paper4, "experiment": exp, "wall_seconds": 1.0, "simulated_time": 0.9,
         "steps": 10, "particle_steps_per_second": 40.0}
    return {**s, **over}


def test_summary_says_which_radii(tmp_path):
    """A 3D summary's table names the top-view circles and the pile centre (in mm); a 2D
    one the x half-widths."""
    three = pile_radii(two_rings())
    text = report.summary_table(summary(**three))
    assert "radii: top-view circle" in text
    assert f"pile centre (x, z) = ({CENTRE[0] * 1e3:.3g}, {CENTRE[1] * 1e3:.3g}) mm" in text
    assert "radius, all grains (mm)  15 " in text
    two = pile_radii(np.column_stack([np.arange(10.0) * 1e-3, np.zeros(10)]))
    text = report.summary_table(summary(**two))
    assert "radii: x half-width" in text and "pile centre" not in text
