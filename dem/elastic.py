"""The elastic state of a packing at rest: the energy its contacts store and their forces.

A prepared bed is stored as grain centres only (hybrid.core.scene caches them), so what it holds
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
           "elastic_energy": float(np.sum(_energy(normal, delta, kn, c))),
           "max_contact_force": float(force.max()) if len(force) else 0.0,
           "max_overlap": float(delta.max()) if len(delta) else 0.0}
    if weight is not None:
        out["max_contact_force_weights"] = out["max_contact_force"] / weight
    return out


#: Gauss-Legendre points for the work of a normal law that gives no closed form
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(32)


def _energy(normal, delta: np.ndarray, kn: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Elastic energy (J) of each contact: the normal model's closed form ``energy(delta,
    k_n)`` where it has one (Hertz), else the work of its force from first touch to
    ``delta``, by 32-point Gauss-Legendre quadrature (exact for a polynomial law)."""
    closed = getattr(normal, "energy", None)
    if closed is not None:
        return closed(delta, kn)
    s = 0.5 * (_NODES + 1.0)
    return np.array([dl * 0.5 * sum(w * normal.force(dl * x, k, c)[0]
                                    for x, w in zip(s, _WEIGHTS))
                     for dl, k in zip(delta, kn)])
