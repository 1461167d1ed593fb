"""The 3D scene through real ``hybrid run`` processes, as a user runs it (issue 10 item 1).

* a lone sphere released in 3D with model 5 follows the closed-form Stokes fall
  y(t) = y0 - v_t (t - tau (1 - exp(-t / tau))), v_t = (m - m_f) g / (3 pi mu d), tau = m / (3 pi mu d),
  until it nears the base;
* a 40-grain 3D bed with the fullest model (4: Di Felice drag, added mass, Stokeslets with
  their mirror images) settles on the square base: the files hold (n, 3) states, every grain
  rests on the base patch, and the summary's radii are the top-view circles about the pile's
  centroid, recomputed here from final_state.npz;
* a real SIGINT mid-run (at a fixed simulated time) and ``--resume`` end bit for bit as the uninterrupted run;
* the Stokes reference fluid, which is 2D, is refused for a 3D scene (exit 2, no traceback).
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from hybrid.cli import EXIT_INTERRUPTED, EXIT_USER_ERROR
from scenes import SOFT_RUN
from subprocesses import signalled

RHO, D, RHO_F, MU, G = 2400.0, 1.0e-3, 1030.0, 1.08e-3, 9.81
#: 40 grains on an fcc lattice in a 5 mm square container (no pour: one bed for every seed),
#: 1 cm above a 20 mm square base patch of 2 mm grains (11 x 11)
BED_3D = """
[grains]
count = {count}
youngs_modulus = 3.0e5
[scene]
dimension = 3
release_height = {release}
base_width = 0.02
[preparation]
method = "lattice"
container_width = 0.005
""" + SOFT_RUN
#: generous (s): the machine may be loaded (3D kernels compile on the first run)
TIMEOUT = 600


def hybrid(*args, cwd):
    return subprocess.run([sys.executable, "-m", "hybrid.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=TIMEOUT)


def test_lone_sphere_falls_as_stokes_in_3d(tmp_path):
    (tmp_path / "one.toml").write_text(BED_3D.format(count=1, release=0.05, model=5, t_end=0.12))
    run = hybrid("run", "one.toml", "--quiet", "--out", "out", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    s = np.genfromtxt(tmp_path / "out" / "series.csv", delimiter=",", names=True)
    m, m_f, c = (RHO * math.pi * D ** 3 / 6, RHO_F * math.pi * D ** 3 / 6, 3 * math.pi * MU * D)
    v_t, tau = (m - m_f) * G / c, m / c
    t = s["time"]
    fall = v_t * (t - tau * (1 - np.exp(-t / tau)))
    y0 = s["mean_y"][0]
    free = y0 - fall > 5 * D                              # well above the base
    assert free.sum() > 20
    assert np.allclose(s["mean_y"][free], y0 - fall[free], rtol=0, atol=2e-3 * fall[free].max())
    assert np.allclose(-s["mean_vy"][free][1:], v_t * (1 - np.exp(-t[free][1:] / tau)),
                       rtol=2e-3)


@pytest.fixture(scope="module")
def pile(tmp_path_factory):
    """An uninterrupted model-4 run of the 40-grain 3D bed to t_end."""
    root = tmp_path_factory.mktemp("run3d")
    (root / "bed.toml").write_text(BED_3D.format(count=40, release=0.01, model=4, t_end=0.5))
    run = hybrid("run", "bed.toml", "--quiet", "--out", "whole", cwd=root)
    return root, run


def test_3d_pile_rests_on_the_base_and_its_radii_are_top_view_circles(pile):
    root, run = pile
    assert run.returncode == 0, run.stderr
    summary = json.loads((root / "whole" / "summary.json").read_text())
    with np.load(root / "whole" / "final_state.npz") as z:
        pos, vel, omega, base = z["pos"], z["vel"], z["omega"], z["base_pos"]
    assert pos.shape == (40, 3) and vel.shape == (40, 3) and omega.shape == (40, 3)
    assert base.shape == (121, 3) and np.allclose(base[:, 1], -D)   # tops at y = 0
    assert summary["status"] == "settled", summary["message"]
    # no lower than in a hole of the square base lattice: a grain touching four base grains
    # (centres 2 mm apart, 1 mm below y = 0) has its centre sqrt(1.5^2 - 2) - 1 = -0.5 mm,
    # less its Hertz overlap (~1 % of d for this soft material)
    assert np.all(pos[:, 1] > -0.5 * D - 0.02 * D) and np.all(pos[:, 1] < 10 * D)
    assert np.all(np.abs(pos[:, [0, 2]]) < 0.01)                            # on the patch
    centre = pos[:, [0, 2]].mean(axis=0)
    dist = np.sort(np.hypot(*(pos[:, [0, 2]] - centre).T))
    assert summary["pile_centre"] == pytest.approx(centre.tolist(), abs=1e-12)
    assert summary["radius_all"] == pytest.approx(dist[-1], rel=1e-12)
    assert summary["radius_90"] == pytest.approx(dist[math.ceil(0.9 * 40) - 1], rel=1e-12)
    assert "top-view" in summary["radii_measure"]
    assert (root / "whole" / "top_view.png").stat().st_size > 0
    assert summary["T1"] > 0


def interrupt_and_resume(root, case, whole, cut, at=0.06):
    """Run ``case`` in ``root`` into ``cut``, SIGINT it at ``at`` s of simulated time (mid-fall:
    the grains reach the base at ~0.1 s; tests/signal_child.py), resume it, and assert that
    it ends as the uninterrupted run in ``whole``, bit for bit."""
    proc = signalled("SIGINT", at, "run", case, "--out", cut, cwd=root)
    _, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "Traceback" not in err
    stopped = json.loads((root / cut / "summary.json").read_text())["simulated_time"]
    assert at <= stopped < at + 4.0e-3 + 1e-9            # the next output boundary (4 ms)
    resumed = hybrid("run", "--resume", cut, "--quiet", cwd=root)
    assert resumed.returncode == 0, resumed.stderr
    a, b = root / whole, root / cut
    assert (a / "series.csv").read_bytes() == (b / "series.csv").read_bytes()
    with np.load(a / "final_state.npz") as za, np.load(b / "final_state.npz") as zb:
        assert set(za.files) == set(zb.files)
        for k in za.files:
            assert np.array_equal(za[k], zb[k]), k


def test_3d_run_resumes_bit_for_bit_after_a_real_sigint(pile):
    root, _ = pile
    interrupt_and_resume(root, "bed.toml", "whole", "cut")


def test_3d_run_through_the_single_precision_sum_resumes_bit_for_bit(tmp_path):
    """Model 4 with the matrix-free single-precision sum (the 3D experiment's path above 1000
    grains, forced here on 40): the products went through it, its measured error is within
    SINGLE_SUM_ERROR, and a real SIGINT and --resume end bit for bit."""
    from hybrid.forces.disturbance import SINGLE_SUM_ERROR
    (tmp_path / "single.toml").write_text(
        BED_3D.format(count=40, release=0.01, model=4, t_end=0.3)
        + '\n[disturbance]\nevaluation = "single"\n')
    run = hybrid("run", "single.toml", "--quiet", "--out", "whole", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    dist = json.loads((tmp_path / "whole" / "summary.json").read_text())["disturbance"]
    # products with no source (every grain low in zone III once the pile rests) are zero
    # without a sum; all others went through the single-precision one
    assert dist["evaluation"] == "single" and 0 < dist["single_products"] <= dist["matvecs"]
    assert 0 < dist["single_error_max"] < SINGLE_SUM_ERROR
    interrupt_and_resume(tmp_path, "single.toml", "whole", "cut")


def test_stokes_reference_fluid_is_refused_for_a_3d_scene(tmp_path):
    """The Stokes/Brinkman reference is 2D; in 3D --fluid reference runs the Navier-Stokes
    one (tests/test_ns_coupling.py), and asking for Stokes is a user error."""
    (tmp_path / "bed.toml").write_text(BED_3D.format(count=40, release=0.01, model=4, t_end=0.5)
                                       + '[reference]\nphysics = "stokes"\n')
    run = hybrid("run", "bed.toml", "--fluid", "reference", "--out", "ref", cwd=tmp_path)
    assert run.returncode == EXIT_USER_ERROR and "Traceback" not in run.stderr
    assert '[reference] physics = "stokes"' in run.stderr and "2D only" in run.stderr
    assert not (tmp_path / "ref").exists()
