"""Large scenes (issue 10, item 3): the pre-run spectrum of a window bounds the bed's
(Cauchy interlacing), and the memory estimate stays O(N) without a dense W."""
import numpy as np
import pytest

from hybrid.core import case as casefile
from hybrid.core import memory, stability
from hybrid.core.scene import lattice_bed

D = 1e-3


def test_the_window_spectrum_bounds_the_beds(monkeypatch):
    """A packed 400-grain bed and a 150-grain window of it: the window's rho(W) is at most the
    bed's and its lambda_min(I + W) at least the bed's (principal submatrix), and the window
    is the grains nearest the bed's centre."""
    pos = lattice_bed(400, D, 40)
    pos[:, 1] += 0.02
    d = np.full(len(pos), D)
    full = stability.spectrum(pos, d, 0.0, "i", "rpy")
    monkeypatch.setattr(stability, "SPECTRUM_MAX_GRAINS", 150)
    keep = stability.spectrum_window(pos, d)
    assert len(keep) == 150 and len(np.unique(keep)) == 150
    centre = np.median(pos, axis=0)
    inside = np.linalg.norm(pos[keep] - centre, axis=1).max()
    outside = np.delete(np.linalg.norm(pos - centre, axis=1), keep).min()
    assert inside <= outside
    window = stability.spectrum(pos, d, 0.0, "i", "rpy")
    assert window.spectral_radius <= full.spectral_radius
    assert window.lambda_min >= full.lambda_min
    assert window.spectral_radius > 0.5 * full.spectral_radius     # a bound, not a trivial one


@pytest.mark.parametrize("n, model, most", [(10_000, 4, 0.6), (100_000, 1, 0.5)])
def test_memory_estimate_of_large_scenes_is_linear(n, model, most):
    """10^4 grains with the disturbance and 10^5 without fit well under a GiB (measured peaks:
    283 and 332 MiB, docs/scale.md); the estimate of the disturbance grows linearly above the
    dense limit, not as the (2N)^2 of a W."""
    def est(count):
        case = casefile.validate({"grains": {"count": count}, "run": {"model": model},
                                  "preparation": {"method": "lattice"}})
        return memory.estimate(case, disturbed=model == 4)
    assert est(n).total < most * 2**30
    if model == 4:
        a, b = est(n).parts["the disturbance"], est(2 * n).parts["the disturbance"]
        assert b == pytest.approx(2 * a - est(1000).parts["the disturbance"], rel=0.05)
