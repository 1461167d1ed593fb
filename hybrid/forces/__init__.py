"""Fluid force models: drag, added mass and neighbour disturbance, composed (paper Table 2).

Each part is a law registered by its case-file name, one registry per family:
DRAG_LAWS (drag.py), ADDED_MASS_LAWS (added_mass.py) and FLUID_VELOCITY_SOURCES
(source.py; the Stokeslet superposition registers from disturbance.py, the finite-Re
Oseenlet superposition from oseenlet.py); the
presets of Table 2 are PRESETS (model.py).  How to add a law: the docstring of
its family's module, and docs/decisions.md ("Registries").
"""
from hybrid.forces.added_mass import ADDED_MASS_LAWS, AddedMass
from hybrid.forces.disturbance import DisturbanceDiverged, StokesletDisturbance
from hybrid.forces.drag import DRAG_LAWS, HydrodynamicDrag, StokesDrag
from hybrid.forces.model import (PRESETS, FluidForces, ForceModel, Preset, composition,
                                 models_text, numbers_text, parts_of, preset_number,
                                 presets_with, run_name)
from hybrid.forces.oseenlet import OseenletDisturbance
from hybrid.forces.source import FLUID_VELOCITY_SOURCES
from hybrid.forces.update_clock import HoldRejected, UpdateClock

__all__ = ["ADDED_MASS_LAWS", "AddedMass", "DisturbanceDiverged", "StokesletDisturbance",
           "DRAG_LAWS", "HydrodynamicDrag", "StokesDrag", "PRESETS", "FluidForces", "ForceModel",
           "Preset", "composition", "models_text", "numbers_text", "parts_of", "preset_number",
           "presets_with", "run_name", "FLUID_VELOCITY_SOURCES",
           "HoldRejected", "UpdateClock", "OseenletDisturbance"]
