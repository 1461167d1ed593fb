"""The elastic state of a packing at rest: the energy its contacts store and their forces.

A prepared bed is stored as grain centres only (hybrid.scene caches them), so what it holds
at release is the normal overlaps between its grains: each contact's elastic force and
energy follow from the normal law (dem.normal: F_e = k_n delta^{3/2}, energy
2/5 k_n delta^{5/2}).  The tangential springs are not stored (a released bed starts with no
tangential history), nor the container's walls and lid, which the release removes.
"""
from __future__ import annotations

import numpy as np

from dem.material import Material
from dem.neighbours import build_pairs


def contact_state(pos: np.ndarray, radius: np.ndarray, material: Material,
                  weight: float | None = None) -> dict:
    """The grain-grain contacts of grains at ``pos`` (N, D) m of radii ``radius`` (N,) m under
    ``material``'s normal law: "contacts" (pairs overlapping), "elastic_energy" (J, their
    sum), "max_contact_force" (N, the largest elastic normal force), "max_overlap" (m), and
    with ``weight`` (N, a grain's weight m g) "max_contact_force_weights" (-)."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    pair_i, pair_j, _ = build_pairs(pos, radius, np.zeros(len(pos), np.uint8), 0.0)
    dist = np.sqrt(np.sum((pos[pair_j] - pos[pair_i]) ** 2, axis=1))
    delta = radius[pair_i] + radius[pair_j] - dist
    touch = delta > 0
    delta = delta[touch]
    ri, rj = radius[pair_i[touch]], radius[pair_j[touch]]
    normal = material.contact_model().normal
    c = normal.coefficients()
    kn = np.array([normal.stiffness(r, c) for r in ri * rj / (ri + rj)])
    force = np.array([normal.force(dl, k, c)[0] for dl, k in zip(delta, kn)])
    out = {"contacts": int(touch.sum()),
           "elastic_energy": float(np.sum(normal.energy(delta, kn))),
           "max_contact_force": float(force.max()) if len(force) else 0.0,
           "max_overlap": float(delta.max()) if len(delta) else 0.0}
    if weight is not None:
        out["max_contact_force_weights"] = out["max_contact_force"] / weight
    return out
