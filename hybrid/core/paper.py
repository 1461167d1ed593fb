"""The paper's published numbers (Wang, Ho-Minh & Tan 2016), to set beside ours.

Table 3: settling times T1, T2 (s); Table 4: features; Table 5: radii (m) of
the settled circles holding all grains and 90 % of them.
"""
from __future__ import annotations

TABLE3 = {  # model: (T1, T2, T2 - T1) as published
    1: (0.85, 1.58, 0.73), 2: (0.90, 1.50, 0.60), 3: (0.90, 1.60, 0.70),
    4: (0.23, 0.83, 0.60), 5: (0.23, 0.50, 0.27), 6: (0.18, 0.88, 0.70),
    "experiment": (0.47, 0.95, 0.47),
}
TABLE4 = {  # model: (bouncing, higher concentration moves faster, wall effect)
    1: (False, False, False), 2: (False, False, False), 3: (False, False, False),
    4: (False, True, True), 5: (True, False, False), 6: (True, True, True),
    "experiment": (False, True, True),
}
TABLE5 = {  # model: (radius all, radius 90 %) in m
    1: (0.029, 0.021), 2: (0.031, 0.022), 3: (0.030, 0.021),
    4: (0.062, 0.046), 5: (0.093, 0.045), 6: (0.235, 0.120),
    "experiment": ((0.038, 0.042), (0.032, 0.036)),
}


def values(model) -> dict:
    """The paper's values for ``model`` (1..6 or "experiment") under our summary's keys."""
    t1, t2, dt = TABLE3[model]
    b, c, w = TABLE4[model]
    ra, r90 = TABLE5[model]
    return {"T1": t1, "T2": t2, "T2-T1": dt, "radius_all": ra, "radius_90": r90,
            "bouncing": b, "concentration_faster": c, "wall_effect": w}
