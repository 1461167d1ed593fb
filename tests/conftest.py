"""Test-session settings (thread scheduling and the order files are run in; no effect on
results).

The suite must run on a busy 2-core machine.  Two measured problems there:

* GNU OpenMP's default spin-wait makes each numba ``parallel=True`` call (solid fraction,
  Stokeslet sum) cost ~8-30 ms when the cores are also used by another process, against
  0.01-0.05 ms with passive waiting (local_solid_fraction on 20 grains: 31 ms vs 0.046 ms).
* Multi-threaded OpenBLAS on the dense reference matrices built by the tests (900 x 900 in
  test_stokeslet.py) is ~100x slower through the same contention (eigvalsh 5.7 s vs 0.07 s).

Both variables must be set before the libraries load, hence here.
"""
import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

#: the test files that take longest (each a minute or more of one worker on the 2-core
#: machine), handed to the workers first: pytest-xdist's --dist loadfile gives out files in
#: collection order, and one of these left to the end kept one worker busy alone
LONGEST_FIRST = ("test_run3d.py", "test_faults.py", "test_discharge.py", "test_contact_law.py",
                 "test_sweep.py", "test_advise.py", "test_advise_dimension.py",
                 "test_discharge3d.py", "test_dem3d.py", "test_cli_outputs.py")


def pytest_collection_modifyitems(items):
    """Put the files of LONGEST_FIRST first, in its order; the others, and the tests inside
    each file, keep their order."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONGEST_FIRST)))
