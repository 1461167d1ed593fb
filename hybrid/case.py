"""The case files, for scripts outside the project (the LAMMPS peers in ../shared/peers/ import
``from hybrid import case``): hybrid.core.case under its script name, ``load`` and ``validate``
giving a Case that also reads as ``case["run"]["dt"]``.  hybrid's own code imports
hybrid.core.case."""
from hybrid.core.case import Case, load, validate  # noqa: F401  (the script interface)
