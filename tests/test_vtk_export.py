"""VTK export (hybrid.post.vtk_export) and PNG rendering (hybrid.post.render).

A synthetic results folder with known values is exported and read back through public
readers only: ``meshio.read`` and ``pyvista.read`` for the .vtu grains files, pyvista for the
.vtr fluid files and the .pvd series (pyvista's PVDReader).

Independent numbers: the arrays written into the frames (positions, ids, velocities, the
contact pairs and forces); for the fluid, solid-body rotation u = -w (y - yc), v = w (x - xc)
sampled on the MAC faces, whose cell-centred velocity is the same formula at the centres
and whose vorticity is exactly 2 w (the field is linear, so the differences are exact);
pressure p = 3 x + 5 y + 7; solid fraction by hand: two grains of radii r1, r2 in one cell
give pi (r1^2 + r2^2) / (dx dy).
"""
import logging
import math

import meshio
import numpy as np
import pytest
import pyvista as pv

from hybrid.post.render import render
from hybrid.post.vtk_export import export

W = 2.5                      # rad/s, rotation rate
X0, X1, Y0, Y1 = -0.02, 0.02, 0.0, 0.03
NX, NY = 8, 6                # dx = 5 mm, dy = 5 mm
DX, DY = (X1 - X0) / NX, (Y1 - Y0) / NY
XC, YC = 0.001, 0.012        # centre of rotation (off the grid centre on purpose)
TIMES = [0.0, 0.05, 0.125]
N = 4                        # mobile grains
BASE_POS = np.array([[-0.01, -0.001], [0.0, -0.001], [0.01, -0.001]])
BASE_R = np.full(3, 1e-3)


def grains_frame(k):
    pos = np.array([[-0.0125, 0.0125], [-0.0115, 0.0135], [0.0112, 0.0213], [0.0151, 0.0276]])
    pos = pos + [0.0, -0.001 * k]
    vel = np.array([[0.1, -0.2], [0.0, -0.3], [-0.05, 0.04], [0.3, 0.4]]) * (k + 1)
    # frame 0: no contact (grains in flight); grains 0-1 touch from frame 1 on, and in
    # frame 2 grain 2 rests on base grain 6 (id N + 2)
    pairs = np.array([[0, 1], [2, N + 2]][:k], dtype=np.int64).reshape(-1, 2)
    return {"time": TIMES[k], "pos": pos, "vel": vel,
            "omega": np.array([1.0, -2.0, 3.0, -4.0]) * (k + 1),
            "radius": np.array([0.5e-3, 0.75e-3, 1e-3, 0.6e-3]),
            "solid_fraction": np.array([0.1, 0.2, 0.3, 0.4]) + 0.01 * k,
            "fluid_velocity": -0.5 * vel, "drag": np.arange(2 * N, dtype=float).reshape(N, 2) * 1e-6,
            "contacts": np.array([k >= 1, k >= 1, k >= 2, 0], dtype=np.int64),
            "contact_pairs": pairs, "contact_normal_force": 1e-4 * (np.arange(len(pairs)) + 1 + k)}


def fluid_frame(k):
    xn, yn = np.linspace(X0, X1, NX + 1), np.linspace(Y0, Y1, NY + 1)
    xc, yc = X0 + (np.arange(NX) + 0.5) * DX, Y0 + (np.arange(NY) + 0.5) * DY
    Xu, Yu = np.meshgrid(xn, yc, indexing="ij")
    Xv, Yv = np.meshgrid(xc, yn, indexing="ij")
    Xp, Yp = np.meshgrid(xc, yc, indexing="ij")
    s = 1.0 + k                                 # rotation rate scales with the frame
    return {"time": TIMES[k], "x_range": np.array([X0, X1]), "y_range": np.array([Y0, Y1]),
            "shape": np.array([NX, NY]), "u": -W * s * (Yu - YC), "v": W * s * (Xv - XC),
            "p": 3.0 * Xp + 5.0 * Yp + 7.0 + k}


@pytest.fixture()
def results(tmp_path):
    frames = tmp_path / "run" / "frames"
    frames.mkdir(parents=True)
    np.savez(frames / "base.npz", base_pos=BASE_POS, base_radius=BASE_R)
    for k in range(len(TIMES)):
        np.savez(frames / f"grains_{k:06d}.npz", **grains_frame(k))
        np.savez(frames / f"fluid_{k:06d}.npz", **fluid_frame(k))
    return tmp_path / "run"


def series(pvd):
    """[(time, file name)] of each DataSet of a .pvd, through pyvista's PVD reader."""
    return [(d.time, d.path) for d in pv.get_reader(pvd).datasets]


def z0(a2):
    return np.column_stack([a2, np.zeros(len(a2))])


def cells_of(mesh, kind):
    return [c.data for c in mesh.cells if c.type == kind]


# --- tests --------------------------------------------------------------------------

def test_export_grains_series(results):
    """Each frame: the mobile grains as vertices, the contacts as lines with their normal
    force (to the base grain's centre, a point without a vertex), every point array equal to
    the frame's (meshio.read), and the same file through VTK (pyvista.read) with speed /
    velocity / normal_force active."""
    info = export(results)
    vtk = results / "vtk"
    assert info["grains_frames"] == 3 and info["fluid_frames"] == 3 and info["n_grains"] == N
    assert info["n_base"] == 3 and info["fluid_shape"] == (NX, NY)
    assert info["frames_without_contacts"] == [] and info["missing_grain_arrays"] == []
    assert series(vtk / "grains.pvd") == [(t, f) for k, t in enumerate(TIMES)
                                          for f in (f"grains_{k:06d}.vtu", "base.vtu")]
    for k, t in enumerate(TIMES):
        ref = grains_frame(k)
        m = meshio.read(vtk / f"grains_{k:06d}.vtu")
        ends = [2] if k == 2 else []              # frame 2: grain 2 rests on base grain 2
        total = N + len(ends)
        np.testing.assert_array_equal(m.points, z0(np.concatenate([ref["pos"], BASE_POS[ends]])))
        (vertices,) = cells_of(m, "vertex")
        np.testing.assert_array_equal(vertices.ravel(), np.arange(N))
        lines = cells_of(m, "line")                 # no line block without contacts
        assert len(lines) == (k > 0)
        force = dict(zip([c.type for c in m.cells], m.cell_data["normal_force"]))
        if k:
            # frame ids: base grain j is N + j; in the file, the k-th contact end is N + k
            np.testing.assert_array_equal(lines[0], [[0, 1], [2, N]][:k])
            np.testing.assert_array_equal(force["line"], ref["contact_normal_force"])
        assert np.isnan(force["vertex"]).all()
        pd = m.point_data
        np.testing.assert_array_equal(pd["id"], list(range(N)) + [N + j for j in ends])
        np.testing.assert_array_equal(pd["base"], [0] * N + [1] * len(ends))
        np.testing.assert_array_equal(pd["velocity"][:N], z0(ref["vel"]))
        np.testing.assert_array_equal(pd["fluid_velocity"][:N], z0(ref["fluid_velocity"]))
        np.testing.assert_array_equal(pd["drag"][:N], z0(ref["drag"]))
        np.testing.assert_array_equal(pd["omega"][:N], ref["omega"])
        np.testing.assert_array_equal(pd["radius"], np.concatenate([ref["radius"], BASE_R[ends]]))
        np.testing.assert_array_equal(pd["diameter"], 2 * pd["radius"])
        np.testing.assert_array_equal(pd["solid_fraction"][:N], ref["solid_fraction"])
        np.testing.assert_allclose(pd["speed"][:N], np.hypot(*ref["vel"].T), rtol=1e-15)
        np.testing.assert_allclose(pd["fluid_speed"][:N], np.hypot(*ref["fluid_velocity"].T),
                                   rtol=1e-15)
        # base grains: at rest, no fluid force; no solid fraction or fluid velocity
        for name in ("velocity", "drag", "omega", "speed"):
            assert not pd[name][N:].any(), name
        for name in ("solid_fraction", "fluid_velocity", "fluid_speed"):
            assert np.isnan(pd[name][N:]).all(), name
        # contacts: the mobile grains' from the frame; base grain 2 touches grain 2 in frame 2
        np.testing.assert_array_equal(pd["contacts"], list(ref["contacts"]) + [1] * len(ends))
        assert pd["contacts"].dtype.kind == "i"

        g = pv.read(vtk / f"grains_{k:06d}.vtu")
        assert (g.n_points, g.n_cells) == (total, N + len(ref["contact_pairs"]))
        assert g.point_data.active_scalars_name == "speed"
        assert g.point_data.active_vectors_name == "velocity"
        assert g.cell_data.active_scalars_name == "normal_force"
        np.testing.assert_array_equal(g.point_data["id"], pd["id"])


def test_base_is_written_once_in_its_own_file_of_the_collection(results):
    """base.vtu holds every base grain once, as vertices with the grains' arrays; grains.pvd
    names it as part 1 at every time (pyvista reads each time as two blocks); no frame file
    holds a base grain but those at the end of a contact line of that frame."""
    info = export(results)
    vtk = results / "vtk"
    assert info["base_file"] == vtk / "base.vtu"
    b = meshio.read(vtk / "base.vtu")
    np.testing.assert_array_equal(b.points, z0(BASE_POS))
    (vertices,) = cells_of(b, "vertex")
    np.testing.assert_array_equal(vertices.ravel(), np.arange(3))
    np.testing.assert_array_equal(b.point_data["id"], N + np.arange(3))
    np.testing.assert_array_equal(b.point_data["base"], [1, 1, 1])
    np.testing.assert_array_equal(b.point_data["radius"], BASE_R)
    assert not b.point_data["velocity"].any() and np.isnan(b.point_data["solid_fraction"]).all()
    assert set(b.point_data) == set(meshio.read(vtk / "grains_000000.vtu").point_data) - {"contacts"}
    reader = pv.get_reader(vtk / "grains.pvd")
    for t in TIMES:
        reader.set_active_time_value(t)
        blocks = reader.read()
        assert [blk.n_points for blk in blocks][1] == 3
    holding = {}
    for f in sorted(vtk.glob("*.vtu")):
        base = meshio.read(f).point_data["base"]
        holding[f.name] = int(base.sum())
    assert holding == {"base.vtu": 3, "grains_000000.vtu": 0, "grains_000001.vtu": 0,
                       "grains_000002.vtu": 1}


def test_export_fluid_fields(results):
    export(results)
    vtk = results / "vtk"
    assert series(vtk / "fluid.pvd") == [(t, f"fluid_{k:06d}.vtr") for k, t in enumerate(TIMES)]
    xc, yc = X0 + (np.arange(NX) + 0.5) * DX, Y0 + (np.arange(NY) + 0.5) * DY
    Xc, Yc = np.meshgrid(xc, yc, indexing="ij")
    for k, t in enumerate(TIMES):
        d = pv.read(vtk / f"fluid_{k:06d}.vtr")
        assert isinstance(d, pv.RectilinearGrid)
        np.testing.assert_allclose(d.x, np.linspace(X0, X1, NX + 1), rtol=0, atol=1e-15)
        np.testing.assert_allclose(d.y, np.linspace(Y0, Y1, NY + 1), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(d.z, [0.0])
        # VTK cell order: x fastest, so a (nx, ny) field is reshaped in Fortran order
        cell = {n: (a.reshape(NX, NY, order="F") if a.ndim == 1
                    else a.reshape(NX, NY, a.shape[1], order="F"))
                for n, a in ((n, np.asarray(d.cell_data[n])) for n in d.cell_data.keys())}
        s = 1.0 + k
        vel = cell["velocity"]
        np.testing.assert_allclose(vel[..., 0], -W * s * (Yc - YC), rtol=0, atol=1e-14)
        np.testing.assert_allclose(vel[..., 1], W * s * (Xc - XC), rtol=0, atol=1e-14)
        np.testing.assert_array_equal(vel[..., 2], 0.0)
        np.testing.assert_allclose(cell["speed"], np.hypot(vel[..., 0], vel[..., 1]), rtol=1e-14)
        np.testing.assert_allclose(cell["vorticity"], 2 * W * s, rtol=1e-11)
        np.testing.assert_allclose(cell["pressure"], 3.0 * Xc + 5.0 * Yc + 7.0 + k,
                                   rtol=0, atol=1e-13)
        np.testing.assert_allclose(d.field_data["TimeValue"], [t])
        # solid fraction, by hand: grains 0 and 1 share one cell; grains 2 and 3 one each
        g = grains_frame(k)
        want = np.zeros((NX, NY))
        for (px, py), r in zip(g["pos"], g["radius"]):
            want[int((px - X0) // DX), int((py - Y0) // DY)] += math.pi * r ** 2 / (DX * DY)
        i0, j0 = int((g["pos"][0, 0] - X0) // DX), int((g["pos"][0, 1] - Y0) // DY)
        assert (i0, j0) == (int((g["pos"][1, 0] - X0) // DX), int((g["pos"][1, 1] - Y0) // DY))
        np.testing.assert_allclose(cell["solid_fraction"][i0, j0],
                                   math.pi * (0.5e-3 ** 2 + 0.75e-3 ** 2) / (DX * DY), rtol=1e-12)
        np.testing.assert_allclose(cell["solid_fraction"], want, rtol=1e-12, atol=0)
        # base grains lie below the grid (y < 0): not counted
        assert cell["solid_fraction"].sum() == pytest.approx(
            math.pi * np.sum(g["radius"] ** 2) / (DX * DY), rel=1e-12)


def test_frames_without_contacts_or_omega_still_export(results, caplog):
    """Frames of an earlier hybrid (no contact network, no omega): every grain a vertex, no
    lines, no omega array, and a warning naming the frames folder."""
    for k in range(len(TIMES)):
        fr = grains_frame(k)
        for key in ("contact_pairs", "contact_normal_force", "omega"):
            del fr[key]
        np.savez(results / "frames" / f"grains_{k:06d}.npz", **fr)
    with caplog.at_level(logging.WARNING, logger="hybrid"):
        info = export(results)
    assert info["frames_without_contacts"] == [0, 1, 2]
    assert "hold no contact network" in caplog.text and str(results / "frames") in caplog.text
    m = meshio.read(results / "vtk" / "grains_000002.vtu")
    assert [c.type for c in m.cells] == ["vertex"] and "omega" not in m.point_data
    np.testing.assert_array_equal(m.points, z0(grains_frame(2)["pos"]))


def test_contact_naming_a_missing_grain_is_refused(results):
    fr = grains_frame(2)
    fr["contact_pairs"] = np.array([[0, 1], [2, N + 3]])    # base.npz has ids N..N+2 only
    np.savez(results / "frames" / "grains_000001.npz", **fr)
    with pytest.raises(ValueError, match=r"grains_000001\.npz: contact_pairs name grain 7"):
        export(results)


def test_export_without_fluid_and_reexport(results):
    export(results)
    for f in (results / "frames").glob("fluid_*.npz"):
        f.unlink()
    (results / "frames" / "grains_000002.npz").unlink()
    (results / "vtk" / "base.vtp").write_text("an export of an earlier hybrid")
    info = export(results)
    assert info["fluid_frames"] == 0 and info["fluid_pvd"] is None
    vtk = results / "vtk"
    assert not list(vtk.glob("fluid_*")) and not (vtk / "fluid.pvd").exists()
    assert not (vtk / "base.vtp").exists()
    assert sorted(p.name for p in vtk.glob("grains_*")) == ["grains_000000.vtu",
                                                            "grains_000001.vtu"]
    assert series(vtk / "grains.pvd") == [(t, f) for k, t in enumerate(TIMES[:2])
                                          for f in (f"grains_{k:06d}.vtu", "base.vtu")]


def test_missing_frames_error(tmp_path):
    with pytest.raises(ValueError, match=r"no frames/ folder") as e:
        export(tmp_path)
    assert str(tmp_path) in str(e.value)
    (tmp_path / "frames").mkdir()
    with pytest.raises(ValueError, match=r"holds no grain frames") as e:
        export(tmp_path)
    assert str(tmp_path / "frames") in str(e.value)
    with pytest.raises(ValueError, match="does not exist"):
        export(tmp_path / "nowhere")


def test_bad_frame_shape_is_named(results):
    fr = grains_frame(0)
    fr["vel"] = fr["vel"][:3]
    np.savez(results / "frames" / "grains_000001.npz", **fr)
    with pytest.raises(ValueError, match=r"grains_000001\.npz: 'vel' has shape \(3, 2\)"):
        export(results)


@pytest.mark.parametrize("field", ["speed", "contacts"])
def test_render_png(results, field):
    out = render(results, "0,-1", field, results / f"r_{field}.png", width_px=640, height_px=360)
    assert out.stat().st_size > 5000
    with open(out, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    assert (width, height) == (640, 360)


def test_render_errors(results):
    with pytest.raises(ValueError, match="unknown field"):
        render(results, "0", "temperature", results / "x.png")
    with pytest.raises(ValueError, match="frame 7 does not exist"):
        render(results, "0,7", "speed", results / "x.png")


def test_a_failed_write_leaves_no_partial_file(results, monkeypatch):
    """The disk fills while the second fluid file is written: export stops with
    ResultsWriteError naming that file, and what is in vtk/ is whole (pyvista reads every
    file) with no temporary file left."""
    import errno
    from hybrid.core.results import ResultsWriteError
    real_save = pv.RectilinearGrid.save
    calls = []

    def save(self, filename, *args, **kwargs):
        calls.append(filename)
        if len(calls) == 2:
            with open(filename, "wb") as fh:
                fh.write(b"<?xml half a file")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(self, filename, *args, **kwargs)

    monkeypatch.setattr(pv.RectilinearGrid, "save", save)
    with pytest.raises(ResultsWriteError, match=r"fluid_000001\.vtr"):
        export(results)
    vtk = results / "vtk"
    assert not [p for p in vtk.iterdir() if ".tmp" in p.name]
    files = sorted(vtk.glob("*.vt?"))
    assert [p.name for p in files if p.suffix == ".vtr"] == ["fluid_000000.vtr"]
    for p in files:
        assert pv.read(p).n_points > 0


def test_view_script_frames_the_mobile_grains_and_clips_one_impact(results):
    """open_in_paraview.py: the camera box is the mobile grains' (centre +- radius over all
    frames, by hand from the fixture), not the base's, and the normal_force colour range is
    0 to the 99th percentile of all frames' contact forces: one impact 1000x the others does
    not set it."""
    info = export(results)
    pos = np.concatenate([grains_frame(k)["pos"] for k in range(3)])
    r = np.tile(grains_frame(0)["radius"], 3)
    lo, hi = (pos - r[:, None]).min(axis=0), (pos + r[:, None]).max(axis=0)
    np.testing.assert_allclose(info["mobile_bounds"], [lo[0], hi[0], lo[1], hi[1], 0, 0],
                               rtol=1e-12)
    assert info["mobile_bounds"][2] > BASE_POS[:, 1].max()     # the base lies below the box
    # the fixture's forces: 2e-4 (frame 1), 3e-4 and 4e-4 (frame 2)
    assert info["normal_force_range"] == pytest.approx((0.0, np.percentile([2e-4, 3e-4, 4e-4], 99)))
    script = (results / "vtk" / "open_in_paraview.py").read_text()
    compile(script, "open_in_paraview.py", "exec")
    assert f"MOBILE_BOUNDS = {info['mobile_bounds']!r}" in script
    assert f"NORMAL_FORCE_RANGE = {info['normal_force_range']!r}" in script
    speeds = np.concatenate([np.hypot(*grains_frame(k)["vel"].T) for k in range(3)])
    assert info["speed_range"] == pytest.approx((0.0, np.percentile(speeds, 99)))
    assert f"SPEED_RANGE = {info['speed_range']!r}" in script

    from hybrid.post.vtk_export import normal_force_range
    calm = {"contact_normal_force": np.full(999, 1e-3)}
    impact = {"contact_normal_force": np.array([1.0])}
    assert normal_force_range([calm, impact]) == pytest.approx((0.0, 1e-3))
    assert normal_force_range([{"pos": np.zeros((0, 2))}]) == (0.0, 0.0)
