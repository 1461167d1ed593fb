"""The reference fluid's frames as py-pde fields in py-pde's own storage (RESULTS/fluid.h5).

A real ``hybrid run --fluid reference`` of 12 grains; the history is read back with py-pde
alone (``pde.FileStorage``, ``extract_field``, ``plot_magnitudes``) and set against the npz
frames it came from: cell-centred velocity = the mean of the two faces, pressure less its
mean, and, in the cells away from the walls, the vorticity dv/dx - du/dy of the four
corners of the cell by finite differences of the face values, all computed here.
"""
import json
import subprocess
import sys

import numpy as np
import pde
import pytest

CASE = """
[grains]
count = 12
[scene]
release_height = 0.01
base_width = 0.04
[preparation]
method = "lattice"
container_width = 0.004
[reference]
physics = "stokes"     # the Stokes reference writes the 2D fluid frames
cell_size = 2e-3
height = 0.04
[run]
model = 1
t_end = 0.08
frame_interval = 0.02
"""
TIMEOUT = 180          # s, a subprocess on a loaded machine (~4 s alone)


def hybrid(*args):
    return subprocess.run([sys.executable, "-m", "hybrid.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=TIMEOUT)


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("history")
    (d / "ref.toml").write_text(CASE)
    out = d / "res"
    run = hybrid("run", d / "ref.toml", "--fluid", "reference", "--out", out, "--quiet")
    assert run.returncode == 0, run.stderr
    return d, out


def vorticity_inside(u, v, dx, dy):
    """Cell vorticity of the cells not touching a wall: the mean of dv/dx - du/dy at the
    four corners, each by the differences of the two faces beside it."""
    corner = (v[1:, 1:-1] - v[:-1, 1:-1]) / dx - (u[1:-1, 1:] - u[1:-1, :-1]) / dy
    return 0.25 * (corner[1:, 1:] + corner[:-1, 1:] + corner[1:, :-1] + corner[:-1, :-1])


def test_history_reads_back_with_py_pde(reference_run):
    _, out = reference_run
    frames = sorted((out / "frames").glob("fluid_*.npz"))
    assert len(frames) == 5                              # t = 0, 0.02, ..., 0.08
    storage = pde.FileStorage(out / "fluid.h5", write_mode="readonly")
    assert len(storage) == len(frames)
    assert storage.info["units"]["vorticity"] == "1/s" and storage.info["top"] == "free-slip"
    for (t, fields), f in zip(storage.items(), frames):
        z = np.load(f)
        assert t == float(z["time"])
        assert isinstance(fields, pde.FieldCollection)
        assert [x.label for x in fields] == ["velocity", "pressure", "vorticity"]
        grid = fields.grid
        assert isinstance(grid, pde.CartesianGrid) and grid.shape == tuple(z["shape"])
        np.testing.assert_array_equal(np.array(grid.axes_bounds), [z["x_range"], z["y_range"]])
        u, v, p = z["u"], z["v"], z["p"]
        np.testing.assert_array_equal(fields["velocity"].data[0], 0.5 * (u[1:] + u[:-1]))
        np.testing.assert_array_equal(fields["velocity"].data[1], 0.5 * (v[:, 1:] + v[:, :-1]))
        np.testing.assert_allclose(fields["pressure"].data, p - p.mean(), rtol=0,
                                   atol=1e-12 * max(np.abs(p).max(), 1.0))
        dx, dy = grid.discretization
        scale = max(np.abs(fields["vorticity"].data).max(), 1e-30)
        np.testing.assert_allclose(fields["vorticity"].data[1:-1, 1:-1],
                                   vorticity_inside(u, v, dx, dy), rtol=0, atol=1e-12 * scale)
    # The grains drag the water down where they are.  The box as a whole does not move: in
    # a closed box with div u = 0 the mean of v is exactly zero (v = div(y u), and no flow
    # crosses the walls), so only its size, not its sign, is something to assert.
    last = storage[-1]["velocity"].data
    vmax = np.abs(last).max()
    assert vmax > 0
    grains = np.load(sorted((out / "frames").glob("grains_*.npz"))[-1])["pos"]
    lo = np.array([b[0] for b in storage[-1].grid.axes_bounds])
    cells = np.unique(np.floor((grains - lo) / storage[-1].grid.discretization).astype(int),
                      axis=0)
    under_grains = last[1][cells[:, 0], cells[:, 1]]
    assert under_grains.mean() < -0.1 * vmax
    assert abs(last[1].mean()) < 1e-9 * vmax
    # py-pde's own tools take it
    vorticity = storage.extract_field("vorticity")
    assert len(vorticity) == len(frames) and isinstance(vorticity[0], pde.ScalarField)
    assert pde.plot_magnitudes(storage, action="none") is not None
    storage.close()


def test_overwrite_removes_the_history(reference_run):
    """The same folder rerun without the fluid (--overwrite): no fluid.h5 of the earlier run
    is left beside the new results."""
    d, out = reference_run
    assert (out / "fluid.h5").is_file()
    run = hybrid("run", d / "ref.toml", "--out", out, "--overwrite", "--quiet", "--t-end", "0.02")
    assert run.returncode == 0, run.stderr
    assert not (out / "fluid.h5").exists()
    assert json.loads((out / "summary.json").read_text())["simulated_time"] == pytest.approx(0.02)
