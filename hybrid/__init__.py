"""hybrid: sediment falling through still water; DEM + fluid force models (see README)."""
import os

#: the version of hybrid, its one home: pyproject.toml reads it ([tool.setuptools.dynamic]),
#: so the installed package metadata and ``hybrid --version`` say the same
__version__ = "0.1.0"

# numba's parallel kernels (Stokeslet sums, solid fraction) are short and
# frequent.  With GNU OpenMP's default spin-waiting each call costs 8-30 ms
# on a machine whose cores are busy with something else, against ~0.05 ms
# with passive waiting; on an idle machine passive waiting costs ~0.05 ms a
# call.  Must be set before numba starts its threads.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
