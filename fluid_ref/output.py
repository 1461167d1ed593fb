"""Cell-centred py-pde fields of a StokesBrinkman state, and a history of them in py-pde's storage.

* velocity: face values averaged to the centre, u_c[i] = (u[i] + u[i+1]) / 2 (m/s);
* vorticity omega = dv/dx - du/dy (1/s) on the cell corners, where it is
  natural on the MAC grid (walls through ghost values: no-slip u_g = -u,
  lid u_g = 2 U - u, free slip u_g = u), then averaged over the cell's four
  corners;
* pressure (Pa) with its mean removed (the constant is arbitrary);
* speed |u_c| (m/s) and the discrete divergence (1/s).

Each field's label is its name, so ``fields["vorticity"]`` reads the same from the dict of
``output_fields`` and from a ``pde.FieldCollection`` of a stored history.

A history (``write_history``) is a ``pde.FileStorage`` (HDF5): one
``pde.FieldCollection`` of HISTORY_FIELDS per stored time, on the grid's ``pde_grid``; its
``info`` holds the units.  Read it back with py-pde alone::

    storage = pde.FileStorage("fluid.h5")
    for t, fields in storage.items():
        fields["vorticity"].plot()
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np
import pde

#: the fields of a stored history, in the order of its FieldCollection
HISTORY_FIELDS = ("velocity", "pressure", "vorticity")
#: units of the fields (and of the storage's times and the grid's coordinates)
UNITS = {"time": "s", "x": "m", "y": "m", "velocity": "m/s", "pressure": "Pa",
         "vorticity": "1/s", "speed": "m/s", "divergence": "1/s"}


def divergence(grid, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Discrete div u at the cell centres (nx, ny) (1/s)."""
    return np.diff(u, axis=0) / grid.dx + np.diff(v, axis=1) / grid.dy


def corner_vorticity(grid, u: np.ndarray, v: np.ndarray, top: str = "free-slip",
                     lid_velocity: float = 0.0) -> np.ndarray:
    """dv/dx - du/dy (1/s) at the (nx+1, ny+1) cell corners, wall conditions included."""
    ghost = {"no-slip": -u[:, -1:], "lid": 2.0 * lid_velocity - u[:, -1:],
             "free-slip": u[:, -1:]}[top]
    u_ext = np.concatenate([-u[:, :1], u, ghost], axis=1)         # (nx+1, ny+2)
    v_ext = np.concatenate([-v[:1, :], v, -v[-1:, :]], axis=0)    # (nx+2, ny+1)
    return np.diff(v_ext, axis=0) / grid.dx - np.diff(u_ext, axis=1) / grid.dy


def cell_fields(grid, u: np.ndarray, v: np.ndarray, p: np.ndarray, top: str = "free-slip",
                lid_velocity: float = 0.0) -> dict:
    """py-pde fields on ``grid.pde_grid`` of the MAC state u, v (m/s), p (Pa): ScalarFields
    pressure, speed, vorticity, divergence and the VectorField velocity, each labelled by
    its name (units in UNITS)."""
    g = grid.pde_grid
    uc = 0.5 * (u[1:, :] + u[:-1, :])
    vc = 0.5 * (v[:, 1:] + v[:, :-1])
    w = corner_vorticity(grid, u, v, top, lid_velocity)
    wc = 0.25 * (w[1:, 1:] + w[:-1, 1:] + w[1:, :-1] + w[:-1, :-1])
    return {
        "pressure": pde.ScalarField(g, p - p.mean(), label="pressure"),
        "velocity": pde.VectorField(g, np.stack([uc, vc]), label="velocity"),
        "speed": pde.ScalarField(g, np.hypot(uc, vc), label="speed"),
        "vorticity": pde.ScalarField(g, wc, label="vorticity"),
        "divergence": pde.ScalarField(g, divergence(grid, u, v), label="divergence"),
    }


def output_fields(solver) -> dict:
    """cell_fields of the solver's current state and wall conditions."""
    return cell_fields(solver.grid, solver.u, solver.v, solver.p, solver.top,
                       solver.lid_velocity)


def write_history(path: Path, grid, states: Iterable[tuple[float, np.ndarray, np.ndarray,
                                                           np.ndarray]],
                  top: str = "free-slip", lid_velocity: float = 0.0,
                  info: dict | None = None) -> int:
    """Write the states (time (s), u, v, p) as a py-pde FileStorage (HDF5) at ``path``
    (replaced): one FieldCollection of HISTORY_FIELDS per state; ``info`` (JSON-able) is
    stored beside UNITS.  Returns the number of states written."""
    storage = pde.FileStorage(path, info={"units": UNITS, **(info or {})},
                              write_mode="truncate")
    count = 0
    try:
        for time, u, v, p in states:
            fields = cell_fields(grid, u, v, p, top, lid_velocity)
            collection = pde.FieldCollection([fields[name] for name in HISTORY_FIELDS])
            if count == 0:
                storage.start_writing(collection)
            storage.append(collection, float(time))
            count += 1
        if count:
            storage.end_writing()
    finally:
        storage.close()
    return count
