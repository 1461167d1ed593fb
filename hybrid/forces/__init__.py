"""Fluid force models: drag, added mass and neighbour disturbance, composed (paper Table 2)."""
from hybrid.forces.added_mass import AddedMass
from hybrid.forces.disturbance import DisturbanceDiverged, StokesletDisturbance
from hybrid.forces.drag import HydrodynamicDrag, StokesDrag
from hybrid.forces.model import PRESETS, FluidForces, ForceModel
from hybrid.forces.update_clock import HoldRejected, UpdateClock

__all__ = ["AddedMass", "DisturbanceDiverged", "StokesletDisturbance", "HydrodynamicDrag",
           "StokesDrag", "PRESETS", "FluidForces", "ForceModel", "HoldRejected", "UpdateClock"]
