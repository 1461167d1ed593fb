"""Every piece of state a checkpoint holds comes back on resume, bit for bit (issue 18, item 8).

Each scene runs twice in this process: once uninterrupted, once stopped by a KeyboardInterrupt
raised inside an output interval (an API-level interrupt at a deterministic point: the first
coupling refresh after the output sample at which the scene's state of interest is live,
dem.Simulation.refresh_coupling patched; no signal, no delay), with a checkpoint written at
every output sample; the torn run keeps the checkpoint of that sample.  Then:

* the checkpoint round-trips: ``SceneRun.resume`` of it gives back every field it holds
  (``to_state()`` of the resumed run equals the stored tree, arrays bit for bit);
* the resumed run ends as the uninterrupted one: series.csv and discharge.csv byte for
  byte, final_state.npz and every frame (grains and fluid) array for array, summary.json
  (its "disturbance" block included) equal but for its wall-time fields, and the final
  checkpoints' state equal but for those.

The scenes are chosen so that each kind of state a checkpoint holds is live (not zero, not
empty) at the interrupt, which test_scenes_hold_the_state_they_are_chosen_for checks: the
adaptive clock after a rejected and a floored interval (its hold-error history, its redo
mark) with the Stokeslet sum in single precision (its checked errors); the recorder's
events while the settling hold runs (T1, touches, rebound) with the contacts' history,
and after T2 in a run going on to t_end;
the Oseenlet superposition; a discharge with a grain waiting to enter (the placement
generator's attempt counter); the Stokes/Brinkman and the Navier-Stokes reference fluids
(their fields and momentum ledgers); a 3D bed under the disturbance with its dense
operator and LU factors; the fast multipole sum (its checked errors).  docs/testing.md
lists what a checkpoint holds.
"""
import copy
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from dem import Simulation
from hybrid.core.layout import RunFolder
from hybrid.core import case as casefile
from hybrid.core import results
from hybrid.core.discharge import Discharge
from hybrid.core.runner import SceneRun, continue_run
from hybrid.core.scene import load_or_prepare_bed
from scenes import SOFT_LATTICE, TINY_REFERENCE

#: twelve grains on a lattice falling 3 mm, a soft material and a long step (0.1-2 s a run)
LATTICE_12 = SOFT_LATTICE.format(count=12, dimension="{dimension}") + """[run]
model = {model}
dt = 5.0e-5
t_end = {t_end}
output_interval = 2.0e-3
frame_interval = 1.0e-2
"""

#: name: (case text, fluid, when to interrupt: a predicate of (sim, forces, run) at an
#: output sample[, SceneRun's options])
SCENES = {
    # the tight tolerance rejects an interval by t = 0.014 s (redone from the mark)
    "adaptive clock, single-precision sum": (
        LATTICE_12.format(dimension=2, model=4, t_end=0.05)
        + "[disturbance]\nhold_tolerance = 0.002\nevaluation = \"single\"\n", "model",
        lambda sim, forces, run: forces.model.disturbance.schedule.rejected > 0),
    "oseenlet": (
        LATTICE_12.format(dimension=2, model=4, t_end=0.03)
        + "[force_model]\ndisturbance = \"oseenlet\"\n", "model",
        lambda sim, forces, run: sim.time >= 0.006),
    # T1 passed, the settling hold under way (the recorder's events), contacts with the base
    "landing, settling": (
        LATTICE_12.format(dimension=2, model=1, t_end=0.3), "model",
        lambda sim, forces, run: run.recorder.mark()["settled_since"] is not None),
    # settled (T2 set), going on to t_end as a benchmark run does
    "settled, going on": (
        LATTICE_12.format(dimension=2, model=1, t_end=0.24), "model",
        lambda sim, forces, run: run.recorder.t2 is not None, {"stop_when_settled": False}),
    # the 3 mm opening is full at most boundaries: grains wait (59 times in 0.03 s)
    "discharge, a grain waiting": (
        "[grains]\nyoungs_modulus = 3.0e5\n[scene]\nbase_width = 0.04\n[run]\nmodel = 5\n"
        "dt = 5.0e-5\nt_end = 0.02\noutput_interval = 2.0e-3\nframe_interval = 1.0e-2\n"
        "[source]\nrate = 6.0e-3\nduration = 0.01\nwidth = 0.003\nheight = 0.01\n", "model",
        lambda sim, forces, run: run.source.attempt > 0 and run.source.entered > 2),
    "Stokes reference": (
        TINY_REFERENCE.replace("[reference]\n", "[reference]\nphysics = \"stokes\"\n")
        .replace("[run]\n", "[run]\nmodel = 1\n"), "reference",
        lambda sim, forces, run: sim.time >= 0.01),
    "Navier-Stokes reference": (
        TINY_REFERENCE.replace("[reference]\n", "[reference]\nphysics = \"navier-stokes\"\n"),
        "reference", lambda sim, forces, run: sim.time >= 0.01),
    # falling 1 cm: the grains see the disturbance (u != 0) until they reach the base
    "3D, fixed clock": (
        LATTICE_12.format(dimension=3, model=4, t_end=0.012).replace(
            "release_height = 0.003", "release_height = 0.01")
        + "[disturbance]\nclock = \"fixed\"\ninterval = 1.0e-3\n", "model",
        lambda sim, forces, run: sim.time >= 0.006),
    # the fast multipole sum's checked errors (2D: the 3D FMM costs ~1 s a simulated ms here)
    "FMM": (
        LATTICE_12.format(dimension=2, model=4, t_end=0.008)
        + "[disturbance]\nclock = \"fixed\"\ninterval = 1.0e-3\nevaluation = \"fmm\"\n", "model",
        lambda sim, forces, run: sim.time >= 0.004),
}

def is_timing(key: str, value) -> bool:
    """Whether a summary's or a state's entry times the run (wall clock), not its result:
    *seconds*, *per_second, and the run's wall time "wall" (a number; the disturbance's
    "wall" is the kind of image, and wall_hist, wall_motion are contact state)."""
    return ("seconds" in key or key.endswith("per_second")
            or (key == "wall" and isinstance(value, float)))


def without_timing(tree):
    """``tree`` (a summary or a state) less its wall-time entries, at every depth."""
    if isinstance(tree, dict):
        return {k: without_timing(v) for k, v in tree.items() if not is_timing(k, v)}
    if isinstance(tree, (list, tuple)):
        return [without_timing(v) for v in tree]
    return tree


def assert_same(a, b, where="state"):
    """Two state trees equal: arrays bit for bit (NaN where NaN), numbers exactly."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{where}: keys {sorted(set(a) ^ set(b))}"
        for k in a:
            assert_same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), f"{where}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}/{i}")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), \
            f"{where} differs: {a!r} vs {b!r}"
    elif isinstance(a, float) and isinstance(b, float) and math.isnan(a):
        assert math.isnan(b), f"{where}: nan vs {b}"
    else:
        assert a == b, f"{where} differs: {a!r} vs {b!r}"


def stored_state(folder: Path) -> dict:
    """The state tree of folder/checkpoint.npz, arrays in place."""
    arrays, meta = results.load_npz(RunFolder(folder).checkpoint, results.CHECKPOINT_FORMAT,
                                    "hybrid checkpoint", "")
    return results.unflatten(meta["state"], arrays)


def torn_run(run: SceneRun, out: Path, due) -> float:
    """Continue ``run`` into ``out`` with a checkpoint at every output sample, raising a
    KeyboardInterrupt at the first coupling refresh inside the output interval after the
    first sample at which due(sim, forces, run) holds; the simulated time (s) of that sample."""
    at = []

    def on_sample(sim, forces):
        if not at and due(sim, forces, run):
            at.append(sim.time)

    refresh = Simulation.refresh_coupling

    def interrupting(sim):
        if at and sim.time > at[0]:
            raise KeyboardInterrupt
        refresh(sim)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Simulation, "refresh_coupling", interrupting)
        try:
            continue_run(run, out, show_progress=False, on_sample=on_sample,
                         checkpoint_every=1e-12)
        except KeyboardInterrupt:
            pytest.fail("a KeyboardInterrupt inside a run interval escaped the run: it must "
                        "stop the run with status 'interrupted'")
    assert at, "the scene never reached the state to interrupt in"
    return at[0]


@pytest.fixture(scope="module", params=list(SCENES))
def resumed(request, tmp_path_factory):
    """(scene name, uninterrupted folder, resumed folder, the checkpoint's stored state, the
    resumed run's state before it went on)."""
    name = request.param
    text, fluid, due, *options = SCENES[name]
    options = options[0] if options else {}
    root = tmp_path_factory.mktemp("resume-state")
    case = casefile.validate(tomllib.loads(text))
    bed = load_or_prepare_bed(case, root)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Discharge, "_figure", lambda self, s, path: path)     # a plot, 1 s
        whole = root / "whole"
        continue_run(SceneRun(case, bed, fluid=fluid, **options), whole, show_progress=False,
                     checkpoint_every=None)
        out = root / "run"
        at = torn_run(SceneRun(case, bed, fluid=fluid, **options), out, due)
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] == "interrupted" and "inside an output interval" in summary["message"]
        stored = stored_state(out)
        assert stored["sim"]["time"] == at and 0 < at < case.run.t_end
        run = SceneRun.resume(out)
        state = copy.deepcopy(run.to_state())     # the run goes on in place
        continue_run(run, out, show_progress=False, checkpoint_every=None)
    return name, whole, out, stored, state


def test_scenes_hold_the_state_they_are_chosen_for(resumed):
    """The interrupt lands where the state of interest is live (else the scene tests little:
    a field left out of the resume that is zero, or empty, at the checkpoint is not caught)."""
    name, _, _, stored, _ = resumed
    forces = stored["forces"]
    source = forces["source"]
    if name.startswith("adaptive"):
        assert source["schedule"]["rejected"] > 0 and source["schedule"]["floored"] > 0
        assert len(source["schedule"]["hold_errors"]) > 0 and len(source["single"]["errors"]) > 0
        assert stored["mark"] is not None and np.any(stored["mark"]["forces"]["source"]["older"])
    elif name.startswith("landing"):
        rec = stored["recorder"]
        assert rec["t1"] is not None and rec["settled_since"] is not None and rec["t2"] is None
        assert np.any(rec["touched"]) and rec["max_rebound"] > 0
        assert np.any(stored["sim"]["hist"]) and np.any(stored["sim"]["n_fixed_contacts"])
    elif name.startswith("settled"):
        assert stored["recorder"]["t2"] is not None and stored["status"] == "settled"
    elif name.startswith("discharge"):
        assert stored["source"]["attempt"] > 0 and stored["source"]["waits"] > 0
    elif "reference" in name:
        assert source["updates"] > 0 and np.any(source["fluid_impulse"] != 0)
        assert np.any(forces["fluid_velocity"])
    elif name == "oseenlet":
        assert source["updates"] > 0 and source["validity"] and np.any(forces["fluid_velocity"])
    elif name.startswith("3D"):
        assert source["factors"] is not None and source["sources"] is not None
        assert np.any(forces["fluid_velocity"]) and np.any(source["older"])
    elif name == "FMM":
        assert len(source["fmm"]["errors"]) > 0 and np.any(forces["fluid_velocity"])
    else:
        pytest.fail(f"no check of what scene {name!r} holds")


def test_checkpoint_round_trips(resumed):
    """Every field of the checkpoint comes back in the resumed run (to_state of it equals
    the stored tree), timing included."""
    _, _, _, stored, state = resumed
    assert_same(stored, _arrays_of(state), "state")


def _arrays_of(state):
    """``state`` as a checkpoint stores it (tuples as lists, numpy scalars as numbers)."""
    arrays = {}
    tree = results.flatten(state, arrays)
    return results.unflatten(json.loads(json.dumps(tree)), arrays)


def test_resumed_run_ends_as_the_uninterrupted_one(resumed):
    """series.csv, discharge.csv, final_state.npz, every frame, summary.json (less its wall
    times) and the final checkpoint's state (less its wall times), bit for bit."""
    _, whole, out, _, _ = resumed
    for name in ("series.csv", "discharge.csv"):
        assert (whole / name).is_file() == (out / name).is_file(), name
        if (whole / name).is_file():
            assert (out / name).read_bytes() == (whole / name).read_bytes(), name
    files, resumed_files = (sorted(p.relative_to(f).as_posix() for p in f.rglob("*.npz")
                                   if p.name != RunFolder.CHECKPOINT) for f in (whole, out))
    # the torn run's last_good_state.npz stays beside the resumed run's final_state.npz
    assert sorted(set(resumed_files) - {"last_good_state.npz"}) == files
    assert "final_state.npz" in files and any(f.startswith("frames/grains_") for f in files)
    for name in files:
        with np.load(whole / name) as za, np.load(out / name) as zb:
            assert set(za.files) == set(zb.files), name
            for k in za.files:
                assert np.array_equal(za[k], zb[k], equal_nan=za[k].dtype.kind == "f"), f"{name}: {k}"
    sa, sb = (json.loads((f / "summary.json").read_text()) for f in (whole, out))
    assert_same(without_timing(sa), without_timing(sb), "summary.json")
    assert_same(without_timing(stored_state(whole)), without_timing(stored_state(out)), "final state")
