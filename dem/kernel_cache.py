"""numba's on-disk cache for the loops that dem.contacts and dem.integrate build per contact law.

A loop built by a factory is a closure over the compiled functions of the law's sub-models.
numba keys the cache of a closure by the pickled contents of its cells, and a compiled
function pickles with a random id of its process, so every new process would compile the
loops anew (measured: 7 s CPU per process for one law, against 0.9 s from the cache).
:func:`composed` compiles the closure with the cache keyed instead by what the loop is built
from: its own bytecode and constants and, for each captured value, the value itself or, for
a compiled function, its module, name, bytecode and the stamp of its source file (and so on
for the closures it captures).  An edited sub-model's file thus compiles anew, as numba does
for the file of a function; as in numba, a change in a function only *called* by a sub-model
is not seen (clear __pycache__).
"""
from __future__ import annotations

import hashlib
import inspect
import os
import types

from numba import njit
from numba.core.caching import FunctionCache
from numba.core.registry import CPUDispatcher


def _describe(value) -> bytes:
    """Bytes that identify a captured value across processes."""
    if isinstance(value, CPUDispatcher):
        f = value.py_func
        path = inspect.getsourcefile(f) or ""
        stamp = os.stat(path) if path and os.path.exists(path) else None
        where = (f.__module__, f.__qualname__, path,
                 None if stamp is None else (stamp.st_mtime_ns, stamp.st_size))
        return repr(where).encode() + _digest(f)
    if value is None or isinstance(value, (bool, int, float, str)):
        return repr(value).encode()
    if isinstance(value, tuple):
        return b"(" + b",".join(map(_describe, value)) + b")"
    raise TypeError(f"a composed loop captures {value!r}, which has no stable identity "
                    f"across processes: capture compiled functions and plain constants only")


def _digest(py_func) -> bytes:
    h = hashlib.sha256(py_func.__code__.co_code)
    h.update(repr([c for c in py_func.__code__.co_consts if not inspect.iscode(c)]).encode())
    for cell in py_func.__closure__ or ():
        h.update(_describe(cell.cell_contents))
    return h.hexdigest().encode()


class ComposedCache(FunctionCache):
    """numba's FunctionCache with the index keyed by :func:`_digest` instead of the pickled
    closure (numba.core.caching.Cache._index_key, numba pinned in constraints.txt)."""

    def _index_key(self, sig, codegen):
        return sig, codegen.magic_tuple(), (_digest(self._py_func).decode(),)


def composed(py_func=None, *, inline: bool = False, parallel: bool = False):
    """njit ``py_func`` (a closure built by a factory) with the cache of
    :class:`ComposedCache`; with ``inline``, as ``inline="always"`` and uncached (it is
    compiled into its callers); with ``parallel``, its prange loops on numba's threads.

    The closure's ``__qualname__`` gets the digest appended first: numba names a compiled
    function's symbol by its qualified name and a per-process counter, so two compositions'
    loops of one factory, one compiled here and one loaded from the cache that another
    process wrote, could share a symbol, and linking would then call the wrong one (seen:
    a Hertz run calling a linear law's pair coefficients loaded with the stepping loop)."""
    if py_func is None:
        return lambda f: composed(f, inline=inline, parallel=parallel)
    py_func.__qualname__ = f"{py_func.__qualname__}_{_digest(py_func)[:16].decode()}"
    if inline:
        return njit(inline="always")(py_func)
    dispatcher = njit(parallel=parallel)(py_func)
    dispatcher._cache = ComposedCache(py_func)
    return dispatcher


def one_and_all_threads(py_func) -> tuple:
    """(one thread, all threads): ``py_func``, whose loop is a prange over independent items,
    compiled twice, plain and parallel, each cached on disk under its own name (numba's cache
    index does not tell the two flags apart, so one would load the other's code).  The two
    give the same bits: an item's arithmetic does not depend on the thread that does it."""
    variants = []
    for parallel in (False, True):
        f = types.FunctionType(py_func.__code__, py_func.__globals__, py_func.__name__,
                               py_func.__defaults__, py_func.__closure__)
        f.__qualname__ = py_func.__qualname__ + ("_threads" if parallel else "")
        f.__doc__ = py_func.__doc__
        variants.append(njit(cache=True, parallel=parallel)(f))
    return tuple(variants)
