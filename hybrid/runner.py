"""One scene run, for scripts outside the project (the LAMMPS peers import ``from hybrid.runner
import run_scene``): hybrid.core.runner's ``run_scene`` under its script name."""
from hybrid.core.runner import run_scene  # noqa: F401  (the script interface)
