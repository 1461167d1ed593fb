"""Every cache is invalidated by each input that changes its result, and only by those
(issue 18, item 8).

hybrid caches three things (grep "cache" in hybrid/):

* the runs of ``hybrid sweep`` (and ``hybrid pareto``): hybrid.studies.ensemble's task.json per run,
  reused when the run's arguments (its whole case, bed file, case name) and the code match;
* the prepared beds: beds/bed-<hash of the recipe>.npz beside the case file (scene.bed_path);
* the advice of ``hybrid advise``: advice.json, reused for the same advise.advice_key.

Each test changes one input at a time, every numeric key of every case section (the run
cache, the advice) or every key the bed preparation reads (the beds), and asserts a miss;
inputs that cannot change the result (the results folder's place, keys the bed preparation
never reads) must hit, or a cache that never hits would pass.  (numba's on-disk cache of
compiled kernels, ``cache=True``, is numba's: keyed by the source and the types.)
"""
import dataclasses
import shutil
from concurrent.futures import ThreadPoolExecutor

import pytest

from hybrid.studies import advise, ensemble, sweep
from hybrid.core import case as casefile
from hybrid.core.scene import bed_path

#: the base case of the sweep: model 5 (no disturbance) so that a [source] may be switched on
BASE = '[run]\nmodel = 5\nt_end = 0.1\n'


def changed(value):
    """Another valid value of a numeric case key: +1 for a whole number, 9/8 x (or 1e-3 for
    zero) for a real one."""
    if isinstance(value, int):
        return value + 1
    return value * 1.125 if value else 1.0e-3


def numeric_keys(case):
    return [(s, k) for s, table in case.to_dict().items() for k, v in table.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)]


def all_keys(case):
    return [(s, k) for s, table in case.items() for k in table]


def other(value):
    """Another value of any key (not necessarily valid: the keys below are not validated)."""
    return value + "-other" if isinstance(value, str) else changed(value)


def with_value(case, section, key, value):
    """``case`` with [section] key = value, unchecked (the keys below are not validated)."""
    table = dataclasses.replace(getattr(case, section), **{key: value})
    return dataclasses.replace(case, **{section: table})


# -- the run cache of hybrid sweep ---------------------------------------------------------------
def finished(out_dir, **kwargs):
    """Stands in for sweep.simulate_run: the cache stores whatever the run returned."""
    return {"status": "settled"}


@pytest.fixture(scope="module")
def stored_sweep(tmp_path_factory):
    """(the sweep, its beds, the root of its run cache holding every run finished)."""
    root = tmp_path_factory.mktemp("sweep-cache")
    (root / "base.toml").write_text(BASE)
    (root / "sweep.toml").write_text('case = "base.toml"\nseeds = [1, 2]\n'
                                     '[grid]\n"grains.friction" = [0.3, 0.5]\n')
    sw = sweep.load(root / "sweep.toml")
    beds = {(sweep.slug(sw.shown(p)), seed): bed_path(sw.case_of(p, seed), root)
            for p in sw.points() for seed in sw.seeds}
    todo = [dataclasses.replace(t, fn=finished) for t in sweep.tasks(sw, beds)]
    with ThreadPoolExecutor(1) as pool:
        outcomes = ensemble.run_tasks(todo, root / "out", executor=pool, workers=1,
                                      progress=lambda s: None)
    assert len(outcomes) == 4 and not any(o.cached for o in outcomes)
    return sw, beds, root / "out"


def hits(sw, beds, root):
    return [ensemble.cached_outcome(t, root) is not None for t in sweep.tasks(sw, beds)]


def test_sweep_rerun_reuses_every_run_wherever_its_folder_is(stored_sweep, tmp_path):
    """The same sweep finds every run, also in the results folder moved elsewhere (the
    folder's place is no input of a run)."""
    sw, beds, root = stored_sweep
    assert hits(sw, beds, root) == [True] * 4
    moved = tmp_path / "elsewhere"
    shutil.copytree(root, moved)
    assert hits(sw, beds, moved) == [True] * 4


@pytest.mark.parametrize("section, key", numeric_keys(casefile.validate({"run": {"model": 5}})))
def test_sweep_rerun_after_a_base_case_change_runs_again(stored_sweep, section, key):
    """Each numeric key of every section of the base case ([fluid] viscosity, [run] model,
    dt, t_end, [preparation] seed, ...), changed alone: no run of the sweep is reused."""
    sw, beds, root = stored_sweep
    if (section, key) == ("preparation", "seed") or f"{section}.{key}" in sw.varied:
        pytest.skip("the sweep's seeds or its grid set it")
    value = changed(sw.base.value(section, key))
    casefile.validate({"run": {"model": 5}, section: {key: value}})    # a value a user may write
    base = with_value(sw.base, section, key, value)
    assert hits(dataclasses.replace(sw, base=base), beds, root) == [False] * 4


def test_each_seed_is_its_own_run(stored_sweep):
    """The runs of seed 2 are not those of seed 1, even from one bed file."""
    sw, beds, root = stored_sweep
    same_bed = {k: beds[k[0], 1] for k in beds}
    seeds = [t.kwargs["case"]["preparation"]["seed"] for t in sweep.tasks(sw, same_bed)]
    assert hits(sw, same_bed, root) == [s == 1 for s in seeds]


def test_sweep_rerun_with_another_bed_runs_again(stored_sweep, tmp_path):
    sw, beds, root = stored_sweep
    elsewhere = {k: tmp_path / v.name for k, v in beds.items()}
    assert hits(sw, elsewhere, root) == [False] * 4


def test_a_run_of_other_code_is_not_reused(stored_sweep, monkeypatch):
    sw, beds, root = stored_sweep
    monkeypatch.setattr(ensemble, "code_digest", lambda: "0" * 64)
    assert hits(sw, beds, root) == [False] * 4


#: the arguments of a run of ``hybrid pareto`` (pareto.simulate): its model and fluid besides
PARETO_RUN = {"case": {"fluid": {"viscosity": 1.08e-3}, "run": {"t_end": 0.1}}, "bed": "bed.npz",
              "model": 4, "fluid": "model", "case_name": "case"}


@pytest.mark.parametrize("argument, value", [("model", 5), ("fluid", "reference"),
                                             ("bed", "other.npz"), ("case_name", "other")])
def test_a_run_with_another_argument_is_not_reused(tmp_path, argument, value):
    """hybrid pareto's runs: each argument of pareto.simulate, changed alone, is a miss."""
    task = ensemble.Task("runs/a/seed1", "a", finished, PARETO_RUN)
    with ThreadPoolExecutor(1) as pool:
        ensemble.run_tasks([task], tmp_path, executor=pool, workers=1, progress=lambda s: None)
    assert ensemble.cached_outcome(task, tmp_path) is not None
    other = dataclasses.replace(task, kwargs=PARETO_RUN | {argument: value})
    assert ensemble.cached_outcome(other, tmp_path) is None


# -- the prepared beds -----------------------------------------------------------------------------
#: what the preparation (scene.make_bed) reads besides [grains] and [preparation]: the time step
#: of the pour, gravity, the dimension; the [fluid] viscosity only through the wet restitution
BED_INPUTS = [("run", "dt"), ("scene", "gravity"), ("scene", "dimension")]
#: keys the preparation never reads: the same bed
NOT_BED_INPUTS = [("run", "t_end"), ("run", "model"), ("run", "output_interval"),
                  ("scene", "release_height"), ("scene", "base_width"), ("fluid", "density"),
                  ("fluid", "viscosity"), ("disturbance", "hold_tolerance"),
                  ("force_model", "drag_weight")]


@pytest.mark.parametrize("section, key", [k for k in all_keys(casefile.defaults())
                                          if k[0] in ("grains", "contact", "preparation")
                                          and k != ("contact", "rolling_friction")] + BED_INPUTS)
def test_every_input_of_the_bed_preparation_changes_its_file(tmp_path, section, key):
    case = casefile.validate({})
    assert bed_path(with_value(case, section, key, other(case.value(section, key))), tmp_path) != \
        bed_path(case, tmp_path)


def test_the_rolling_friction_names_another_bed_only_with_rolling_resistance(tmp_path):
    """[contact] rolling_friction is read by rolling = "sds" alone: with it, another value is
    another bed; without it (rolling = "none", the default), the same bed."""
    sds = casefile.validate({"contact": {"rolling": "sds"}})
    for case, differs in ((sds, True), (casefile.validate({}), False)):
        more = with_value(case, "contact", "rolling_friction", 0.5 * case.contact.rolling_friction)
        assert (bed_path(more, tmp_path) != bed_path(case, tmp_path)) is differs


def test_the_fluid_viscosity_names_another_bed_with_wet_collisions(tmp_path):
    wet = casefile.validate({"contact": {"damping": "wet"}})
    more = with_value(wet, "fluid", "viscosity", 2 * wet.fluid.viscosity)
    assert bed_path(more, tmp_path) != bed_path(wet, tmp_path)


@pytest.mark.parametrize("section, key", NOT_BED_INPUTS)
def test_keys_the_preparation_never_reads_keep_the_bed(tmp_path, section, key):
    case = casefile.validate({})
    assert bed_path(with_value(case, section, key, other(case.value(section, key))), tmp_path) == \
        bed_path(case, tmp_path)


# -- the advice ------------------------------------------------------------------------------------
@pytest.mark.parametrize("section, key", [k for k in all_keys(casefile.defaults())
                                          if k != ("run", "model")])
def test_every_case_key_but_the_model_changes_the_advice_key(section, key):
    """The advice reads the whole case but [run] model (the model it chooses)."""
    case = casefile.validate({})
    assert advise.advice_key(with_value(case, section, key, other(case.value(section, key))), 0.1) \
        != advise.advice_key(case, 0.1)


def test_the_model_and_nothing_else_keeps_the_advice_key():
    case = casefile.validate({})
    assert advise.advice_key(with_value(case, "run", "model", 1), 0.1) == advise.advice_key(case, 0.1)
    assert advise.advice_key(case, 0.05) != advise.advice_key(case, 0.1)
