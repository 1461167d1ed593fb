"""Same case + same seed -> identical results (SPEC "Standards"); another seed -> another bed.

A tiny scene: 20 grains poured into a 5 mm container (soft grains, E = 0.3 MPa, so dt = 50 us
passes the Rayleigh check), released 3 mm above the base; 0.05 s covers the first impacts,
where any nondeterminism would be amplified by the collisions.
"""
import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid.core.runner import run_scene
from hybrid.core.scene import make_bed


def tiny_case(seed=3, method="pour"):
    return casefile.validate({
        "grains": {"count": 20, "youngs_modulus": 3e5},
        "scene": {"release_height": 0.003, "base_width": 0.03},
        "preparation": {"method": method, "seed": seed, "container_width": 0.005,
                        "container_height": 0.012, "wall_grain_count": 2,
                        "compression_force": 0.002, "max_settle_time": 0.1},
        "run": {"dt": 5e-5, "t_end": 0.05, "output_interval": 1e-3},
    })


@pytest.fixture(scope="module")
def bed():
    return make_bed(tiny_case())


def test_same_seed_same_bed(bed):
    """Preparing the bed again with the same seed gives bitwise the same positions."""
    again = make_bed(tiny_case())
    assert again.shape == (20, 2)
    assert np.array_equal(bed, again)


def test_different_seed_different_bed(bed):
    """Seed 4 pours differently: positions differ by much more than rounding (> d/10 somewhere)."""
    other = make_bed(tiny_case(seed=4))
    assert np.max(np.abs(np.sort(other, axis=0) - np.sort(bed, axis=0))) > 1e-4


@pytest.mark.parametrize("model", [1, 4])
def test_same_case_same_results(bed, model):
    """Two runs of the same case and bed: every series value, the final state and the events are
    bitwise equal; the run really reached the base (T1 set), so contacts were exercised."""
    case = tiny_case()
    a = run_scene(case, bed, model=model, show_progress=False)
    b = run_scene(case, bed.copy(), model=model, show_progress=False)
    assert a.summary["T1"] is not None
    assert a.series.shape == b.series.shape and len(a.series) > 40
    assert np.array_equal(a.series, b.series)
    for key in ("pos", "vel", "omega", "fluid_velocity", "solid_fraction"):
        assert np.array_equal(a.final[key], b.final[key]), key
    assert (a.summary["T1"], a.summary["T2"]) == (b.summary["T1"], b.summary["T2"])


def test_lattice_bed_is_hex_packed():
    """'lattice' preparation: a hex column 5 grains wide (container 5 mm / d), rows sqrt(3)/2 d
    apart, neighbours exactly d apart, bottom at y = d/2."""
    pos = make_bed(tiny_case(method="lattice"))
    d = 1e-3
    assert pos[:, 1].min() == pytest.approx(0.5 * d)
    assert np.unique(np.round(pos[:, 1] / (np.sqrt(3) / 2 * d), 9)).size == 4
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    np.testing.assert_allclose(dist.min(axis=1), d, rtol=1e-12)
