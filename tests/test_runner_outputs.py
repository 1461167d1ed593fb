"""The whole pipeline (case -> scene -> run_scene) for one grain released above the base.

Independent numbers: the time T1 at which the grain, released from rest with its bottom
h = release_height above the base tops, first touches a base grain, from integrating
(m + C_m m_f) dv/dt = (m - m_f) g - F_drag(v) here with solve_ivp; and the series columns
recomputed from the final state.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hybrid.core import case as casefile
from hybrid.core.runner import run_scene
from hybrid.core.scene import make_bed

RHO, D, RHO_F, MU, G, H = 2400.0, 1e-3, 1030.0, 1.08e-3, 9.81, 0.02
M, M_F = RHO * math.pi * D ** 3 / 6, RHO_F * math.pi * D ** 3 / 6
DT = 5e-5


def one_grain_case(model):
    return casefile.validate({
        "grains": {"count": 1, "youngs_modulus": 3e5},          # soft: dt = 50 us is allowed
        "scene": {"release_height": H, "base_width": 0.02},
        "preparation": {"method": "lattice"},
        "run": {"model": model, "dt": DT, "t_end": 0.4, "coupling_steps": 1,
                "output_interval": 1e-3},
    })


def drag(v, model):
    if model == 5:
        return 3 * math.pi * MU * D * v
    re = max(RHO_F * D * v / MU, 1e-3)
    beta = 3.7 - 0.65 * math.exp(-0.5 * (1.5 - math.log10(re)) ** 2)
    cd = 0.63 + 4.8 / math.sqrt(re)
    return 0.5 * cd * RHO_F * math.pi * D ** 2 / 4 * (1 - math.pi / 400) ** (-beta) * v * v


def fall_time(model):
    """Time to fall H from rest, by solve_ivp on the force balance (downward positive)."""
    m_star = M + (0.5 * M_F if model == 2 else 0.0)

    def rhs(_t, s):
        return [s[1], ((M - M_F) * G - drag(s[1], model)) / m_star]

    def landed(_t, s):
        return s[0] - H
    landed.terminal = True
    sol = solve_ivp(rhs, (0, 2), [0.0, 0.0], events=landed, rtol=1e-11, atol=1e-14)
    return sol.t_events[0][0], sol.y_events[0][0][1]


@pytest.mark.parametrize("model", [1, 2, 5])
def test_first_contact_time_of_a_single_grain(model):
    """T1 of the run = the integrated fall time to within 2 steps (the contact starts within
    one step of overlap and is observed at the next step): |dT1| <= 1e-4 s on T1 ~ 0.1-0.2 s."""
    case = one_grain_case(model)
    res = run_scene(case, make_bed(case), model=model, t_end=0.4, show_progress=False)
    t1, v1 = fall_time(model)
    assert res.summary["T1"] == pytest.approx(t1, abs=2 * DT)
    s = res.series
    # the last sample before contact: speed from the same ODE within the step resolution
    pre = s[s[:, 0] < t1 - 2 * DT][-1]
    m_star = M + (0.5 * M_F if model == 2 else 0.0)
    sol = solve_ivp(lambda _t, v: [((M - M_F) * G - drag(v[0], model)) / m_star], (0, pre[0]),
                    [0.0], rtol=1e-11, atol=1e-14)
    assert -pre[3] == pytest.approx(sol.y[0, -1], rel=1e-4)


def test_series_columns_match_final_state():
    """The last series row equals xrange, mean y, mean v_y, max/min y, kinetic energy and max
    speed recomputed from the final state of the mobile grains (lattice of 12, short run); the
    first row has the lowest grain's bottom exactly release_height above the base tops (y = 0)."""
    case = casefile.validate({
        "grains": {"count": 12, "youngs_modulus": 3e5},
        "scene": {"release_height": 0.004, "base_width": 0.03},
        "preparation": {"method": "lattice", "container_width": 0.004},
        "run": {"model": 1, "dt": DT, "t_end": 0.06, "output_interval": 1e-3},
    })
    res = run_scene(case, make_bed(case), show_progress=False)
    f = res.final
    x, y = f["pos"][:, 0], f["pos"][:, 1]
    m = RHO * 4 / 3 * math.pi * f["radius"] ** 3
    expected = [f["time"], np.ptp(x), y.mean(), f["vel"][:, 1].mean(), y.max(), y.min(),
                0.5 * np.sum(m * np.sum(f["vel"] ** 2, axis=1)),
                np.sqrt(np.max(np.sum(f["vel"] ** 2, axis=1)))]
    np.testing.assert_allclose(res.series[-1], expected, rtol=1e-12)
    assert res.series[0, 5] - 0.5 * D == pytest.approx(0.004, abs=1e-15)
    np.testing.assert_allclose(f["base_pos"][:, 1] + f["base_radius"], 0.0, atol=1e-18)
    assert np.ptp(f["base_pos"][:, 0]) + 2 * f["base_radius"][0] >= 0.03
    assert res.summary["T1"] is not None
