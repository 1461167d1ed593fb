"""hybrid run --vtk, export and render through the command line, on a tiny case file; what
the files of a real run hold, read back through public readers (meshio, pyvista) and set
against the run's npz frames and against Hertz's law computed here; what the CLI shows."""
import json
import math
import os
import pty
import subprocess
import sys

import meshio
import numpy as np
import pyvista as pv

from dem.normal import damping_for_restitution
from hybrid.core import case as casefile
from hybrid.cli import main
from hybrid.core.runner import run_scene
from hybrid.core.scene import make_bed

from scenes import SOFT_LATTICE

CASE = SOFT_LATTICE.format(count=8, dimension=2) + """[run]
model = 1
dt = 5.0e-5
t_end = {t_end}
frame_interval = {frame_interval}
"""
TIMEOUT = 180          # s, for a subprocess on a loaded machine (each takes ~5 s alone)


def hybrid(*args, **kw):
    return subprocess.run([sys.executable, "-m", "hybrid.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=TIMEOUT, **kw)


def pvd_times(path):
    return pv.get_reader(path).time_values


def test_run_vtk_export_render(tmp_path, capsys):
    """The run writes its figures, frames every 10 ms (t = 0, 0.01, ..., 0.04: 5 frames) and
    VTK files whose .pvd time stamps are those times; render writes the PNG it names."""
    case = tmp_path / "tiny.toml"
    case.write_text(CASE.format(t_end=0.04, frame_interval=0.01))
    out = tmp_path / "res"
    assert main(["run", str(case), "--out", str(out), "--vtk", "--quiet"]) == 0
    for name in ("series.csv", "summary.json", "fig5.png", "fig6.png", "vtk/grains.pvd",
                 "vtk/grains_000004.vtu"):
        assert (out / name).is_file(), name
    assert np.allclose(pvd_times(out / "vtk" / "grains.pvd"), [0.0, 0.01, 0.02, 0.03, 0.04])
    assert json.loads((out / "summary.json").read_text())["grains"] == 8
    assert main(["export", str(out)]) == 0
    png = tmp_path / "r.png"
    assert main(["render", str(out), "--frames", "0,-1", "--field", "vel_y", "--out", str(png)]) == 0
    assert png.stat().st_size > 10000
    assert main(["export", str(tmp_path / "nothing")]) == 2
    assert "Traceback" not in capsys.readouterr().err


def hertz_normal_force(xi, xj, vi, vj, ri, rj, mi, mj, g):
    """F_n of eq. 1 with Table 1's coefficients (mj = inf: a fixed partner)."""
    e_eff = g["youngs_modulus"] / (2.0 * (1.0 - g["poisson_ratio"] ** 2))
    d = np.subtract(xi, xj)
    r = math.hypot(*d)
    delta = ri + rj - r
    vn = np.dot(np.subtract(vi, vj), d / r)
    m_eff = mi if math.isinf(mj) else mi * mj / (mi + mj)
    kn = 4.0 / 3.0 * math.sqrt(ri * rj / (ri + rj)) * e_eff
    gn = damping_for_restitution(g["restitution"]) * math.sqrt(m_eff * kn)
    return kn * delta ** 1.5 - gn * delta ** 0.25 * vn


def test_frames_and_vtk_of_a_real_run(tmp_path):
    """A real ``hybrid run --vtk`` of 8 grains falling onto the base and settling: every
    .vtu (meshio.read) holds the npz frame's grains (ids, positions, velocity, omega, drag)
    and the base grains its contacts end on, and its contact lines are the frame's; the frame's contact network is
    every touching pair of the state (found here by brute force) with Hertz's F_n computed
    here; the drag of a grain in flight opposes its velocity relative to the fluid (the force
    ON the grain BY the fluid); the status lines reach stderr (no terminal: one a line)."""
    case = tmp_path / "tiny.toml"
    case.write_text(CASE.format(t_end=0.4, frame_interval=0.02))
    out = tmp_path / "res"
    run = hybrid("run", case, "--out", out, "--vtk")
    assert run.returncode == 0, run.stderr
    assert "steps/s" in run.stderr and "Traceback" not in run.stderr
    assert run.stderr.count("\n") >= 2 and "\r" not in run.stderr
    g = json.loads((out / "case.json").read_text())["grains"]
    base = np.load(out / "frames" / "base.npz")
    frames = sorted((out / "frames").glob("grains_*.npz"))
    assert len(frames) >= 5
    assert np.allclose(pvd_times(out / "vtk" / "grains.pvd"),
                       [float(np.load(f)["time"]) for f in frames], rtol=0, atol=1e-15)
    n, nb = 8, len(base["base_pos"])
    in_flight = with_base_contacts = 0
    for f in frames:
        z = np.load(f)
        m = meshio.read(out / "vtk" / f.name.replace(".npz", ".vtu"))
        pos = np.concatenate([z["pos"], base["base_pos"]])
        radius = np.concatenate([z["radius"], base["base_radius"]])
        vel = np.concatenate([z["vel"], np.zeros((nb, 2))])
        pairs, fn = z["contact_pairs"], z["contact_normal_force"]
        # the file: the mobile grains, then the base grains at a contact's end (id n + j)
        ids = np.concatenate([np.arange(n), np.unique(pairs[pairs >= n])])
        np.testing.assert_array_equal(m.point_data["id"], ids)
        np.testing.assert_array_equal(m.points[:, :2], pos[ids])
        for name, key in (("velocity", "vel"), ("drag", "drag")):
            np.testing.assert_array_equal(m.point_data[name][:n, :2], z[key])
        np.testing.assert_array_equal(m.point_data["omega"][:n], z["omega"])
        lines = [c.data for c in m.cells if c.type == "line"]
        np.testing.assert_array_equal(ids[lines[0]] if lines else np.zeros((0, 2)), pairs)
        if lines:
            np.testing.assert_array_equal(m.cell_data["normal_force"][1], fn)
        # the network: all touching pairs but base-base ones (never listed), by brute force
        i, j = np.triu_indices(n + nb, 1)
        touch = (np.hypot(*(pos[i] - pos[j]).T) < radius[i] + radius[j]) & (i < n)
        assert sorted(map(tuple, pairs.tolist())) == list(zip(i[touch], j[touch]))
        mass = g["density"] * 4.0 / 3.0 * np.pi * radius ** 3
        mass[n:] = np.inf
        want = [hertz_normal_force(pos[a], pos[b], vel[a], vel[b], radius[a], radius[b],
                                   mass[a], mass[b], g) for a, b in pairs]
        np.testing.assert_allclose(fn, want, rtol=1e-9)
        np.testing.assert_array_equal(z["contacts"], np.bincount(pairs.ravel(),
                                                                 minlength=n + nb)[:n])
        with_base_contacts += bool((pairs[:, 1] >= n).any())
        if z["time"] > 0 and not len(pairs):
            in_flight += 1
            relative = z["vel"] - z["fluid_velocity"]
            assert (np.sum(z["drag"] * relative, axis=1) < 0).all()
            assert (z["drag"][:, 1] > 0).all() and (z["vel"][:, 1] < 0).all()
    assert in_flight >= 1 and with_base_contacts >= 1


def test_status_line_on_a_terminal(tmp_path):
    """On a terminal the run's status line is rewritten in place ('\\r') and ended by a
    newline after its last state, as the CLI always showed it."""
    case = tmp_path / "tiny.toml"
    case.write_text(CASE.format(t_end=0.04, frame_interval=0.01))
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "hybrid.cli", "run", str(case), "--out",
                             str(tmp_path / "res")], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    seen = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:                    # the terminal closes with the process
            break
        if not chunk:
            break
        seen += chunk
    os.close(master)
    assert proc.wait(timeout=TIMEOUT) == 0
    status = seen.decode().partition("\rt = ")[2]           # after "[prepare] ..." lines
    assert "steps/s" in status and "t =  0.040 / 0.04 s" in status
    assert status.count("\n") == 1 and status.endswith("\r\n")  # one line, ended once


def test_library_logs_instead_of_printing(tmp_path, capsys, caplog):
    """run_scene with progress prints nothing: its status lines go to the hybrid.progress
    logger (the CLI shows them)."""
    path = tmp_path / "tiny.toml"
    path.write_text(CASE.format(t_end=0.02, frame_interval=0.01))
    case = casefile.load(path)
    with caplog.at_level("INFO", logger="hybrid.progress"):
        run_scene(case, make_bed(case), show_progress=True)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""
    lines = [r.getMessage() for r in caplog.records if r.name == "hybrid.progress"]
    assert lines and lines[-1].startswith("t =  0.020 / 0.02 s")
