"""Contact sub-models: a contact law is composed of one model of each kind, as LAMMPS GRANULAR's.

The kinds, in the order a contact evaluates them, and the compiled functions a model of each
kind provides (``@njit(inline="always")``, as static methods of its class; ``c`` is the
model's own coefficient vector, :meth:`SubModel.coefficients`; SI units):

- ``normal``: ``stiffness(r_eff, c) -> k_n`` for a contact of effective radius r_eff (m),
  once per pair (at a pair-list build; per step for a wall contact); ``force(delta, k_n, c)
  -> (F_e, s_k, s_g)``: the elastic normal force (N) at overlap delta (m) > 0, and the
  factors that scale, at this overlap, the tangential spring (s_k: its stiffness is k_t s_k)
  and every dashpot (s_g: gamma s_g).  Hertz: F_e = k_n delta^{3/2}, s_k = delta^{1/2},
  s_g = delta^{1/4}; a linear spring: F_e = k_n delta, s_k = s_g = 1.
- ``damping``: ``coefficient(m_eff, k, c) -> gamma``, the dashpot of a spring of stiffness k
  between bodies of effective mass m_eff (kg), for the normal (k_n) and the tangential (k_t)
  spring, once per pair; ``normal(v_n, h, gamma_n, r_eff, m_eff, k_n, c) -> (gamma_n, h)``:
  the normal dashpot of this contact now, from that of the pair and the model's history
  entry h.  The normal force is F_n = F_e - gamma_n s_g v_n (v_n > 0: separating).
- ``tangential``: ``stiffness(r_eff, c) -> k_t`` once per pair; ``cap(F_n, c) -> F_max``:
  the largest tangential force (N) at normal force F_n (N), e.g. Coulomb's mu |F_n|.
  dem.contacts applies the spring-dashpot-slider (:func:`slider` in 2D, where the force is a
  scalar along t; :func:`slider3` in 3D, a vector in the tangent plane): F_t = -k xi - g v_t
  of the contact's spring k (N/m) and dashpot g (N s/m) now, capped at F_max.
- ``rolling`` (optional): ``cap(F_n, c) -> F_max``: the cap of the rolling pseudo-force F_r
  (N; the torque is R_eff n x F_r), the slider of the relative rolling velocity v_r (m/s)
  with the contact's tangential spring k and dashpot g.

What a model of each kind provides is its kind's ``typing.Protocol`` (:data:`PROTOCOLS`),
checked when it registers.  Each model names and checks its own coefficients where it is
built (a dataclass's ``__post_init__``: "sds rolling model: rolling_friction = 0.0 must be
positive"), is built from a contact law's coefficients by their names
(``from_law(law)``, dem.material.Material) and declares
whether it keeps history per contact (``history``: 0 or 1; a contact's row has one slot
per kind that keeps history, :func:`history_layout`: one entry each in 2D, a 3-vector for
the tangential and rolling displacements in 3D).  A model is registered under its
name in its kind's registry in :data:`SUB_MODELS`, which is all a new model touches besides
its own class (as LAMMPS's gran_sub_mod_register.cpp); dem.contacts composes the compiled
loops of a law from the registered classes.
"""
from __future__ import annotations

import math
from dataclasses import fields
from typing import Callable, ClassVar, NamedTuple, Protocol

import numpy as np
from numba import njit

from dem.registry import Registry

#: the kinds of sub-model, in the order a contact evaluates them
KINDS = ("normal", "damping", "tangential", "rolling")

#: the kinds that keep a history slot, in the order of a contact's history row: the
#: tangential displacement xi (m), the rolling displacement xi_r (m), the damping's entry
#: (e.g. the wet model's approach speed at first touch, m/s); all zero while the two bodies
#: are apart
HISTORY_KINDS = ("tangential", "rolling", "damping")


def history_layout(dimension: int) -> tuple[int, int, int, int]:
    """(HT, HR, HV, HIST) of a scene of ``dimension`` 2 or 3: the offsets in a contact's history
    row of the tangential displacement, the rolling displacement and the damping's entry, and
    the row's width.  The displacements are scalars along t in 2D (1 + 1 + 1 entries) and
    3-vectors in the tangent plane in 3D (3 + 3 + 1)."""
    if dimension not in (2, 3):
        raise ValueError(f"dimension {dimension!r} must be 2 or 3")
    w = 1 if dimension == 2 else 3
    return 0, w, 2 * w, 2 * w + 1


class ContactSubModel(Protocol):
    """What a sub-model of every kind provides: ``history`` (entries it keeps per contact: 0
    or 1), ``coefficients()`` (its coefficient vector ``c``, float64, SI units) and the
    classmethod ``from_law(law)``, the model of a contact law's named coefficients, checked
    (:class:`SubModel` gives both from the dataclass's fields)."""
    history: int

    def coefficients(self) -> np.ndarray: ...

    @classmethod
    def from_law(cls, law) -> "ContactSubModel": ...


class NormalModel(ContactSubModel, Protocol):
    """A normal model (module docstring): the compiled ``stiffness(r_eff, c) -> k_n`` and
    ``force(delta, k_n, c) -> (F_e N, s_k, s_g)``, and what the law derives from it: the Tsuji
    damping ratio alpha (-) that gives the normal restitution e with this force law
    (``damping_ratio(e)``), the wet model's table of alpha at e = 0 .. 1 in uniform steps
    (``damping_table()``), and the time scale (s) that limits dt for a grain of radius (m)
    and density (kg/m^3) (``time_scale(law, radius, density)``; Hertz: the Rayleigh time)."""
    stiffness: Callable
    force: Callable
    damping_ratio: Callable
    damping_table: Callable
    time_scale: Callable


class DampingModel(ContactSubModel, Protocol):
    """A damping model: the compiled ``coefficient(m_eff, k, c) -> gamma`` (N s/m) and
    ``normal(v_n, h, gamma_n, r_eff, m_eff, k_n, c) -> (gamma_n, h)``."""
    coefficient: Callable
    normal: Callable


class TangentialModel(ContactSubModel, Protocol):
    """A tangential model: the compiled ``stiffness(r_eff, c) -> k_t`` and
    ``cap(F_n, c) -> F_max`` (N)."""
    stiffness: Callable
    cap: Callable


class RollingModel(ContactSubModel, Protocol):
    """A rolling model: the compiled ``cap(F_n, c) -> F_max`` (N) of the rolling
    pseudo-force."""
    cap: Callable


#: what a model of each kind provides, checked at registration
PROTOCOLS: dict[str, type] = {"normal": NormalModel, "damping": DampingModel,
                              "tangential": TangentialModel, "rolling": RollingModel}

#: the sub-models of each kind by name
SUB_MODELS: dict[str, Registry] = {kind: Registry(f"{kind} contact model", PROTOCOLS[kind])
                                   for kind in KINDS}


class SubModel:
    """A sub-model: its coefficients (the fields of a frozen dataclass, checked in its
    ``__post_init__``) and, as class attributes, its ``kind``, ``name``, ``history``
    (entries per contact: 0 or 1) and the compiled functions of its kind (PROTOCOLS).

    A field is named as the contact law's coefficient it takes (dem.material.Material:
    a field, as ``friction``, or a derived property, as ``e_eff``), so that
    :meth:`from_law` reads each by its name and a bad value's message names the key."""
    kind: ClassVar[str]
    name: ClassVar[str]
    history: ClassVar[int] = 0

    @classmethod
    def from_law(cls, law):
        """The model of ``law``'s coefficients named as this model's fields."""
        return cls(**{f.name: getattr(law, f.name) for f in fields(cls)})

    def coefficients(self) -> np.ndarray:
        """The model's coefficient vector, ``c`` of its compiled functions."""
        raise NotImplementedError

    def fail(self, coefficient: str, need: str):
        """Raise the ValueError of a coefficient out of range: "<name> <kind> model: x = v
        must be <need>"."""
        raise ValueError(f"{self.name} {self.kind} model: {coefficient} = "
                         f"{getattr(self, coefficient)!r} must be {need}")


def register(kind: str, name: str) -> Callable[[type], type]:
    """Class decorator: register a sub-model class of ``kind`` under ``name``, after checking
    that it provides its kind's Protocol (PROTOCOLS) and keeps no more history than its slot."""
    def add(cls: type) -> type:
        slots = 1 if kind in HISTORY_KINDS else 0
        if not 0 <= getattr(cls, "history", 0) <= slots:
            raise TypeError(f"{kind} contact model {name!r} keeps {cls.history} history entries "
                            f"per contact; a {kind} model has {slots}")
        SUB_MODELS[kind].register(name)(cls)
        cls.kind, cls.name = kind, name
        return cls
    return add


class ContactModel(NamedTuple):
    """A contact law as its sub-models (rolling None: no rolling resistance)."""
    normal: SubModel
    damping: SubModel
    tangential: SubModel
    rolling: SubModel | None = None

    def composition(self) -> tuple:
        """The classes of the sub-models: what the compiled loops are built from."""
        return tuple(None if m is None else type(m) for m in self)

    def coefficients(self) -> tuple[np.ndarray, ...]:
        """The coefficient vectors of the four kinds (empty for no rolling), the ``law``
        argument of the compiled loops."""
        return tuple(np.zeros(0) if m is None else np.ascontiguousarray(m.coefficients(),
                                                                          dtype=np.float64)
                     for m in self)


@njit(cache=True, inline="always")
def slider(v, xi, k, g, dt, cap):
    """Spring-dashpot-slider: force -k xi - g v with xi advanced by v dt, capped at ``cap``
    (xi then rescaled so that the spring gives the capped force).  Returns (F, new xi)."""
    xi = xi + v * dt
    f = -k * xi - g * v
    if abs(f) > cap:
        f = math.copysign(cap, f)
        xi = -(f + g * v) / k
    return f, xi


@njit(cache=True, inline="always")
def slider3(vx, vy, vz, xx, xy, xz, nx, ny, nz, k, g, dt, cap):
    """The 3D spring-dashpot-slider of a contact of normal n: the displacement xi (m), a
    3-vector, first turned into the tangent plane (its normal part projected out and the rest
    rescaled to its old length, as LAMMPS granular), then advanced by v dt; the force
    -k xi - g v capped at ``cap`` in magnitude (xi then rescaled so that the spring gives the
    capped force).  Returns (F_x, F_y, F_z, xi_x, xi_y, xi_z)."""
    xn = xx * nx + xy * ny + xz * nz
    if xn != 0.0:
        old = math.sqrt(xx * xx + xy * xy + xz * xz)
        xx -= xn * nx
        xy -= xn * ny
        xz -= xn * nz
        new = math.sqrt(xx * xx + xy * xy + xz * xz)
        if new > 0.0:
            s = old / new
            xx *= s
            xy *= s
            xz *= s
    xx += vx * dt
    xy += vy * dt
    xz += vz * dt
    fx = -k * xx - g * vx
    fy = -k * xy - g * vy
    fz = -k * xz - g * vz
    f = math.sqrt(fx * fx + fy * fy + fz * fz)
    if f > cap:
        s = cap / f
        fx *= s
        fy *= s
        fz *= s
        xx = -(fx + g * vx) / k
        xy = -(fy + g * vy) / k
        xz = -(fz + g * vz) / k
    return fx, fy, fz, xx, xy, xz
