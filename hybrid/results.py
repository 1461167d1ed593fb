"""The results folder and hybrid's data files: written atomically, data only, read back safely.

Every npz file hybrid writes (checkpoint, frames, states, cached beds) holds plain arrays
(never pickled objects) and one more entry, ``meta``: a JSON string with the file's
``format`` (its kind), ``version`` (FORMAT_VERSION) and ``hybrid`` (the version of the
code that wrote it), plus, in a checkpoint, every scalar of the run.  So a user reads any of
them with numpy alone (docs/formats.md)::

    z = np.load("checkpoint.npz")            # allow_pickle stays False
    meta = json.loads(str(z["meta"]))

Writes go to a temporary file in the same folder, are flushed and fsynced, and then
replace the target (os.replace): a kill or a full disk leaves the previous file intact.

A results folder carries MARKER; hybrid writes only into a new or empty folder or one with
the marker, and ``--overwrite`` removes only the files of OUTPUTS.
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

from hybrid.case import CaseError

log = logging.getLogger(__name__)

#: version of the layout of every file below; a reader refuses files of a later version
FORMAT_VERSION = 1
#: the entry of an npz file holding its JSON metadata
META_KEY = "meta"
#: the file that makes a folder a results folder
MARKER = "hybrid-results.json"
CHECKPOINT = "checkpoint.npz"
#: the reference fluid's frames as py-pde fields in py-pde's HDF5 storage (docs/formats.md)
FLUID_HISTORY = "fluid.h5"
#: the checkpoint of hybrid before FORMAT_VERSION 1: a pickle, never read (it can run code)
LEGACY_CHECKPOINT = "checkpoint.pkl"
#: what hybrid writes into a results folder (globs relative to it): all ``--overwrite`` removes
#: (report.md, report.json: hybrid study and hybrid compare; accuracy_vs_cost.png: compare;
#: discharge.csv, discharge.png: a run with a [source], hybrid.discharge)
OUTPUTS = ("series.csv", "summary.json", "case.json", "final_state.npz", "last_good_state.npz",
           CHECKPOINT, LEGACY_CHECKPOINT, "crash.txt", "fig5.png", "fig6.png", "snapshots.png", "top_view.png",
           "render_*.png", "frames/grains_*.npz", "frames/fluid_*.npz", "frames/base.npz",
           FLUID_HISTORY, "vtk/grains_*.vtu", "vtk/fluid_*.vtr", "vtk/*.pvd", "vtk/grains_*.vtp",
           "vtk/base.vtp", ".*.tmp", "frames/.*.tmp", "vtk/.*.tmp", "vtk/.*.tmp.vtr", "report.md", "report.json",
           "accuracy_vs_cost.png", "discharge.csv", "discharge.png")
#: sub-folders of OUTPUTS, removed once empty
OUTPUT_FOLDERS = ("frames", "vtk")
#: results folders of single runs inside a results folder (hybrid study's model<N>/):
#: cleared with it, their marker too, and removed once empty
RUN_FOLDERS = "model*"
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


class DataFileError(CaseError):
    """A file hybrid should read is missing, damaged, foreign or of a later format."""


class ResultsWriteError(OSError):
    """A results file could not be written (disk full, no permission); the previous one is intact."""

    def __init__(self, path: Path, exc: OSError):
        super().__init__(exc.errno, f"could not write {path}: {exc.strerror or exc}")
        self.path = Path(path)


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
    over ``path``; on an OSError remove it and raise ResultsWriteError."""
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
        os.chmod(tmp, _file_mode())
        fill(fd, Path(tmp))
        os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        raise ResultsWriteError(path, exc) from exc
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


# -- the results folder ----------------------------------------------------------
def is_results_folder(folder: Path) -> bool:
    return (Path(folder) / MARKER).is_file()


def open_folder(folder: Path) -> Path:
    """Create ``folder`` if needed and mark it as a results folder; refuse (DataFileError) a
    folder that is neither empty nor marked, or that is a file."""
    folder = check_claim(folder, overwrite=True)
    if is_results_folder(folder):
        return folder
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / MARKER, json.dumps({"format": "hybrid-results",
                                                "version": FORMAT_VERSION,
                                                "hybrid": code_version()}, indent=2))
    except OSError as exc:
        raise DataFileError(f"results folder {folder} cannot be created or written "
                            f"({exc.strerror or exc}); give --out a folder you can write") from None
    return folder


def check_claim(folder: Path, overwrite: bool, resumable: bool = True) -> Path:
    """Refuse (DataFileError), touching nothing, a folder that claim() would refuse: a
    results folder without ``overwrite``, a file, a non-empty folder that is not a results
    folder, one that cannot be created (under a file, or in a folder that may not be
    written).  ``resumable``: the refusal names hybrid run --resume too."""
    folder = Path(folder)
    if is_results_folder(folder):
        if not overwrite:
            resume = f", continue it with hybrid run --resume {folder}" if resumable else ""
            raise DataFileError(f"{folder} already holds the results of a run; add --overwrite "
                                f"to replace them{resume}, or give --out a new folder")
        return folder
    if folder.exists() and not folder.is_dir():
        raise DataFileError(f"results folder {folder} is a file; give --out a folder path")
    if folder.is_dir() and any(folder.iterdir()):
        raise DataFileError(f"{folder} is not empty and is not a hybrid results folder (it has "
                            f"no {MARKER}): hybrid never writes into such a folder; give --out "
                            f"a new or empty folder")
    parent = next(p for p in (folder.absolute(), *folder.absolute().parents) if p.exists())
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        why = "is a file" if not parent.is_dir() else "may not be written"
        raise DataFileError(f"results folder {folder} cannot be created: {parent} {why}; give "
                            f"--out a folder you can write")
    return folder


def claim(folder: Path, overwrite: bool, resumable: bool = True) -> Path:
    """The folder for a new run (or study, comparison): new, empty, or (with ``overwrite``) a
    results folder whose hybrid files are removed first; anything else is refused
    (DataFileError, check_claim)."""
    folder = check_claim(folder, overwrite, resumable)
    if is_results_folder(folder):
        removed = clear(folder)
        log.info("removed %d files of the earlier run in %s", removed, folder)
    return open_folder(folder)


def clear(folder: Path) -> int:
    """Remove the files hybrid writes (OUTPUTS) from ``folder``, and its OUTPUT_FOLDERS once
    empty, and so from its RUN_FOLDERS that are results folders (with their MARKER, and the
    folder once empty); the number of files removed.  Nothing else is touched (MARKER stays)."""
    folder = Path(folder)
    removed = 0
    for run in folder.glob(RUN_FOLDERS):
        if run.is_dir() and is_results_folder(run):
            removed += clear(run)
            (run / MARKER).unlink()
            removed += 1
            if not any(run.iterdir()):
                run.rmdir()
    for pattern in OUTPUTS:
        for path in folder.glob(pattern):
            if path.is_file():
                path.unlink()
                removed += 1
    for sub in OUTPUT_FOLDERS:
        path = folder / sub
        if path.is_dir() and not any(path.iterdir()):
            path.rmdir()
    return removed


def release(folder: Path) -> None:
    """Give back a folder claimed for a run that kept nothing (stopped before its first
    checkpoint): its hybrid files and MARKER removed, so that the same command is accepted
    again.  The folder itself stays, empty, and anything else in it is left as it was."""
    folder = Path(folder)
    clear(folder)
    (folder / MARKER).unlink(missing_ok=True)
