"""The diagnostic superpositions of hybrid compare, against hand formulas and the DEM's kernel."""
import numpy as np

from hybrid.studies.fluid_errors import errors, groups, oseen_forces, stokeslet_2d
from hybrid.forces.disturbance import SourceSet

MU = 1.08e-3


def test_oseen_of_forces_equals_the_models_superposition():
    """With strengths F_j = 3 pi mu d q_j and every source mirrored (zones "v"), the dense
    numpy Oseen sum must equal the numba SourceSet (eq. 13-14) on random grains."""
    rng = np.random.default_rng(1)
    pos = rng.uniform([0.0, 0.002], [0.02, 0.03], (25, 2))
    d = np.full(25, 1e-3)
    q = rng.standard_normal((25, 2))
    want = SourceSet(pos, d, 0.0, "v", rpy=False).apply(q)
    got = oseen_forces(pos, 3 * np.pi * MU * d[:, None] * q, MU, 0.0, self_image=True)
    assert np.allclose(got, want, rtol=1e-10, atol=1e-14)


def test_2d_stokeslet_pair_by_hand():
    """Two points, one force: u at the other point = F/(4 pi mu) [ln(r2/r1) I + r1r1/r1^2 - r2r2/r2^2]
    with r1 to the source and r2 to its image (the log constant cancels, so scaling all
    lengths by 1000 leaves u unchanged)."""
    pos = np.array([[0.0, 0.01], [0.003, 0.014]])
    f = np.array([[0.0, -2.0e-3], [0.0, 0.0]])
    u = stokeslet_2d(pos, f, MU, 0.0)
    r1 = pos[1] - pos[0]
    r2 = pos[1] - np.array([0.0, -0.01])
    g = (np.log(np.linalg.norm(r2) / np.linalg.norm(r1)) * np.eye(2)
         + np.outer(r1, r1) / (r1 @ r1) - np.outer(r2, r2) / (r2 @ r2)) / (4 * np.pi * MU)
    assert np.allclose(u[1], g @ f[0], rtol=1e-12)
    # j != i: the source feels neither itself nor its own image, so the result has no length unit
    assert np.allclose(u[0], 0.0)
    assert np.allclose(stokeslet_2d(pos * 1e3, f, MU, 0.0), u, rtol=1e-12)


def test_error_groups_and_norms():
    """Groups: near base below 10 d; the others split at their median phi. Errors by hand."""
    pos = np.array([[0, 0.005], [0, 0.02], [0, 0.03], [0, 0.04]], float)
    phi = np.array([0.5, 0.1, 0.3, 0.2])
    m = groups(pos, phi, 1e-3)
    assert m["near_base"].tolist() == [True, False, False, False]
    assert m["core"].tolist() == [False, False, True, True]
    assert m["edge"].tolist() == [False, True, False, False]
    ref = np.array([[1.0, 0], [0, 2.0], [3.0, 4.0], [0, 1.0]])
    model = ref + np.array([[0, 0], [0, 0], [0.3, 0.4], [0, 0]])
    e = errors(model, ref, m)
    assert np.isclose(e["core"]["rel_l2"], 0.5 / np.sqrt(26.0))
    assert np.isclose(e["core"]["max"], 0.5)
    assert e["edge"]["rel_l2"] == 0.0
