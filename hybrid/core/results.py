"""hybrid's data files: written atomically, data only, read back safely.

Every npz file hybrid writes (checkpoint, frames, states, cached beds) holds plain arrays
(never pickled objects) and one more entry, ``meta``: a JSON string with the file's
``format`` (its kind), ``version`` (FORMAT_VERSION) and ``hybrid`` (the version of the
code that wrote it), plus, in a checkpoint, every scalar of the run.  So a user reads any of
them with numpy alone (docs/formats.md)::

    z = np.load(RunFolder(path).checkpoint)  # allow_pickle stays False
    meta = json.loads(str(z["meta"]))

Writes go to a temporary file in the same folder, are flushed and fsynced, and then
replace the target (os.replace): a kill or a full disk leaves the previous file intact.

Which files a results folder holds, their names, and the rules for writing into a folder
again live in hybrid.core.layout.
"""
from __future__ import annotations

import io
import json
import logging
import os
import tempfile
import zipfile
import zlib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Callable

import numpy as np

from hybrid.errors import DataFileError, ResultsWriteError

log = logging.getLogger(__name__)

#: version of the layout of every file below; a reader refuses files of a later version
FORMAT_VERSION = 1
#: the entry of an npz file holding its JSON metadata
META_KEY = "meta"
#: the per-grain arrays of a grains frame (docs/vtk.md); a frame also holds the contact
#: network, ``contact_pairs`` and ``contact_normal_force`` (frames before it lack them, and
#: ``omega``)
FRAME_GRAIN_KEYS = ("time", "pos", "vel", "omega", "radius", "solid_fraction", "fluid_velocity",
                    "drag", "contacts")
#: the ``format`` of each kind of file (docs/formats.md)
CHECKPOINT_FORMAT = "hybrid-checkpoint"
STATE_FORMAT = "hybrid-state"
FRAME_FORMAT = "hybrid-frame"
BED_FORMAT = "hybrid-bed"
#: the key under which an array stands in the JSON tree of flatten()
ARRAY_REF = "$array"


def _file_mode() -> int:
    """Permissions of a new file under the process's umask (mkstemp's are 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def code_version() -> str:
    """The installed version of hybrid (what wrote a file)."""
    try:
        return version("hybrid")
    except PackageNotFoundError:
        return "unknown"


# -- writing ------------------------------------------------------------------
def write_atomic(path: Path, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Write ``path`` through ``write(fh)`` into a temporary file beside it, fsync, rename.

    Raises ResultsWriteError (the target untouched, the temporary file removed) on an OSError.
    """
    def fill(fd: int, _tmp: Path) -> None:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            _sync(fh, path)
    return _replace(Path(path), fill)


def write_atomic_path(path: Path, write: Callable[[Path], None], keep_suffix: bool = False) -> Path:
    """As write_atomic, for writers that open a file by name (h5py, meshio, pyvista):
    ``write(tmp)`` writes the temporary file ``tmp`` beside ``path``, which is then fsynced
    and renamed.  keep_suffix: ``tmp`` ends in ``.tmp`` plus path's suffix (for writers
    that choose the format by it, as pyvista does)."""
    def fill(fd: int, tmp: Path) -> None:
        os.close(fd)
        write(tmp)
        with open(tmp, "rb+") as fh:
            _sync(fh, path)
    return _replace(Path(path), fill, ".tmp" + (Path(path).suffix if keep_suffix else ""))


def _replace(path: Path, fill: Callable[[int, Path], None], suffix: str = ".tmp") -> Path:
    """Make a temporary file beside ``path``, ``fill(fd, tmp)`` it (closing fd), rename it
    over ``path``.  On any failure the temporary file is removed and ``path`` left as it
    was; an OSError is raised as ResultsWriteError, anything else (a writer's own error,
    Ctrl-C) as it is."""
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
        os.chmod(tmp, _file_mode())
        fill(fd, Path(tmp))
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise ResultsWriteError(path, exc) from exc
        raise
    return path


def _sync(fh, path: Path) -> None:
    """Flush ``fh`` (the temporary file of ``path``) to the disk."""
    fh.flush()
    os.fsync(fh.fileno())


def write_text(path: Path, text: str) -> Path:
    return write_atomic(path, lambda fh: fh.write(text.encode()))


def save_npz(path: Path, kind: str, arrays: dict, meta: dict | None = None,
             compressed: bool = False) -> Path:
    """Write ``arrays`` (name -> array; None values left out) and the JSON ``meta`` entry
    (format ``kind``, FORMAT_VERSION, the code version, and ``meta``) atomically."""
    if META_KEY in arrays:
        raise ValueError(f"an array may not be called {META_KEY!r}")
    head = {"format": kind, "version": FORMAT_VERSION, "hybrid": code_version(), **(meta or {})}
    entries = {k: np.asarray(v) for k, v in arrays.items() if v is not None}
    entries[META_KEY] = np.array(json.dumps(head))
    save = np.savez_compressed if compressed else np.savez
    return write_atomic(path, lambda fh: save(fh, **entries))


# -- reading ------------------------------------------------------------------
def load_npz(path: Path, kind: str, what: str, fix: str,
             require_meta: bool = True) -> tuple[dict, dict]:
    """(arrays, meta) of an npz file written by save_npz with format ``kind``.

    Never unpickles.  A missing, truncated, garbage or foreign file, or one of a later
    format, raises DataFileError naming the file, ``what`` it should be and ``fix``.
    Files without metadata (written before FORMAT_VERSION 1) pass unless ``require_meta``.
    """
    path = Path(path)

    def refuse(reason: str) -> DataFileError:
        return DataFileError(f"{path} is not a readable {what}: {reason}. {fix}")

    if not path.is_file():
        raise refuse("there is no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise refuse("it is a single array, not an npz archive")
            arrays = {k: z[k] for k in z.files}
    except DataFileError:
        raise
    except ValueError as exc:
        if "pickle" in str(exc):
            raise refuse("it holds pickled Python objects, which hybrid never loads (they "
                         "can run code)") from None
        raise refuse(f"it is damaged or not an npz file ({exc})") from None
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error, KeyError) as exc:
        raise refuse(f"it is truncated, damaged or not an npz file "
                     f"({type(exc).__name__}: {exc})") from None
    if META_KEY not in arrays:
        if require_meta:
            raise refuse(f"it lacks the '{META_KEY}' entry of hybrid's files")
        return arrays, {}
    try:
        meta = json.loads(str(arrays.pop(META_KEY)))
    except (ValueError, TypeError) as exc:
        raise refuse(f"its '{META_KEY}' entry is not JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != kind:
        found = meta.get("format") if isinstance(meta, dict) else meta
        raise refuse(f"it is a {found!r} file, not a {kind!r} file")
    if not isinstance(meta.get("version"), int) or meta["version"] > FORMAT_VERSION:
        raise refuse(f"it has format version {meta.get('version')!r} (written by hybrid "
                     f"{meta.get('hybrid')}); this hybrid ({code_version()}) reads up to "
                     f"version {FORMAT_VERSION}: upgrade hybrid")
    return arrays, meta


# -- a nested state as (JSON tree, arrays) ------------------------------------------
def flatten(tree, arrays: dict, prefix: str = "state"):
    """The JSON-able image of ``tree`` (dicts with str keys, lists, tuples, numbers, str,
    bool, None, numpy arrays); each array moves to ``arrays`` under its path and is
    replaced by {ARRAY_REF: path}.  Tuples come back as lists."""
    if isinstance(tree, np.ndarray):
        arrays[prefix] = tree
        return {ARRAY_REF: prefix}
    if isinstance(tree, dict):
        return {str(k): flatten(v, arrays, f"{prefix}/{k}") for k, v in tree.items()}
    if isinstance(tree, (list, tuple)):
        return [flatten(v, arrays, f"{prefix}/{i}") for i, v in enumerate(tree)]
    if isinstance(tree, np.generic):
        return tree.item()
    if tree is None or isinstance(tree, (bool, int, float, str)):
        return tree
    raise TypeError(f"cannot store {type(tree).__name__} at {prefix} in a data-only file")


def unflatten(tree, arrays: dict):
    """Inverse of flatten(); KeyError if an array it names is missing."""
    if isinstance(tree, dict):
        if set(tree) == {ARRAY_REF}:
            return arrays[tree[ARRAY_REF]]
        return {k: unflatten(v, arrays) for k, v in tree.items()}
    if isinstance(tree, list):
        return [unflatten(v, arrays) for v in tree]
    return tree
