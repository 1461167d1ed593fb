"""The stability predictors against closed forms, and against the boundary measured on small cases.

Reference numbers: the two-sphere eigenvalues of the Oseen and RPY mobilities (written out here);
the hold bound's root of A = g + (1 - g) exp(-D/tau) = -1; the trapezoidal factor (1 - h)/(1 + h);
Stokes drag tau = m*/(3 pi mu d); the material's restitution.  Each run case sits on one side of
a predicted boundary: 20-grain lattices, a few tens of ms.
"""
import math

import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid.cli import main
from hybrid.core.scene import lattice_bed
from hybrid.forces.update_clock import hold_stability_limit
from hybrid.core.stability import (hold_amplification, predict, preflight, spectrum,
                                   trapezoid_factor)
from hybrid.studies.stability_map import FLUNG_FACTOR, contact_map, drag_map, map_case, measure_cell

D = 1.0e-3
FAR_WALL = -1.0e3          # m: mirror terms ~ 3d / (8 * 2 km) ~ 2e-7, below the tolerances here


def pair_eigenvalues(r, kernel):
    """Closed-form eigenvalues of W for two spheres of diameter D at distance r (along the line
    of centres the pair's modes are +-K_par, across it +-K_perp)."""
    if kernel == "oseen":
        k_par, k_perp = 0.75 * D / r, 0.375 * D / r
    elif r >= D:
        k_par = 0.75 * D / r * (1 - D ** 2 / (6 * r ** 2))
        k_perp = 0.375 * D / r * (1 + D ** 2 / (6 * r ** 2))
    else:
        k_par, k_perp = 1 - 3 * r / (8 * D), 1 - 9 * r / (16 * D)
    return k_par, k_perp


@pytest.mark.parametrize("kernel", ["oseen", "rpy"])
@pytest.mark.parametrize("r", [0.6 * D, 1.0 * D, 2.0 * D])
def test_pair_spectrum_matches_two_sphere_closed_form(kernel, r):
    """rho(W) = max(K_par, K_perp) and lambda_min(I + W) = 1 - K_par, to 1e-6: Oseen turns
    indefinite inside 3d/4 (-0.25 at 0.6 d), RPY stays positive (3r/(8d) = 0.225 there)."""
    pos = np.array([[0.0, 0.0], [r, 0.0]])
    spec = spectrum(pos, np.full(2, D), FAR_WALL, "v", kernel)
    k_par, k_perp = pair_eigenvalues(r, kernel)
    assert spec.spectral_radius == pytest.approx(max(k_par, k_perp), abs=1e-6)
    assert spec.lambda_min == pytest.approx(1 - max(k_par, k_perp), abs=1e-6)
    if r < 0.75 * D:
        assert (spec.lambda_min < 0) == (kernel == "oseen")


def test_hold_limit_is_the_root_of_the_hold_amplification():
    """D_max = -tau ln(1 - 2 lambda) is where A = g + (1 - g) exp(-D/tau) reaches -1
    (lambda 0.148: D_max = 0.351 tau, the docs' number); no bound at lambda >= 1/2, none stable
    at lambda <= 0."""
    tau = 1e-3
    d_max = hold_stability_limit(tau, 0.148)
    g = 1 - 1 / 0.148                                   # -5.76
    assert d_max == pytest.approx(tau * math.log((abs(g) + 1) / (abs(g) - 1)), rel=1e-12)
    assert d_max == pytest.approx(0.351 * tau, abs=1e-3 * tau)
    assert hold_amplification(0.148, d_max, tau) == pytest.approx(-1.0, abs=1e-12)
    assert abs(hold_amplification(0.148, 0.9 * d_max, tau)) < 1
    assert abs(hold_amplification(0.148, 1.1 * d_max, tau)) > 1
    assert math.isinf(hold_stability_limit(tau, 0.5)) and hold_stability_limit(tau, -0.1) == 0.0


def lattice_case(spacing, solve, kernel, interval, t_end, model=6, drag_weight=1.0):
    raw = casefile.defaults()
    raw["force_model"]["drag_weight"] = drag_weight
    case = map_case(casefile.validate(raw), model, 20, solve, kernel, interval, 5e-6, t_end, 4 * spacing * D)
    return case, lattice_bed(20, D, 4) * spacing


def test_lagged_update_fails_where_the_spectral_radius_passes_one():
    """A 4 x 5 lattice, Stokes drag (model 6): rho(W) = 1.3 at spacing 4.5 d, 0.76 at 7.5 d.
    The lagged update diverges on the first, runs 100 updates on the second."""
    runs = {}
    for spacing in (4.5, 7.5):
        case, bed = lattice_case(spacing, "lagged", "oseen", 2.5e-4, 0.025)
        rho = predict(case, bed).spectral_radius
        runs[spacing] = rho, measure_cell(case, bed, 6, 0.0)
    (rho_close, close), (rho_far, far) = runs[4.5], runs[7.5]
    assert rho_close > 1.2 and rho_far < 0.8
    assert close["outcome"] == "diverged" and "diverged" in close["message"]
    assert far["outcome"] == "stable"


def test_hold_fails_above_the_predicted_interval_and_not_below():
    """Stokes drag x 75 (tau = m*/(75 x 3 pi mu d) = 2.0 ms, exact: linear drag, constant C_m),
    4 x 5 RPY lattice at 1.3 d (lambda_min(I + W) = 0.261): D_max = -tau ln(1 - 2 lambda).
    Held for 0.7 D_max the grains (1 mm/s noise) fall below 0.1 m/s for 80 ms; held for 1.4 D_max
    the held mode grows and flings them (the map's criterion: over 3x the fastest grain there)."""
    weight = 75.0
    case, bed = lattice_case(1.3, "self-consistent", "rpy", 1e-3, 0.08, drag_weight=weight)
    pred = predict(case, bed)
    volume = math.pi / 6 * D ** 3
    tau = volume * (2400 + 0.5 * 1030) / (weight * 3 * math.pi * 1.08e-3 * D)
    assert pred.tau_min == pytest.approx(tau, rel=1e-12)
    assert 0.2 < pred.lambda_min < 0.3
    assert pred.hold_max == pytest.approx(-tau * math.log(1 - 2 * pred.lambda_min), rel=1e-12)
    outcome = {}
    for factor in (0.7, 1.4):
        held = case.replace({"disturbance": {"interval": factor * pred.hold_max}})
        outcome[factor] = measure_cell(held, bed, 6, 1e-3)
    assert outcome[0.7]["outcome"] == "stable" and outcome[0.7]["max_speed"] < 0.1
    assert outcome[1.4]["max_speed"] > FLUNG_FACTOR * outcome[0.7]["max_speed"]


def test_trapezoidal_drag_factor_matches_its_amplification():
    """One grain under resistance c: per step v - v_terminal is multiplied by (1 - h)/(1 + h)
    (to 1e-9), h = c dt/(2 m*): monotone below h = 1, oscillating beyond, -0.905 at h = 20
    where the exact factor is exp(-40)."""
    rows = drag_map(casefile.validate({}), (0.5, 2.0, 20.0))
    for row in rows:
        assert row["measured_factor"] == pytest.approx(trapezoid_factor(row["h"]), abs=1e-9)
    assert [r["outcome"] for r in rows] == ["monotone", "oscillating", "oscillating"]
    assert rows[2]["measured_factor"] == pytest.approx(-19 / 21, abs=1e-9)


def test_hertz_impact_keeps_restitution_below_the_verlet_limit_and_gains_energy_past_it():
    """A grain hits a fixed base grain at 0.5 m/s: at dt = 0.2 T_R it rebounds with the
    material's 0.5 (to 1 %); past 2/omega at the deepest overlap (1.88 T_R) it leaves faster
    than it came (restitution > 1)."""
    rows = contact_map(casefile.validate({}), (0.2, 2.5), (0.5,))
    assert rows[0]["restitution"] == pytest.approx(0.5, rel=0.01)
    assert rows[0]["dt_over_rayleigh"] < rows[0]["verlet_limit_over_rayleigh"] < 2.5
    assert rows[1]["restitution"] > 1 and rows[1]["outcome"] == "diverged"


def test_preflight_refuses_the_indefinite_solve_and_warns_the_lagged_update():
    """Touching 4 x 5 lattice: Oseen makes I + W indefinite (-0.15) -> the self-consistent
    solve is refused naming [disturbance] kernel and the RPY number; the paper's lagged update
    (rho 6) is warned only; the preset (RPY, self-consistent) passes."""
    case, bed = lattice_case(1.0, "self-consistent", "oseen", 2.5e-4, 0.01)
    (refusal,) = preflight(case, bed)
    assert refusal.severity == "refuse" and refusal.key == "[disturbance] kernel"
    assert refusal.value < 0 and 'kernel = "rpy"' in refusal.message()
    (warning,) = preflight(case.replace({"disturbance": {"solve": "lagged"}}), bed)
    assert warning.severity == "warn" and warning.value > 5
    assert preflight(case.replace({"disturbance": {"solve": "self-consistent", "kernel": "rpy"}}),
                     bed) == []


def test_hybrid_run_refuses_with_the_key_and_exit_2(tmp_path, capsys):
    case_file = tmp_path / "oseen.toml"
    case_file.write_text('[grains]\ncount = 20\n[preparation]\nmethod = "lattice"\n'
                         'container_width = 0.004\n[disturbance]\nkernel = "oseen"\n')
    assert main(["run", str(case_file), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "[disturbance] kernel" in err and 'kernel = "rpy"' in err and "Traceback" not in err


@pytest.mark.parametrize("self_term", ["include", "exclude"])
def test_predictors_read_the_case_solid_fraction_rule(self_term):
    """A 4 x 5 lattice at 12 d: every grain is alone in its 10 d window, so eq. 3 gives
    phi = pi/400 with the self term and 0 without.  The preflight's tau_min = m*/c (model 4:
    C_m = 0.5, the hydrodynamic drag at the terminal velocity) follows the case's rule: c solved
    here from eqs. 6-9 (c w = buoyant weight, Re = rho_f d w / mu, eps = 1 - phi)."""
    from scipy.optimize import brentq
    case, bed = lattice_case(12.0, "self-consistent", "rpy", 2.5e-4, 0.01, model=4)
    case = case.replace({"force_model": {"solid_fraction_self": self_term}})
    phi = math.pi / 400 if self_term == "include" else 0.0
    rho_f, mu, rho_s = 1030.0, 1.08e-3, 2400.0
    weight = (rho_s - rho_f) * math.pi / 6 * D ** 3 * 9.81

    def resistance(w):
        re = rho_f * D * w / mu
        beta = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
        return 0.5 * (0.63 + 4.8 / math.sqrt(re)) * rho_f * math.pi * D ** 2 / 4 * (1 - phi) ** -beta * w

    w = brentq(lambda w: resistance(w) * w - weight, 1e-6, 10.0, xtol=1e-14, rtol=1e-14)
    tau = math.pi / 6 * D ** 3 * (rho_s + 0.5 * rho_f) / resistance(w)
    assert predict(case, bed).tau_min == pytest.approx(tau, rel=1e-9)


def _lattice_result(outcome):
    """A stability-map result by hand: two spacings x two intervals of the 20-grain lattice,
    every cell's outcome ``outcome(solve, spacing, interval)``, rho(W) < 1 and lambda_min > 0
    (nothing predicted to fail), no hold bound inside the intervals."""
    from hybrid.studies.stability_map import KERNELS, SOLVES
    spacings, intervals = (1.5, 3.0), (1e-3, 4e-3)
    scenes = [{"scene": "lattice", "spacing": s,
               **{k: {"spectral_radius": 0.5, "lambda_min": 0.3, "hold_max": None} for k in KERNELS}}
              for s in spacings]
    cells = [{"scene": "lattice", "solve": solve, "kernel": k, "spacing": s, "interval": i,
              "outcome": outcome(solve, s, i), "agrees": outcome(solve, s, i) == "stable"}
             for solve in SOLVES for k in KERNELS for s in spacings for i in intervals]
    return {"cells": cells, "scenes": scenes, "plan": {"intervals": list(intervals)}}


def test_boundaries_say_plainly_that_nothing_failed():
    """Where no cell fails, the report's boundary lines say so in words, not "up to - d"
    (a missing value printed as "-"); a failure at one interval of the larger spacing is
    reported as such, not as every interval failing."""
    from hybrid.studies.stability_map import _boundaries
    calm = _boundaries(_lattice_result(lambda solve, s, i: "stable"))
    assert len(calm) == 4 and not any("- d" in line or "up to" in line for line in calm)
    assert all("predicted (" in line and "at no spacing tried" in line for line in calm)
    assert sum("no interval failed at any spacing tried" in line for line in calm) == 2
    assert sum("no failure at any spacing tried" in line for line in calm) == 2
    one = _boundaries(_lattice_result(
        lambda solve, s, i: "diverged" if (s, i) == (3.0, 4e-3) else "stable"))
    sc = [line for line in one if "self-consistent" in line]
    assert all("no spacing tried fails at every interval" in line for line in sc)
    assert all("3 d: stable to 1 ms, diverged from 4 ms, no D_max predicted" in line for line in sc)
    lag = [line for line in one if "lagged" in line]
    assert all("a failure at spacings up to 3 d" in line for line in lag)


def _full_map_result():
    """A stability_map result by hand shaped like the docs' (11 spacings x 6 intervals, both
    solves and kernels, the case's bed, the drag and contact sweeps): the lagged update
    diverges above phi 0.01, the self-consistent solve fails above 0.6, the hold bound
    is inside the intervals at the densest lattices."""
    from hybrid.studies.stability_map import KERNELS, MAP_INTERVALS, MAP_SPACINGS, SOLVES
    phi = {s: 0.9069 / s ** 2 for s in MAP_SPACINGS}
    scenes = [{"scene": "lattice", "spacing": s, "solid_fraction": phi[s],
               **{k: {"spectral_radius": 100 * phi[s], "lambda_min": 0.6 - phi[s],
                      "hold_max": 2e-3 / phi[s] if phi[s] > 0.3 else None} for k in KERNELS}}
              for s in MAP_SPACINGS]

    def outcome(solve, s, i):
        if solve == "lagged":
            return "diverged" if phi[s] > 0.012 else "stable"
        return "diverged" if phi[s] > 0.6 else "stable"
    cells = [{"scene": "lattice", "solve": solve, "kernel": k, "spacing": s, "interval": i,
              "solid_fraction": phi[s], "outcome": outcome(solve, s, i), "agrees": True}
             for solve in SOLVES for k in KERNELS for s in MAP_SPACINGS for i in MAP_INTERVALS]
    cells += [{"scene": "bed", "solve": "self-consistent", "kernel": k, "dt": 1e-5,
               "interval": i, "solid_fraction": 0.55, "outcome": "stable", "agrees": True,
               "hold_max": 3e-4} for k in KERNELS for i in (1e-4, 2.5e-4)]
    drag = [{"h": h, "measured_factor": (1 - h) / (1 + h)} for h in (0.1, 0.5, 1, 2, 5, 20, 100)]
    contacts = [{"speed": v, "dt_over_rayleigh": x, "restitution": 0.5 * (1 + v * x ** 2),
                 "verlet_limit_over_rayleigh": 2.0 - v / 2, "target": 0.5}
                for v in (0.1, 0.5, 1.7) for x in (0.1, 0.3, 0.5, 1.0, 1.5, 2.0, 3.0)]
    return {"model": 4, "cells": cells, "scenes": scenes, "drag": drag, "contacts": contacts,
            "plan": {"intervals": list(MAP_INTERVALS), "duration": 0.04}}


def test_stability_figure_legends_cover_no_data():
    """stability.png: no legend covers a measured cell or point of any panel (before, the
    legends inside the maps hid their lowest rows), and the maps' shared legend names every
    marker they use."""
    from hybrid.studies.stability_map import stability_figure
    fig = stability_figure(_full_map_result())
    renderer = fig.canvas.get_renderer()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
    boxes = [legend.get_window_extent(renderer) for legend in legends]
    points = 0
    for ax in fig.axes:
        xy = [c.get_offsets() for c in ax.collections if len(c.get_offsets())]
        xy += [line.get_xydata() for line in ax.lines if line.get_marker() not in ("None", "")]
        for pixel in ax.transData.transform(np.concatenate(xy)):
            points += 1
            assert not any(b.contains(*pixel) for b in boxes), pixel
    assert points > 4 * 66
    names = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"measured stable", "measured diverged", "the case's bed (diamond: stable)",
            "predicted hold bound D_max"} <= names
