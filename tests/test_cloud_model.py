"""The cloud as one entraining thermal (hybrid.core.cloud_model) against its exact laws.

From rest the thermal's momentum is exactly P = B t, and its radius obeys the implicit law

    (rho_p - rho_f) V_g (r - r0) + (1 + k) rho_f c (r^(D+1) - r0^(D+1)) / (D + 1) = alpha B t^2 / 2

(integrate (m + k rho_f V) dr / alpha = B t dt): it is solved here by brentq, independently of
the integrator.  Far from the source it tends to the self-similar thermal of Morton, Taylor &
Turner 1956: r = alpha z from the virtual origin, r ∝ t^(2/(D+1)) (3D: z ∝ t^1/2, w ∝ t^-1/2 ∝
1/z; the 2D line thermal: z ∝ t^2/3, w ∝ t^-1/3 ∝ z^-1/2) with the prefactor
w = sqrt(2 B / ((D+1) alpha (1+k) rho_f c)) r^((1-D)/2).  alpha = 0 is a rigid blob in free fall
with added mass, a = (rho_p - rho_f) g / (rho_p + k rho_f) for a solid one.  The grains' settling
speed after rain-out is the drag law's terminal speed (eqs. 6-9 written out here, as in
tests/test_advise.py).
"""
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from hybrid.core import case as casefile
from hybrid.studies.advise import zeroth_fidelity
from hybrid.cli import main
from hybrid.core.cloud_model import (CLOUD_MODELS, ENTRAINMENT_RANGE, EntrainingThermal, cloud_model,
                                     predict, radius_90_fraction)
from hybrid.core.scene import load_or_prepare_bed

from scenes import hydrodynamic_terminal_speed

RHO_P, RHO_F, G, MU, D = 2400.0, 1030.0, 9.81, 1.08e-3, 1.0e-3


def shape(dim):
    return 4.0 * math.pi / 3.0 if dim == 3 else math.pi


def thermal(dim, alpha=0.25, k=0.5, height0=1.0e3, fraction0=0.5, r0=0.01, settling=None):
    """A thermal of radius r0 holding grains at solid fraction fraction0, high above the base."""
    vg = fraction0 * shape(dim) * r0 ** dim
    return EntrainingThermal(dim, vg, RHO_P, RHO_F, G, r0, height0, alpha, k, MU, settling)


def exact_radius(m: EntrainingThermal, t: float) -> float:
    """r(t) from the implicit law (module docstring), by brentq."""
    dim, c, alpha = m.dimension, shape(m.dimension), m.entrainment
    excess = (RHO_P - RHO_F) * m.grain_volume
    b = (RHO_P - RHO_F) * G * m.grain_volume

    def law(r):
        return (excess * (r - m.radius0) + (1 + m.added_mass_coefficient) * RHO_F * c
                * (r ** (dim + 1) - m.radius0 ** (dim + 1)) / (dim + 1) - alpha * b * t * t / 2)
    return brentq(law, m.radius0, 1e4, xtol=1e-15, rtol=1e-14)


@pytest.mark.parametrize("dim,k", [(3, 0.5), (2, 1.0), (3, 0.0)])
def test_radius_follows_the_exact_implicit_law_and_the_centre_r_over_alpha(dim, k):
    """From rest, non-Boussinesq (the start at solid fraction 0.5): the integrated radius is
    the implicit law's root at every step, the centre's fall (r - r0) / alpha, w = B t /
    (m + k rho_f V)."""
    m = thermal(dim, k=k, height0=0.3)
    res = m.solve(trajectory=True)
    tr = {key: np.array(v) for key, v in res.trajectory.items()}
    assert len(tr["t"]) > 20
    for t, s, r, w in zip(tr["t"][1:], tr["s"][1:], tr["r"][1:], tr["w"][1:]):
        r_exact = exact_radius(m, t)
        assert r == pytest.approx(r_exact, rel=1e-6)
        assert s == pytest.approx((r_exact - m.radius0) / m.entrainment, rel=1e-5)
        inertia = (RHO_P - RHO_F) * m.grain_volume + (1 + k) * RHO_F * shape(dim) * r_exact ** dim
        assert w == pytest.approx((RHO_P - RHO_F) * G * m.grain_volume * t / inertia, rel=1e-5)
    # T1: the front (centre minus radius) at the base, r = r0 + alpha s there
    s1 = (m.height0 - m.radius0) / (1 + m.entrainment)
    assert res.radius == pytest.approx(m.radius0 + m.entrainment * s1, rel=1e-7)
    assert exact_radius(m, res.t1) == pytest.approx(res.radius, rel=1e-6)


@pytest.mark.parametrize("dim", [3, 2])
def test_far_from_the_source_the_self_similar_thermal(dim):
    """Far from the source (r ~ 300 r0): d ln r / d ln t = 2 / (D + 1) (3D: z ∝ t^1/2; 2D line
    thermal: z ∝ t^2/3); d ln w / d ln z = -(D - 1)/2 (3D: w ∝ 1/z, 2D: w ∝ z^-1/2) with z from
    the virtual origin (r = alpha z); the prefactor w r^((D-1)/2) = sqrt(2 B / ((D+1) alpha
    (1+k) rho_f c))."""
    alpha, k = 0.25, 0.5
    m = thermal(dim, alpha=alpha, k=k, r0=1e-3, height0=1e3)
    tr = {key: np.array(v) for key, v in m.solve(trajectory=True).trajectory.items()}
    late = tr["r"] > 300 * m.radius0
    assert late.sum() > 5
    t, r, w = tr["t"][late], tr["r"][late], tr["w"][late]
    z = r / alpha                                      # from the virtual origin
    slope_r = np.polyfit(np.log(t), np.log(r), 1)[0]
    slope_w = np.polyfit(np.log(z), np.log(w), 1)[0]
    assert slope_r == pytest.approx(2.0 / (dim + 1), abs=2e-3)
    assert slope_w == pytest.approx(-(dim - 1) / 2.0, abs=2e-3)
    b = (RHO_P - RHO_F) * G * m.grain_volume
    prefactor = math.sqrt(2 * b / ((dim + 1) * alpha * (1 + k) * RHO_F * shape(dim)))
    assert w[-1] * r[-1] ** ((dim - 1) / 2) == pytest.approx(prefactor, rel=2e-3)


@pytest.mark.parametrize("dim,k", [(3, 0.5), (2, 1.0)])
def test_no_entrainment_is_free_fall_with_added_mass(dim, k):
    """alpha = 0 and a solid blob (V = V_g): uniform acceleration (rho_p - rho_f) g / (rho_p +
    k rho_f) (hand value in 3D: 1370 x 9.81 / 2915 = 4.6105 m/s^2), T1 = sqrt(2 h / a) for the
    front's height h, the radius unchanged; the grains' settling table is never reached (w
    only grows)."""
    a = (RHO_P - RHO_F) * G / (RHO_P + k * RHO_F)
    if dim == 3:
        assert a == pytest.approx(4.6105, rel=1e-4)
    table = (np.array([0.0, 1.0]), np.array([0.13, 0.13]))
    m = thermal(dim, alpha=0.0, k=k, fraction0=1.0, height0=0.11, settling=table)
    res = m.solve(trajectory=True)
    h = m.height0 - m.radius0
    assert res.t1 == pytest.approx(math.sqrt(2 * h / a), rel=1e-7)
    assert res.radius == m.radius0 and res.regime == "thermal"
    tr = res.trajectory
    assert tr["w"][-1] == pytest.approx(a * tr["t"][-1], rel=1e-7)


def fallout_exact(m: EntrainingThermal, ws: float) -> tuple[float, float, float]:
    """Independent fallout: the second root of w(t) = ws (after the peak), w = B t / inertia
    of the implicit law's r(t); (t_f, s_f, r_f)."""
    b = (RHO_P - RHO_F) * G * m.grain_volume

    def w(t):
        r = exact_radius(m, t)
        k, dim = m.added_mass_coefficient, m.dimension
        return b * t / ((RHO_P - RHO_F) * m.grain_volume + (1 + k) * RHO_F * shape(dim) * r ** dim)
    ts = np.geomspace(1e-4, 100.0, 400)
    ws_path = np.array([w(t) for t in ts])
    peak = int(np.argmax(ws_path))
    after = np.nonzero(ws_path[peak:] < ws)[0][0] + peak
    tf = brentq(lambda t: w(t) - ws, ts[after - 1], ts[after], xtol=1e-14)
    rf = exact_radius(m, tf)
    return tf, (rf - m.radius0) / m.entrainment, rf


def test_rain_out_then_the_grains_fall_at_their_settling_speed():
    """A thermal that slows to its grains' settling speed 0.1 m/s (a constant table) 0.9 m
    above the base rains out there (the independent root) and its front then falls at 0.1 m/s:
    T1 = t_f + (front left) / 0.1."""
    ws = 0.1
    m = thermal(3, height0=1.0, settling=(np.array([0.0, 1.0]), np.array([ws, ws])))
    res = m.solve()
    tf, sf, rf = fallout_exact(m, ws)
    assert res.regime == "rain-out" and res.peak_speed > ws
    assert res.fallout_time == pytest.approx(tf, rel=1e-6)
    assert res.fallout_depth == pytest.approx(sf, rel=1e-5)
    assert res.radius == pytest.approx(rf, rel=1e-6)
    assert res.t1 == pytest.approx(tf + (m.height0 - m.radius0 - sf - rf) / ws, rel=1e-6)
    assert res.radius_90 == pytest.approx(math.sqrt(1 - 0.1 ** (2 / 3)) * res.radius, rel=1e-12)
    slow = replace(m, settling=(np.array([0.0, 1.0]), np.array([10.0, 10.0])))
    assert slow.solve().regime == "never-thermal"      # the grains outrun the cloud at once


def test_radius_90_of_a_uniform_disc_projected_on_its_diameter():
    """2D: the fraction of a uniform disc within |x| < x r is (2/pi)(asin x + x sqrt(1-x^2)):
    0.9 at the fraction returned."""
    x = radius_90_fraction(2)
    assert 2 / math.pi * (math.asin(x) + x * math.sqrt(1 - x * x)) == pytest.approx(0.9, abs=1e-12)


# -- from a case ---------------------------------------------------------------------------------
LATTICE_3D = """
[grains]
count = 600
[scene]
dimension = 3
release_height = {height}
base_width = 0.1
[preparation]
method = "lattice"
[run]
model = {model}
"""


@pytest.fixture(scope="module")
def lattice(tmp_path_factory):
    """A 600-grain 3D lattice column (6 fcc layers of 10 x 10), released 0.5 m up: its case
    file, case and bed."""
    folder = tmp_path_factory.mktemp("cloud")
    path = folder / "lattice3d.toml"
    path.write_text(LATTICE_3D.format(height=0.5, model=4))
    case = casefile.load(path)
    return path, case, load_or_prepare_bed(case, folder)


def test_from_case_the_bed_bulk_as_a_sphere_and_the_drag_laws_settling_speed(lattice):
    """The sphere of the bed's bulk volume (extent in x, y, z edge to edge), centred at the
    bed's centroid, B = (rho_p - rho_f) g N pi d^3 / 6, k = 1/2; released 0.5 m up it rains
    out, and the grains' speed is eqs. 6-9's terminal speed at the cloud's solid fraction then
    (independent root); the alpha range brackets alpha = 0.25."""
    _, case, bed = lattice
    m = cloud_model(case, bed)
    bulk = np.prod(np.ptp(bed, axis=0) + D)
    assert m.radius0 == pytest.approx((3 * bulk / (4 * math.pi)) ** (1 / 3), rel=1e-12)
    centroid = 0.5 + bed[:, 1].mean() - (bed[:, 1].min() - D / 2)
    assert m.height0 == pytest.approx(centroid, rel=1e-12)
    assert m.buoyancy == pytest.approx((RHO_P - RHO_F) * G * 600 * math.pi / 6 * D ** 3, rel=1e-12)
    assert m.added_mass_coefficient == 0.5 and m.entrainment == 0.25
    res = m.solve()
    assert res.regime == "rain-out"
    phi = m.grain_volume / (4 / 3 * math.pi * res.radius ** 3)
    assert res.settling_speed == pytest.approx(hydrodynamic_terminal_speed(phi), rel=1e-4)
    pred = predict(case, bed)
    assert pred["T1"] == pytest.approx(res.t1, rel=1e-9)
    assert set(pred["range"]) == {f"{a:g}" for a in ENTRAINMENT_RANGE}
    assert pred["lone_settling_speed"] == pytest.approx(hydrodynamic_terminal_speed(0.0), rel=1e-6)
    assert pred["cost_ms"] < 1000.0


def test_a_bad_coefficient_is_refused_naming_the_field(tmp_path, capsys):
    """entrainment outside [0, 1) or an unknown added_mass: a CaseError naming the key and
    the range (exit 2 from hybrid cloud, no traceback); a thermal built with alpha < 0 is
    refused where it is constructed."""
    for bad, needle in (("entrainment = 1.5", "[cloud_model] entrainment = 1.5 is out of range"),
                        ("entrainment = -0.1", "in [0, 1)"),
                        ('added_mass = "virtual"', "'potential', 'none'")):
        path = tmp_path / "bad.toml"
        path.write_text(LATTICE_3D.format(height=0.1, model=4) + f"[cloud_model]\n{bad}\n")
        with pytest.raises(casefile.CaseError, match=None) as err:
            casefile.load(path)
        assert needle in str(err.value)
        assert main(["cloud", str(path), "--out", str(tmp_path / "out")]) == 2
        assert needle in capsys.readouterr().err
    with pytest.raises(ValueError, match="entrainment alpha = -0.1"):
        thermal(3, alpha=-0.1)
    with pytest.raises(ValueError, match="added_mass_coefficient"):
        thermal(3, k=-1.0)


def test_a_cloud_model_is_one_registration(lattice):
    """A model registered in CLOUD_MODELS (here only) is a valid [cloud_model] model and is
    what cloud_model() builds; unregistered, the case is refused naming the registered ones."""
    _, case, bed = lattice

    @CLOUD_MODELS.register("rigid")
    class Rigid(EntrainingThermal):
        @classmethod
        def from_case(cls, case, bed, entrainment=None):
            return replace(EntrainingThermal.from_case(case, bed), entrainment=0.0)
    try:
        rigid = case.replace({"cloud_model": {"model": "rigid"}})
        assert cloud_model(rigid, bed).entrainment == 0.0
    finally:
        CLOUD_MODELS.unregister("rigid")
    with pytest.raises(casefile.CaseError, match="'thermal'"):
        case.replace({"cloud_model": {"model": "rigid"}})


def test_hybrid_cloud_writes_its_summary_and_refuses_no_cloud(lattice, tmp_path, capsys):
    """hybrid cloud: exit 0, T1 and the radius printed beside the experiment's, summary.json
    holding the library's numbers; a second run needs --overwrite; a single grain is refused
    (exit 2)."""
    path, case, bed = lattice
    out = tmp_path / "cloud"
    assert main(["cloud", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "experiment (paper sect. 4)" in text and "0.470 s" in text and "38-42 mm" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["T1"] == pytest.approx(predict(case, bed)["T1"], rel=1e-9)
    assert summary["radius_all"] == pytest.approx(summary["result"]["radius"], rel=1e-12)
    assert summary["experiment"] == {"T1": 0.47, "radius_all": [0.038, 0.042],
                                     "radius_90": [0.032, 0.036]}
    assert main(["cloud", str(path), "--out", str(out)]) == 2
    assert main(["cloud", str(path), "--out", str(out), "--overwrite"]) == 0
    single = tmp_path / "single.toml"
    single.write_text(LATTICE_3D.format(height=0.1, model=4).replace("count = 600", "count = 1"))
    capsys.readouterr()
    assert main(["cloud", str(single), "--out", str(tmp_path / "s")]) == 2
    assert "a single grain is no cloud" in capsys.readouterr().err


def test_advise_zeroth_fidelity_states_the_finite_re_entrainment_where_re_is_high(lattice):
    """The advice's cheapest rung is the cloud model's prediction (the same numbers); in water
    (grain Re ~ 120) it says it includes the finite-Re entrainment the Stokeslet models lack;
    in a 2 Pa s fluid (grain Re ~ 1e-3) it does not; a single grain has no cloud."""
    path, case, bed = lattice
    rung = zeroth_fidelity(case, bed)
    assert rung["available"] and rung["T1"] == pytest.approx(predict(case, bed)["T1"], rel=1e-9)
    assert rung["finite_reynolds"] and rung["valid"]
    assert "Stokeslet superposition (models 4, 6) lacks" in rung["note"]
    assert rung["grain_reynolds"] == pytest.approx(
        RHO_F * D * hydrodynamic_terminal_speed(0.0) / MU, rel=1e-6)
    viscous = casefile.load(path)
    viscous = viscous.replace({"fluid": {"viscosity": 2.0}, "drag": {"cd_form": "dallavalle"}})
    slow = zeroth_fidelity(viscous, bed)
    assert slow["available"] and not slow["finite_reynolds"] and not slow["valid"]
    assert "Stokeslet" not in slow["note"] and "outside its validity" in slow["note"]
    viscous = viscous.replace({"grains": {"count": 1}})
    assert zeroth_fidelity(viscous, bed[:1])["available"] is False


def test_a_body_starting_at_the_base_lands_at_once():
    """A centre below its own radius (a bed wider than high): T1 = 0, the start's radius."""
    res = thermal(3, height0=0.005, r0=0.01).solve()
    assert res.regime == "at-base" and res.t1 == 0.0 and res.radius == 0.01


def test_advise_3d_reports_the_zeroth_rung_beside_its_unchanged_dimension_advice(lattice):
    """hybrid advise on a 3D case: the dimension advice as before, and the cloud model's T1
    and radius under "zeroth fidelity" in the text and advice.md (600 grains: the cost model,
    no pilots)."""
    from hybrid.studies.advise import advise_3d
    from hybrid.studies.advise_report import markdown, text
    _, case, bed = lattice
    advice = advise_3d(case, bed, 0.05)
    assert set(advice) == {"tolerance", "configuration", "dimension", "cloud_model",
                           "wall_seconds"}
    t1 = predict(case, bed)["T1"]
    assert advice["cloud_model"]["T1"] == pytest.approx(t1, rel=1e-9)
    report = text(advice)
    assert "zeroth fidelity" in report and f"T1 {t1:.3f} s" in report
    assert report.index("dimension (2D against 3D)") < report.index("zeroth fidelity")
    assert "## Zeroth fidelity: the cloud model" in markdown(advice)
