"""2D against 3D as one more fidelity choice of ``hybrid advise`` (docs/advise.md, "Dimension").

A scene's *counterpart* asks the same question in the other dimension, by the rule that made
cases/experiment3d.toml from cases/paper.toml (docs/three_d.md): the same material, fluid,
release and base; a container of the same width (in 3D a square of it); the grains counted so
that the counterpart's bed reaches the same height; the lid's compression force scaled with the
count (the same force per grain weight).

What 3D costs against 2D is a *cost model from measured numbers*, not a pilot (a 3D pilot of
the paper's counterpart, 4620 grains, to its T1 takes minutes of CPU, more than the whole
force-model advice): full runs of presets 1, 4, 5 and 6 at the paper's scale in both
dimensions give the ratio of CPU seconds per simulated second (:data:`FULL_RUNS`); the CPU per
particle-step measured by benchmarks/bench_scale.py in each dimension
(docs/scale/scaling_models15.json, docs/scale/scaling3d.json) scales it to other counts.  How
much the outcomes differ is measured too: the paper scene's six models in 2D (beds 1-4) beside
their 3D counterpart (seed 1), docs/three_d.md's table.
"""
from __future__ import annotations

import math

import numpy as np

from hybrid.core import case as casefile
from hybrid.core import discharge
from hybrid.forces import PRESETS

#: Mean area fraction of the 2D pour-and-compress bed: the paper bed of seed 1 holds 450
#: grains of 1 mm in 10 mm x 45.0 mm (cases/paper.toml, cached in cases/beds/).
POUR_AREA_FRACTION_2D = 0.786
#: Mean volume fraction of the 3D pour-and-compress bed: a 4560-grain pour filled the 10 x 10
#: mm container to 44.4 mm (docs/three_d.md; the 4620-grain bed of seed 1: 0.540 to 44.8 mm).
POUR_VOLUME_FRACTION_3D = 0.538
#: A lattice bed's layer pitch over its grain pitch (hybrid.core.scene.lattice_bed): a 2D hex
#: column's rows sqrt(3)/2 apart, the 3D fcc stacking's layers 1/sqrt(2).
LATTICE_LAYER_PITCH = {2: math.sqrt(3.0) / 2.0, 3: 1.0 / math.sqrt(2.0)}

#: CPU microseconds per particle-step without the disturbance, measured by
#: benchmarks/bench_scale.py (cpu / (n steps)): 2D docs/scale/scaling_models15.json, 3D
#: docs/scale/scaling3d.json; model 1 for the hydrodynamic drag law, model 5 for Stokes drag.
#: Keyed (dimension, drag), each a tuple of (grains, us).
PARTICLE_STEP_CPU_US = {
    (2, "hydrodynamic"): ((450, 0.0989), (2000, 0.0775), (10000, 0.0970), (100000, 0.0999)),
    (2, "stokes"): ((450, 0.0800), (2000, 0.0540), (10000, 0.0585), (100000, 0.0534)),
    (3, "hydrodynamic"): ((450, 0.167), (2000, 0.205), (10000, 0.321), (100000, 0.456)),
    (3, "stokes"): ((450, 0.217), (2000, 0.189), (10000, 0.211), (100000, 0.283)),
}
#: Full runs at the paper's scale, to settling, on main of 2026-12-15 02:00 (252b37c: the
#: single-precision matrix-free sum, the base patch's passes and pair list cut to the moving
#: grains): (CPU s, simulated s) per preset, one run each, of the 2D paper scene (`hybrid run
#: cases/paper.toml --model N`, seed 1, 450 grains, less the 2.0-2.2 CPU s a process takes to
#: start, import and compile, measured by a 1e-4 s run) and of its 3D counterpart (`hybrid run
#: cases/experiment3d.toml --model N`, 4620 grains, the 0.5 m base of 63 001 fixed grains);
#: docs/advise.md, "Dimension"; model 1's 3D run is of the code before the base patch's cut
#: (a62a24d), so its ratio is high by up to ~1.6x (model 5's fell from 156 to 93 CPU s).
#: A run's simulated time is its T2 plus the 0.02 s in which
#: the settled state is confirmed.
FULL_RUNS = {
    1: {2: (16.30, 3.558), 3: (640.5, 2.660)},
    4: {2: (7.10, 0.604), 3: (483.2, 0.565)},
    5: {2: (2.62, 0.627), 3: (93.0, 0.728)},
    6: {2: (4.76, 0.674), 3: (184.7, 0.714)},
}
#: The grain counts of those runs (2D, 3D).
FULL_RUN_GRAINS = (450, 4620)

OUTCOMES = ("T1", "T2", "radius_all", "radius_90")
#: The outcomes measured on the paper's scene (docs/three_d.md's table): per preset, each
#: outcome's 2D mean and standard deviation over beds 1-4 and its 3D value (seed 1); T1, T2
#: in s, the radii in mm (2D: half-widths; 3D: top-view circles about the pile's centroid).
#: The 3D values are of the *pressed* bed (release_state = "pressed", stored under the lid);
#: cases/experiment3d.toml now stores its beds relaxed (docs/release.md: model 5's R_all
#: 35.5 mm relaxed against 62.0 pressed).
MEASURED = {
    1: {"T1": (0.854, 0.004, 0.825), "T2": (3.55, 0.06, 2.64),
        "radius_all": (28.0, 0.8, 21.1), "radius_90": (20.1, 0.4, 16.1)},
    2: {"T1": (0.856, 0.005, 0.828), "T2": (3.55, 0.33, 2.51),
        "radius_all": (28.3, 1.5, 20.3), "radius_90": (20.0, 0.8, 16.0)},
    3: {"T1": (0.861, 0.008, 0.831), "T2": (3.49, 0.22, 2.67),
        "radius_all": (28.8, 1.3, 20.3), "radius_90": (20.4, 0.9, 16.2)},
    4: {"T1": (0.218, 0.002, 0.208), "T2": (0.59, 0.06, 0.618),
        "radius_all": (38.1, 0.8, 33.9), "radius_90": (29.0, 0.3, 25.2)},
    5: {"T1": (0.239, 0.003, 0.244), "T2": (0.60, 0.07, 0.708),
        "radius_all": (51.5, 11.1, 62.0), "radius_90": (25.8, 0.1, 20.3)},
    6: {"T1": (0.204, 0.002, 0.207), "T2": (0.61, 0.06, 0.690),
        "radius_all": (87.3, 16.3, 131.0), "radius_90": (33.3, 1.1, 55.4)},
}
MEASURED_ON = ("the paper's scene (cases/paper.toml, 450 grains, 2D beds 1-4) beside its 3D "
               "counterpart (cases/experiment3d.toml, 4620 grains, seed 1), docs/three_d.md")
LONE_SPHERE = ("a lone sphere: the same sphere, drag law and mirror image in 2D and 3D, so the "
               "same terminal speed (the closed-form fall holds in both: "
               "tests/test_single_grain.py, tests/test_run3d.py)")
RADII_CAVEAT = ("a 2D run's radii are half-widths of x-intervals, a 3D run's are top-view "
                "circles about the pile's centroid (docs/three_d.md, \"Metrics\"): their "
                "difference is of the measure as much as of the physics, and a comparison "
                "with the experiment's circles (38-42 / 32-36 mm) needs 3D whatever the "
                "tolerance")


# -- the counterpart -------------------------------------------------------------------------
def bed_height(bed: np.ndarray, diameter: float) -> float:
    """Height (m) of a prepared bed (container frame, floor at y = 0): its highest grain's top."""
    return float(np.max(bed[:, 1])) + 0.5 * diameter


def counterpart_count(case, height: float, dimension: int) -> int:
    """Grains of ``case``'s bed rebuilt in ``dimension`` to ``height`` (m): a pour at its
    measured packing (POUR_AREA_FRACTION_2D x width x height over a disc's area, in 3D
    POUR_VOLUME_FRACTION_3D x width^2 x height over a sphere's volume); a lattice of the
    case's columns (hybrid.core.scene.make_bed) in as many layers as reach the height.  A lone
    grain stays one."""
    d, p = case.grains.diameter, case.preparation
    if case.grains.count == 1:
        return 1
    width = p.container_width
    if p.method == "lattice":
        pitch = p.lattice_spacing * d
        columns = min(max(1, int(width / pitch)), case.grains.count)
        layers = 1 + max(0, round((height - d) / (pitch * LATTICE_LAYER_PITCH[dimension])))
        return columns ** (dimension - 1) * layers
    if dimension == 2:
        return max(1, round(POUR_AREA_FRACTION_2D * width * height / (math.pi * d * d / 4.0)))
    return max(1, round(POUR_VOLUME_FRACTION_3D * width * width * height
                        / (math.pi * d ** 3 / 6.0)))


def counterpart(case, bed: np.ndarray) -> dict:
    """The validated case of the other dimension that asks ``case``'s question from ``bed``
    (N, D) m: [scene] dimension swapped, [grains] count from :func:`counterpart_count` at the
    bed's height, [preparation] compression_force times the count's ratio; all else as is."""
    other = 5 - case.scene.dimension
    n = case.grains.count
    count = counterpart_count(case, bed_height(bed, case.grains.diameter), other)
    return case.replace({"scene": {"dimension": other}, "grains": {"count": count},
                         "preparation": {"compression_force":
                                         case.preparation.compression_force * count / n}})


def case_toml(case) -> str:
    """A validated case as a case file (every key written out)."""
    lines = []
    for section, keys in case.to_dict().items():
        lines += ([f"[{section}]"] + [f"{k} = {casefile.toml_value(v)}" for k, v in keys.items()]
                  + [""])
    return "\n".join(lines)


# -- the cost model ------------------------------------------------------------------------------
def particle_step_cpu(dimension: int, drag: str, grains: int) -> float:
    """CPU seconds per particle-step (s) at ``grains``, log-log interpolated in the measured
    table (held flat beyond its ends)."""
    n, us = np.array(PARTICLE_STEP_CPU_US[(dimension, drag)], dtype=float).T
    return 1e-6 * float(np.exp(np.interp(np.log(grains), np.log(n), np.log(us))))


def particle_ratio(drag: str, grains_2d: int, grains_3d: int) -> float:
    """3D's cost over 2D's per simulated second from the particle-steps alone (the same dt):
    grains times CPU per particle-step."""
    return (grains_3d * particle_step_cpu(3, drag, grains_3d)
            / (grains_2d * particle_step_cpu(2, drag, grains_2d)))


def stand_in(config) -> int | None:
    """The preset measured in both dimensions (FULL_RUNS, MEASURED) that stands for
    ``config``: its own, else the one of its drag law and disturbance (the added mass changed
    no 3D outcome by more than 3 %: models 1, 2, 3 in docs/three_d.md); None for a drag law
    no measured preset has (one registered after these runs, hybrid.forces.DRAG_LAWS)."""
    if config.preset in FULL_RUNS:
        return config.preset
    return next((n for n in FULL_RUNS if (PRESETS[n].drag, PRESETS[n].disturbance != "none")
                 == (config.drag, config.disturbance)), None)


def unmeasured(config) -> str:
    """Why ``config`` has no stand-in: the measured runs' drag laws."""
    laws = sorted({PRESETS[n].drag for n in FULL_RUNS})
    return (f"no run of the {config.drag} drag law was measured in both dimensions (the "
            f"measured runs are of the {' and '.join(laws)} drag laws, docs/three_d.md)")


def cost_ratio(config, grains_2d: int, grains_3d: int) -> dict:
    """The cost model of 3D against 2D for ``config`` (hybrid.studies.advise.Configuration): the
    measured full runs' ratio of CPU per simulated second at the paper's scale (its stand-in
    preset), scaled to ``grains_2d`` / ``grains_3d`` by the particle-step tables; ratio None,
    the source saying why, for a configuration with no stand-in."""
    preset = stand_in(config)
    if preset is None:
        return {"ratio": None, "measured_ratio": None, "scale": None, "preset": None,
                "source": f"no cost model: {unmeasured(config)}"}
    (cpu2, sim2), (cpu3, sim3) = FULL_RUNS[preset][2], FULL_RUNS[preset][3]
    measured = (cpu3 / sim3) / (cpu2 / sim2)
    scale = (particle_ratio(config.drag, grains_2d, grains_3d)
             / particle_ratio(config.drag, *FULL_RUN_GRAINS))
    source = (f"cost model from measured numbers: model {preset}'s full runs at the paper's "
              f"scale cost {cpu2 / sim2:.3g} CPU s per simulated s in 2D "
              f"({FULL_RUN_GRAINS[0]} grains) and {cpu3 / sim3:.3g} in 3D "
              f"({FULL_RUN_GRAINS[1]} grains), {measured:.3g}x")
    if abs(scale - 1.0) > 0.005:
        source += (f"; times {scale:.3g} for these counts, from the CPU per particle-step "
                   f"measured in each dimension (benchmarks/bench_scale.py, "
                   f"docs/scale/scaling_models15.json and scaling3d.json; the disturbance's "
                   f"share of the cost an extrapolation)")
    return {"ratio": measured * scale, "measured_ratio": measured, "scale": scale,
            "preset": preset, "source": source}


# -- the measured outcomes -------------------------------------------------------------------------
def outcome_differences(preset: int, tolerance: float) -> list[dict]:
    """Each outcome's measured 2D and 3D values for ``preset``, 3D's relative difference,
    whether it is within ``tolerance`` and whether it exceeds the 2D bed-to-bed spread."""
    rows = []
    for name in OUTCOMES:
        mean, sd, value3 = MEASURED[preset][name]
        diff = value3 / mean - 1.0
        rows.append({"outcome": name, "value_2d": mean, "sd_2d": sd, "value_3d": value3,
                     "difference": diff, "within": abs(diff) < tolerance,
                     "beyond_2d_spread": abs(value3 - mean) > sd,
                     "unit": "s" if name.startswith("T") else "mm"})
    return rows


def advice(case, bed: np.ndarray, config, tolerance: float, cost_2d: float | None = None,
           terminal_speed: float | None = None) -> dict:
    """The dimension advice for ``case`` released from ``bed`` with ``config``: its
    counterpart, what 3D costs against 2D (the cost model; with ``cost_2d``, the 2D pilot's
    measured wall s per simulated s, the 3D estimate from it), how much the outcomes differ
    (measured; a lone grain's terminal speed, m/s, is the same in both), which outcomes need
    3D at ``tolerance``."""
    dim = case.scene.dimension
    if discharge.active(case):
        return {"case_dimension": dim, "available": False,
                "why": "a case with a [source] (a discharge) has no bed to rebuild in the other "
                       "dimension; docs/three_d.md gives the measured differences of a release"}
    try:
        other = counterpart(case, bed)
    except casefile.CaseError as exc:
        return {"case_dimension": dim, "available": False,
                "why": f"its counterpart is not a valid case ({exc})"}
    n2, n3 = ((case, other) if dim == 2 else (other, case))
    n2, n3 = n2.grains.count, n3.grains.count
    cost = cost_ratio(config, n2, n3)
    if cost_2d is not None and cost["ratio"] is not None:
        cost |= {"cost_2d": cost_2d, "cost_3d_estimate": cost_2d * cost["ratio"]}
    if n2 == n3 == 1:
        preset, basis = None, LONE_SPHERE
        rows = [{"outcome": "terminal_speed", "value_2d": terminal_speed, "sd_2d": 0.0,
                 "value_3d": terminal_speed, "difference": 0.0, "within": True,
                 "beyond_2d_spread": False, "unit": "m/s"}]
    else:
        preset = config.preset if config.preset in MEASURED else stand_in(config)
        if preset is None:
            basis, rows = unmeasured(config), []
        else:
            basis = (f"model {preset}'s runs" + ("" if preset == config.preset else
                     " (the same drag law and disturbance; no run of this composition in 3D)")
                     + f" on {MEASURED_ON}")
            rows = outcome_differences(preset, tolerance)
    # unmeasured outcomes: whether 3D is needed is not known (None), not "no"
    needs = [r["outcome"] for r in rows if not r["within"]] if rows else None
    return {
        "case_dimension": dim, "available": True,
        "counterpart": {"dimension": other.scene.dimension,
                        "count": other.grains.count,
                        "compression_force": other.preparation.compression_force,
                        "bed_height": bed_height(bed, case.grains.diameter),
                        "rule": _rule_text(case)},
        "grains_2d": n2, "grains_3d": n3,
        "cost": cost,
        "outcomes": rows, "measured_preset": preset,
        "measured_on": basis,
        "needs_3d": needs,
        "recommendation": None if needs is None else "3d" if needs else "2d",
        "radii_caveat": None if preset is None else RADII_CAVEAT,
        "counterpart_case": other,
    }


def _rule_text(case) -> str:
    p = case.preparation
    if p.method == "lattice":
        return ("the case's lattice columns in as many layers as reach the bed's height "
                "(hybrid.core.scene.lattice_bed)")
    return (f"a pour in a container of the same width ({p.container_width:g} m; in 3D a "
            f"square) to the bed's height, at the measured packing (2D area fraction "
            f"{POUR_AREA_FRACTION_2D}, 3D volume fraction {POUR_VOLUME_FRACTION_3D}); the "
            f"compression force scaled with the count")
