"""The force model a case chooses: its [run] model's preset (paper Table 2) with the
[force_model] overrides, each part the law registered under its name.

Here, below hybrid.core, so that the modules that need a case's drag law without building
its scene (the cloud model, the reference's choice of physics) do not import the scene.
"""
from __future__ import annotations

from hybrid.forces.added_mass import AddedMass
from hybrid.forces.drag import DRAG_LAWS
from hybrid.forces.model import PRESETS, ForceModel, numbers_text, parts_of
from hybrid.forces.source import build as build_source


def force_model(case, model: int | None = None) -> ForceModel:
    """The force model of preset ``model`` (default [run] model) with the case's overrides:
    each part is the law registered under its name (the preset's, or the [force_model] one;
    hybrid.forces.model.parts_of)."""
    number = case.run.model if model is None else model
    if number not in PRESETS:
        raise ValueError(f"model {number!r} is not one of the presets {numbers_text()} "
                         f"(paper Table 2)")
    fm = case.force_model
    parts = parts_of(number, fm)
    return ForceModel(DRAG_LAWS[parts.drag].from_case(case),
                      AddedMass.from_case(fm, parts.added_mass),
                      build_source(parts.disturbance, case),
                      fm.drag_weight)
