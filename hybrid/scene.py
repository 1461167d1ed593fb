"""The released scene, for scripts outside the project (the LAMMPS peers import ``from
hybrid.scene import bed_path, load_or_prepare_bed, release``): hybrid.core.scene's functions
under their script name."""
from hybrid.core.scene import bed_path, load_or_prepare_bed, release  # noqa: F401  (the script interface)
