"""The Oseenlet superposition (hybrid.forces.oseenlet), against numbers from outside the code.

* Re -> 0: the Oseenlet tends to eq. 14's Stokeslet (bare) and to the RPY kernel (with the
  finite-size part), both typed here from their formulas, with an error O(k r);
* the exact Oseenlet: divergence-free (central differences, away from the origin); the
  volume flux through any plane normal to the stream is -Q/2, Q = F/(rho U); through a
  sphere the wake cap carries -Q in and the rest (the source-like potential flow) +Q out:
  the wake's momentum deficit rho U Q is the force;
* the wake is one-sided: on the axis behind the grain the Stokeslet's 3d/(4r), in front
  (3d/(4r)) (1 - e^-s)/s, s = 2kr (both worked by hand from the formula);
* the cut-off: every dropped pair is below its stated tolerance against the uncut sum, and
  pairs are dropped;
* two grains through the fluid-velocity source, by hand, lagged and self-consistent (and the
  Reynolds number of the grain's velocity or of its slip, [drag] reynolds_velocity); the
  stored W of the self-consistent solve equal to the sum; the lagged update's contraction on a
  packed column at Re ~ 120 (spectral radius of W < 1, where the Stokes limit's is > 20);
* bad input refused with the field named (exit 2, no traceback).
"""
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import quad

from hybrid.core.case import CaseError, validate
from hybrid.forces import FLUID_VELOCITY_SOURCES, OseenletDisturbance
from hybrid.forces.oseenlet import OseenletOperator, oseenlet_sum, oseenlet_tensor
from hybrid.core.scene import lattice_bed

D = 1e-3                      # m, the paper's grain
NU = 1.08e-3 / 1030.0         # m^2/s, the paper's fluid
E_UP = np.array([0.0, 1.0, 0.0])     # the free stream past a falling grain: its wake is above


def stokeslet(r):
    """Eq. 14 scaled by 3 pi mu d: 3d/(8r) (I + r_hat r_hat)."""
    n = np.linalg.norm(r)
    return 3 * D / (8 * n) * (np.eye(3) + np.outer(r, r) / n ** 2)


def rpy(r):
    """Rotne-Prager-Yamakawa, a = d/2, scaled as eq. 14 (r >= d and r < d forms)."""
    n = np.linalg.norm(r)
    rr = np.outer(r, r) / n ** 2
    if n >= D:
        return 3 * D / (8 * n) * ((1 + D ** 2 / (6 * n ** 2)) * np.eye(3) + (1 - D ** 2 / (2 * n ** 2)) * rr)
    return (1 - 9 * n / (16 * D)) * np.eye(3) + 3 * n / (16 * D) * rr


def field(points, k, rpy_part=False):
    """u = K q (M, 3) for the unit strength q = -e of a falling grain (k = |q|/(2 nu))."""
    return oseenlet_tensor(np.atleast_2d(np.asarray(points, float)), E_UP, k, D, rpy_part) @ -E_UP


@pytest.mark.parametrize("rpy_part,limit", [(False, stokeslet), (True, rpy)])
def test_reynolds_to_zero_gives_the_stokeslet(rpy_part, limit):
    """At points all around the grain (0.5-20 d), the relative error against the Stokes
    kernel falls like k r: below 2 k r, and by ~10 per decade of k."""
    rng = np.random.default_rng(3)
    points = rng.normal(size=(40, 3))
    points *= (D * rng.uniform(0.5, 20, 40) / np.linalg.norm(points, axis=1))[:, None]
    r_max = np.linalg.norm(points, axis=1).max()
    errors = []
    for kr in (1e-1, 1e-2, 1e-3, 1e-4):
        k = kr / r_max
        K = oseenlet_tensor(points, E_UP, k, D, rpy_part)
        err = max(np.abs(K[m] - limit(p)).max() / np.abs(limit(p)).max()
                  for m, p in enumerate(points))
        assert err < 2 * kr, (kr, err)
        errors.append(err)
    assert all(8 < a / b < 12 for a, b in zip(errors, errors[1:])), errors


@pytest.mark.parametrize("kd", [1.0, 60.0])
def test_divergence_free(kd):
    """div (K q) = 0 by central differences (step 1e-4 r) at points 2-30 d away, in the wake
    and out of it, at grain Re = 2 k d = 2 and 120."""
    k = kd / D
    rng = np.random.default_rng(5)
    points = rng.normal(size=(30, 3))
    points[:10] = [0.02, 1.0, 0.01]                       # near the wake axis
    points *= (D * rng.uniform(2, 30, 30) / np.linalg.norm(points, axis=1))[:, None]
    for p in points:
        h = 1e-4 * np.linalg.norm(p)
        div = sum((field(p + h * np.eye(3)[i], k) - field(p - h * np.eye(3)[i], k))[0, i]
                  for i in range(3)) / (2 * h)
        scale = np.linalg.norm(field(p, k)) / np.linalg.norm(p)
        assert abs(div) < 1e-5 * scale, (p / D, div, scale)


def axial(points, k):
    """u . e at points (M, 3) for the falling grain's unit strength."""
    return field(points, k) @ E_UP


@pytest.mark.parametrize("x", [-20 * D, -2 * D, 2 * D, 20 * D])
def test_volume_flux_through_a_plane(x):
    """Through the plane y = x normal to the stream, upstream or down, the flux of u . e is
    -Q/2, Q = F/(rho U) = 3 pi d / (2 k) for the unit strength: divergence-free, and half of
    the potential flow's source goes upstream, the wake takes Q and returns half of it."""
    k = 60.0 / D
    q_flux = 3 * math.pi * D / (2 * k)
    f = lambda rho: 2 * math.pi * rho * axial([[rho, x, 0.0]], k)[0]
    width = math.sqrt(2 * abs(x) / k)                      # the wake's, s = 1
    flux = quad(f, 0, 50 * width, limit=400)[0] + quad(f, 50 * width, np.inf, limit=400)[0]
    assert flux == pytest.approx(-q_flux / 2, rel=1e-4)


def test_wake_and_source_fluxes_balance_on_a_sphere():
    """Far from the grain (k R = 3000), through a sphere of radius R: the wake cap
    (s = kR (1 - cos theta) < 40) carries the volume flux -Q = -F/(rho U) in (the momentum
    deficit rho U Q equals the force), the outer flow a point source's +Q out; of the
    source's flux the cap takes its solid-angle share (1 - cos theta_cap)/2."""
    k = 60.0 / D
    radius = 3000.0 / k
    q_flux = 3 * math.pi * D / (2 * k)

    def radial(theta):
        p = radius * np.array([math.sin(theta), math.cos(theta), 0.0])
        return 2 * math.pi * radius ** 2 * math.sin(theta) * (field(p, k)[0] @ p) / radius

    cap = math.acos(1 - 40 / (k * radius))
    wake = quad(radial, 0, cap, limit=400, points=[cap / 10])[0]
    rest = quad(radial, cap, math.pi, limit=400)[0]
    share = (1 - math.cos(cap)) / 2                     # the source's flux through the cap
    assert wake == pytest.approx(-q_flux * (1 - share), rel=1e-4)
    assert rest == pytest.approx(q_flux * (1 - share), rel=1e-4)
    assert abs(wake + rest) < 1e-6 * q_flux


@pytest.mark.parametrize("kd", [0.5, 60.0])
def test_wake_is_behind_the_grain(kd):
    """On the axis, a distance r behind the falling grain the induced velocity is the
    Stokeslet's 3d/(4r); the same r in front it is (3d/(4r)) (1 - e^-s)/s with s = 2 k r:
    smaller, and the more so the higher the Reynolds number."""
    k = kd / D
    for r in (2 * D, 10 * D, 50 * D):
        behind = field([0.0, r, 0.0], k)[0]
        ahead = field([0.0, -r, 0.0], k)[0]
        s = 2 * k * r
        assert behind == pytest.approx([0.0, -3 * D / (4 * r), 0.0], abs=1e-12)
        assert ahead == pytest.approx([0.0, -3 * D / (4 * r) * (1 - math.exp(-s)) / s, 0.0], abs=1e-12)
        assert np.linalg.norm(behind) > np.linalg.norm(ahead)


def test_cut_off_error_is_below_its_tolerance():
    """One source at a time (fast, slanted, and one slower than the speed floor) over a grid
    of receivers 30 d around it, and through its mirror image: each receiver's difference
    from the uncut sum is a dropped pair's K q, and every one is at most
    tolerance x max(1, speed_floor/|q|) |q| (the strength sets the stream here); pairs are
    dropped (the cut-off does something)."""
    floor = 5e-3
    grid = np.linspace(-0.03, 0.03, 61) + 1.3e-4
    x, y = np.meshgrid(grid, grid + 0.035)
    receivers = np.column_stack([x.ravel(), y.ravel()])
    for q in ([0.0, -0.15], [0.08, -0.12], [-0.3, 0.05], [0.001, -0.002]):
        pos = np.vstack([[0.0, 0.035], receivers])
        strength = np.zeros_like(pos)
        strength[0] = q
        diameter = np.full(len(pos), D)
        for tol in (1e-2, 1e-3):
            for rpy_part in (True, False):
                cut, pairs = oseenlet_sum(pos, diameter, strength, NU, 0.0, "v", rpy_part, tol, floor)
                full, every = oseenlet_sum(pos, diameter, strength, NU, 0.0, "v", rpy_part, 0.0, floor)
                error = np.linalg.norm(cut - full, axis=1).max()
                assert error <= tol * max(np.linalg.norm(q), floor), (q, tol, rpy_part, error)
                assert pairs < 0.8 * every


def test_stored_operator_is_the_sum():
    """The self-consistent solve's W, assembled once an update (OseenletOperator), gives the
    cut-off sum's W q for any strengths q (the kernels fixed by the grains' velocities), real
    sources and mirror images alike."""
    rng = np.random.default_rng(2)
    n = 600
    pos = rng.random((n, 2)) * [0.04, 0.02] + [0.0, 0.004]
    vel = np.column_stack([rng.normal(0, 0.03, n), -0.13 + rng.normal(0, 0.03, n)])
    q = rng.normal(size=(n, 2)) * 0.1
    for tol in (1e-2, 0.0):
        w = OseenletOperator(pos, np.full(n, D), vel, NU, 0.0, "i", True, tol, 5e-3, 60.0)
        summed, pairs = oseenlet_sum(pos, np.full(n, D), q, NU, 0.0, "i", True, tol, 5e-3, vel, 60.0)
        assert np.abs(w.apply(q) - summed).max() < 1e-12 * np.abs(summed).max()
        assert tol == 0 or w.pairs == pairs


def test_two_grains_by_hand():
    """Two grains falling at 0.1 m/s, one 3 d above the other, both in Zone II of Table 6
    (real, not mirrored), no earlier u: the upper one, in the lower one's wake, gets the
    Stokeslet's 3d/(4r) of the slip (bare kernel; with the RPY part minus d^3/(8 r^3)), the
    lower one (3d/(4r)) (1 - e^-s)/s of it, s = 2 k r, k = |v|/(2 nu): by hand here."""
    v = 0.1
    r = 3 * D
    pos = np.array([[0.0, 6 * D], [0.0, 9 * D]])
    vel = np.array([[0.0, -v], [0.0, -v]])
    s = 2 * (v / (2 * NU)) * r
    for kernel, correction in (("oseen", 0.0), ("rpy", D ** 3 / (8 * r ** 3))):
        source = OseenletDisturbance(NU, kernel, solve="lagged", zones="i", cutoff_tolerance=0.0)
        u = source.fluid_velocity(pos, vel, np.full(2, D), np.zeros((2, 2)))
        assert u[1] == pytest.approx([0.0, -v * (3 * D / (4 * r) - correction)], rel=1e-9, abs=1e-15)
        assert u[0] == pytest.approx([0.0, -v * (3 * D / (4 * r) * (1 - math.exp(-s)) / s - correction)],
                                     rel=1e-9, abs=1e-15)
    report = source.report()
    assert report["validity"]["oseen_length"] == pytest.approx(NU / v)
    assert report["validity"]["grain_spacing"] == pytest.approx(r)
    # with u = v/2 held, the strength is v/2; the Reynolds number is the grain's |v|
    # ("particle", eq. 7's convention) or its slip |v|/2 ("relative")
    for velocity, speed in (("particle", v), ("relative", v / 2)):
        source = OseenletDisturbance(NU, "oseen", velocity, "lagged", zones="i", cutoff_tolerance=0.0)
        u = source.fluid_velocity(pos, vel, np.full(2, D), vel / 2)
        s = 2 * (speed / (2 * NU)) * r
        assert u[1, 1] == pytest.approx(-v / 2 * 3 * D / (4 * r), rel=1e-9)
        assert u[0, 1] == pytest.approx(-v / 2 * 3 * D / (4 * r) * (1 - math.exp(-s)) / s, rel=1e-9)
    # self-consistent, (I + W) u = W v with the kernel of v: u_up = A (v - u_low),
    # u_low = B (v - u_up), A and B the two axial kernels above
    s = 2 * (v / (2 * NU)) * r
    a, b = 3 * D / (4 * r), 3 * D / (4 * r) * (1 - math.exp(-s)) / s
    source = OseenletDisturbance(NU, "oseen", zones="i", cutoff_tolerance=0.0, tolerance=1e-12)
    u = source.fluid_velocity(pos, vel, np.full(2, D), np.zeros((2, 2)))
    assert u[1, 1] == pytest.approx(-v * a * (1 - b) / (1 - a * b), rel=1e-9)
    assert u[0, 1] == pytest.approx(-v * b * (1 - a) / (1 - a * b), rel=1e-9)


def test_lagged_update_contracts_on_a_packed_column():
    """The lagged update multiplies its error by -W (the kernel frozen at the slip): on a
    packed hex column of 200 grains (no wall) falling at Re ~ 120 the wake's one-sidedness
    makes the spectral radius of W below 1 (it converges), where the same column at
    Re ~ 0.1 -- the Stokes limit, docs/stokeslet.md's ~32 -- has it above 20."""
    n = 200
    pos = lattice_bed(n, D, 10)
    sep = np.zeros((n, n, 3))
    sep[:, :, :2] = pos[:, None, :] - pos[None, :, :]
    rho = {}
    for speed in (0.13, 1e-4):
        k = oseenlet_tensor(sep.reshape(-1, 3), E_UP, speed / (2 * NU), D, True)
        w = k.reshape(n, n, 3, 3)[:, :, :2, :2].transpose(0, 2, 1, 3).reshape(2 * n, 2 * n)
        rho[speed] = np.abs(np.linalg.eigvals(w)).max()
    assert rho[0.13] < 1.0 < 20.0 < rho[1e-4], rho


def test_case_file_and_bad_input(tmp_path):
    """disturbance = "oseenlet" builds the source from the case; a cut-off tolerance out of
    range, a [disturbance] key it would ignore and a 3D scene are refused naming the field;
    the CLI exits 2 without a traceback."""
    case = validate({"force_model": {"disturbance": "oseenlet"}, "oseenlet": {"cutoff_tolerance": 3e-3}})
    source = FLUID_VELOCITY_SOURCES["oseenlet"].from_case(case)
    assert source.cutoff_tolerance == 3e-3 and source.nu == pytest.approx(NU)
    assert source.reynolds_velocity == "particle" and source.min_reynolds == 60.0
    case = validate({"force_model": {"disturbance": "oseenlet"}, "drag": {"reynolds_velocity": "relative"},
                     "disturbance": {"solve": "lagged"}})
    assert FLUID_VELOCITY_SOURCES["oseenlet"].from_case(case).reynolds_velocity == "relative"
    with pytest.raises(CaseError, match=r"\[oseenlet\] cutoff_tolerance = 0.5.*\[0, 0.25\]"):
        validate({"force_model": {"disturbance": "oseenlet"}, "oseenlet": {"cutoff_tolerance": 0.5}})
    with pytest.raises(CaseError, match=r"\[disturbance\] evaluation = 'fmm' is set.*Remove evaluation"):
        validate({"force_model": {"disturbance": "oseenlet"}, "disturbance": {"evaluation": "fmm"}})
    with pytest.raises(CaseError, match=r"\[drag\] reynolds_velocity = \"relative\".*solve = \"lagged\""):
        validate({"force_model": {"disturbance": "oseenlet"}, "drag": {"reynolds_velocity": "relative"}})
    with pytest.raises(CaseError, match=r"\[scene\] dimension = 3"):
        validate({"force_model": {"disturbance": "oseenlet"}, "scene": {"dimension": 3}})
    path = tmp_path / "case.toml"
    path.write_text('[force_model]\ndisturbance = "oseenlet"\n[disturbance]\nwall = "blake"\n')
    proc = subprocess.run([sys.executable, "-m", "hybrid.cli", "run", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "[disturbance] wall = 'blake'" in proc.stderr and "oseenlet" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_run_with_it_resumes_bit_for_bit(tmp_path):
    """A short run of 40 grains with disturbance = "oseenlet": stopped halfway, checkpointed
    and resumed in a new object it ends bit for bit as the uninterrupted run (clock, counters
    and validity numbers included), and it reports the Oseen length against the spacing."""
    import tomllib

    from hybrid.core.runner import SceneRun, continue_run, run_scene
    from hybrid.core.scene import make_bed
    from scenes import LATTICE_40, SOFT_RUN
    text = (LATTICE_40.format(base_width=0.04) + SOFT_RUN.format(model=4, t_end=0.04)
            + '\n[force_model]\ndisturbance = "oseenlet"\n')
    case = validate(tomllib.loads(text))
    bed = make_bed(case)
    whole = run_scene(case, bed, show_progress=False)
    first = SceneRun(case, bed)
    first.advance(until_step=first.n_end // 2, out_dir=tmp_path)
    first.checkpoint(tmp_path)
    resumed = continue_run(SceneRun.resume(tmp_path), tmp_path, show_progress=False)
    assert np.array_equal(whole.series, resumed.series)
    for key in ("pos", "vel", "fluid_velocity"):
        assert np.array_equal(whole.final[key], resumed.final[key]), key
    report = whole.summary["disturbance"]
    assert report == resumed.summary["disturbance"] | {"seconds": report["seconds"]}
    assert report["updates"] > 10 and report["source"].startswith("oseenlet(self-consistent")
    v = report["validity"]
    assert v["oseen_length"] == pytest.approx(NU / v["slip_median"])
    assert v["spacing_over_oseen_length"] == pytest.approx(v["grain_spacing"] / v["oseen_length"])
