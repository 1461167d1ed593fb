"""What the approximate evaluations of the Stokeslet/RPY sum of eq. 13 share: every product
checked against the exact (double-precision, all-pairs) sum on a sample of receivers.

An approximate sum (the FMM, stokes_fmm.FmmSum; the single-precision direct sum,
single_sum.SingleSum) is one object per run, its checks accumulating; ``bind`` gives the
evaluator of one configuration of receivers and sources.  Every product is compared with
the exact sum ``direct(recv_pos, src_pos, src_strength, src_d, rpy, out)``
(disturbance.stokeslet_sum, passed in so that these modules stay below disturbance.py) at
SAMPLE_RECEIVERS receivers spread over the grains, and the relative error
||u - u_exact|| / ||u_exact|| over them is kept for the run's summary (:meth:`report`).
"""
from __future__ import annotations

import numpy as np

#: receivers at which every product is checked against the exact sum (their exact sum is
#: SAMPLE_RECEIVERS x S pair terms: 1-3 % of an FMM product, ~5 % of a single-precision one
#: at 4620 grains)
SAMPLE_RECEIVERS = 64


def sample_receivers(n: int) -> np.ndarray:
    """Indices of the receivers (of n) every product is checked at: spread evenly."""
    return np.unique(np.linspace(0, n - 1, min(n, SAMPLE_RECEIVERS)).astype(np.int64))


class CheckedSum:
    """Base of an approximate sum: its name (the prefix of its summary keys), the exact sum it
    is checked against, and the errors, products and seconds accumulated over a run."""

    name = ""

    def __init__(self, direct):
        self.direct = direct
        self.errors: list[float] = []
        self.products = 0
        self.seconds = 0.0

    def check(self, recv_pos, src_pos, src_d, rpy, sample, strengths, u) -> None:
        """Record the relative error of the products u (k,N,D) m/s of strengths (k,S,D) m/s
        on the receivers ``sample`` against the exact sum."""
        exact = np.empty((len(sample), recv_pos.shape[1]))
        for q, got in zip(strengths, u):
            self.direct(recv_pos[sample], src_pos, np.ascontiguousarray(q), src_d, rpy, exact)
            norm = float(np.linalg.norm(exact))
            if norm > 0.0:
                self.errors.append(float(np.linalg.norm(got[sample] - exact)) / norm)

    def report(self) -> dict:
        """What a run's summary shows: the evaluation, its products and seconds, the error
        measured against the exact sum on the sampled receivers (largest, median)."""
        err = np.asarray(self.errors)
        n = self.name
        return {"evaluation": n, f"{n}_products": self.products, f"{n}_seconds": self.seconds,
                f"{n}_sample_receivers": SAMPLE_RECEIVERS,
                f"{n}_error_max": float(err.max()) if len(err) else None,
                f"{n}_error_median": float(np.median(err)) if len(err) else None}

    def to_state(self) -> dict:
        return {"errors": np.asarray(self.errors, dtype=np.float64), "products": self.products,
                "seconds": self.seconds}

    def from_state(self, state: dict) -> None:
        self.errors = np.asarray(state["errors"], dtype=np.float64).tolist()
        self.products = int(state["products"])
        self.seconds = float(state["seconds"])
