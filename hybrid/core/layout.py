"""The results layout: every file hybrid writes, by the folder it belongs to, and the rules
for writing into a folder again.  No other module spells a file name in its code (docstrings may
name them for the reader; tests/test_run_folder.py scans hybrid/ and benchmarks/); each asks
a folder for its paths::

    run = RunFolder("results/quick-model4")
    run.summary, run.series, run.checkpoint, run.grains_frame(3), run.end_state(status)

One class per kind of folder, sharing :class:`Folder`: :class:`RunFolder` (``hybrid run``
and every run of a study, sweep or chart), :class:`VtkFolder` (a run's ``vtk/``, ``hybrid
export``), :class:`StudyFolder`, :class:`CompareFolder`, :class:`CloudFolder`,
:class:`SweepFolder` (``hybrid sweep``, ``hybrid study --seeds``), :class:`ParetoFolder`
with its :class:`ChartRunFolder` runs, :class:`StabilityFolder`, :class:`AdviceFolder`.
Each declares its files as :class:`Entry` rows (name or glob, what it holds); docs/formats.md's
tables of the results folders are generated from them (``python -m hybrid.core.layout
docs/formats.md`` rewrites them; a test checks that they agree).

The rules (docs/formats.md, "The results folder"):

* A **claimed** folder (run, study, compare, cloud, sweep) carries MARKER, a JSON file
  ``{"format": "hybrid-results", "version": FORMAT_VERSION, "hybrid": ...}``.  hybrid
  writes only into a new or empty folder or one with the marker; a marker of a later
  format is refused (this hybrid does not know its files), one that is not hybrid's too.
* A marked folder **holds results** when it holds any file of the layout besides the
  marker (temporary files aside).  A command into a folder that holds results is refused
  unless ``--overwrite`` (which removes exactly the layout's files, CLEARED) or, for a run,
  ``--resume``.  A run folder whose run stopped before its first checkpoint (Ctrl-C while
  it started: only the marker, frames, or the outputs of a run whose status is
  ``interrupted``, and no checkpoint) holds nothing to keep or resume: it is free, and a
  new run claims it without ``--overwrite``.
* ``--resume`` needs a checkpoint of this format version (RunFolder.check_resume).
* The folders of ``hybrid pareto``, ``hybrid stability`` and ``hybrid advise`` are not
  claimed: the same command rewrites their files in place (pareto reuses the finished runs
  of its ``runs/``; advise's ``advice.json`` is a cache keyed by the case).

Writes are atomic (hybrid.core.results.write_atomic): a kill leaves the previous file whole.
"""
from __future__ import annotations

import json
import logging
import os
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from hybrid.core import results
from hybrid.core.results import FORMAT_VERSION, DataFileError, code_version
from hybrid.core.status import FINISHED, Status

log = logging.getLogger(__name__)

#: the file that makes a folder a results folder, and its ``format``
MARKER = "hybrid-results.json"
MARKER_FORMAT = "hybrid-results"
#: temporary files of an atomic write (hybrid.core.results._replace: ``.<name>.<random>.tmp``,
#: ``.tmp.vtr`` for writers that choose the format by the suffix)
TEMPORARY = (".*.tmp", ".*.tmp.*")
#: where ``hybrid run`` and the analysis commands write by default: results/<case>-<tag>
DEFAULT_ROOT = "results"


@dataclass(frozen=True)
class Entry:
    """One row of a folder's layout: ``names`` (file names or globs, relative to the folder;
    a name ending in / is a sub-folder) and ``what`` they hold (a line of docs/formats.md)."""
    names: tuple[str, ...]
    what: str


def default_out(case_path: Path, tag: str) -> Path:
    """results/<case stem>-<tag>: a command's folder when --out is not given."""
    return Path(DEFAULT_ROOT) / f"{Path(case_path).stem}-{tag}"


def sweep_out(name: str) -> Path:
    """results/<sweep name>: hybrid sweep's folder when --out is not given."""
    return Path(DEFAULT_ROOT) / name


def bed_cache(case_dir: Path, key: str) -> Path:
    """The cached prepared bed of recipe hash ``key``: beds/bed-<key>.npz beside the case file."""
    return Path(case_dir) / "beds" / f"bed-{key}.npz"


def crash_report(stamp: str, pid: int) -> Path:
    """Where a bug outside a run leaves its traceback: $TMPDIR/hybrid-crash-<stamp>-<pid>.txt."""
    return Path(tempfile.gettempdir()) / f"hybrid-crash-{stamp}-{pid}.txt"


#: an example of ``hybrid render --out`` in its messages
RENDER_EXAMPLE = "render.png"
#: the suffix ``hybrid render --out`` must have
RENDER_SUFFIX = ".png"


# -- the folders --------------------------------------------------------------------------
class Folder:
    """A results folder of one kind: its path, its files (ENTRIES), the rules for writing
    into it again.  Subclasses register themselves (KINDS) and name their files as class
    constants, handed out by methods and properties."""

    #: every kind of folder, in the order of docs/formats.md
    KINDS: ClassVar[list[type["Folder"]]] = []
    #: the command that writes this kind (docs/formats.md's heading)
    COMMAND: ClassVar[str] = ""
    #: whether the command claims the folder (MARKER, --overwrite); see the module docstring
    CLAIMED: ClassVar[bool] = True
    #: whether --overwrite removes this kind's files from a claimed folder (ENTRIES' names are
    #: relative to that folder)
    CLEARED: ClassVar[bool] = True
    #: sub-folders whose contents are results that clear() leaves (a sweep's runs/: the
    #: sweep removes or reuses them itself)
    KEPT: ClassVar[tuple[str, ...]] = ()
    ENTRIES: ClassVar[tuple[Entry, ...]] = ()
    #: sub-folders this kind creates, removed by clear() once empty
    SUBFOLDERS: ClassVar[tuple[str, ...]] = ()
    #: results folders of single runs inside this kind (a study's model<N>/): cleared with
    #: it, their marker too, and removed once empty
    RUNS: ClassVar[str | None] = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        Folder.KINDS.append(cls)

    def __init__(self, path):
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r})"

    def __str__(self) -> str:
        return str(self.path)

    def file(self, name: str) -> Path:
        return self.path / name

    @property
    def marker(self) -> Path:
        return self.path / MARKER

    # -- the marker and its format ------------------------------------------------------
    def is_marked(self) -> bool:
        return self.marker.is_file()

    def format_version(self) -> int:
        """The format version of the marker; DataFileError for a marker that is not
        hybrid's or is damaged, or of a later version than this hybrid reads."""
        try:
            head = json.loads(self.marker.read_text())
        except (OSError, ValueError) as exc:
            raise DataFileError(f"{self.marker} is damaged or not hybrid's ({exc}): hybrid "
                                f"does not write into {self.path}; give --out a new folder, "
                                f"or remove the file if the folder is yours") from None
        if not isinstance(head, dict) or head.get("format") != MARKER_FORMAT:
            raise DataFileError(f"{self.marker} is not the marker of a hybrid results folder "
                                f"(no \"format\": \"{MARKER_FORMAT}\"): hybrid does not write "
                                f"into {self.path}; give --out a new folder")
        found = head.get("version")
        if not isinstance(found, int) or isinstance(found, bool) or found < 1:
            raise DataFileError(f"{self.path} holds results of an older format ({MARKER} "
                                f"version {found!r}, before version 1) that this hybrid "
                                f"({code_version()}) does not read; add --overwrite to "
                                f"replace them, or give --out a new folder")
        if found > FORMAT_VERSION:
            raise DataFileError(f"{self.path} holds results of format version {found} "
                                f"(written by hybrid {head.get('hybrid')}); this hybrid "
                                f"({code_version()}) reads up to version {FORMAT_VERSION} and "
                                f"does not know that layout's files: upgrade hybrid, or give "
                                f"--out a new folder")
        return found

    def mark(self) -> None:
        results.write_text(self.marker, json.dumps({"format": MARKER_FORMAT,
                                                    "version": FORMAT_VERSION,
                                                    "hybrid": code_version()}, indent=2))

    # -- what the folder holds ----------------------------------------------------------
    @classmethod
    def patterns(cls) -> tuple[str, ...]:
        """This kind's files as globs relative to the folder (sub-folders left out)."""
        return tuple(re.sub(r"<[^>]*>", "*", n) for e in cls.ENTRIES for n in e.names
                     if not n.endswith("/") and n != MARKER)

    @staticmethod
    def files() -> tuple[str, ...]:
        """The files hybrid writes into a claimed folder, as globs (the marker does not say
        which command wrote it, so --overwrite removes the files of every CLEARED kind)."""
        out = []
        for kind in Folder.KINDS:
            if kind.CLEARED:
                out += [p for p in kind.patterns() if p not in out]
        return tuple(out)

    @staticmethod
    def cleared() -> tuple[str, ...]:
        """What --overwrite removes: files(), and temporary files in the folder and its
        sub-folders."""
        subs = sorted({s for kind in Folder.KINDS if kind.CLEARED for s in kind.SUBFOLDERS})
        return Folder.files() + TEMPORARY + tuple(f"{s}/{t}" for s in subs for t in TEMPORARY)

    def present(self) -> list[Path]:
        """The files of the layout in this folder (files(), temporary files aside), the
        markers of its RUNS and the files of its KEPT sub-folders."""
        found = [p for pattern in self.files() for p in self.path.glob(pattern) if p.is_file()]
        for kind in Folder.KINDS:
            if kind.RUNS:
                found += [r / MARKER for r in self.path.glob(kind.RUNS) if (r / MARKER).is_file()]
            for sub in kind.KEPT:
                found += [p for p in (self.path / sub).rglob("*") if p.is_file()][:1]
        return sorted(set(found))

    def holds_results(self) -> bool:
        """Whether the folder holds anything a new command would have to remove."""
        return self.is_marked() and bool(self.present())

    # -- claiming -----------------------------------------------------------------------
    def check_claim(self, overwrite: bool, resumable: bool = False) -> "Folder":
        """Refuse (DataFileError), touching nothing, a folder that claim() would refuse: one
        that holds results without ``overwrite``, a marker of another or a later format, a
        file, a non-empty folder that is not a results folder, one that cannot be created
        (under a file, or in a folder that may not be written).  ``resumable``: the refusal
        names hybrid run --resume too."""
        folder = self.path
        if self.is_marked():
            try:
                self.format_version()
            except DataFileError:
                if not (overwrite and self._older()):
                    raise
            if self.holds_results() and not overwrite:
                resume = (f", continue it with hybrid run --resume {folder}" if resumable
                          else "")
                raise DataFileError(f"{folder} already holds the results of a run; add "
                                    f"--overwrite to replace them{resume}, or give --out a "
                                    f"new folder")
            return self
        if folder.exists() and not folder.is_dir():
            raise DataFileError(f"results folder {folder} is a file; give --out a folder path")
        if folder.is_dir() and any(folder.iterdir()):
            raise DataFileError(f"{folder} is not empty and is not a hybrid results folder (it "
                                f"has no {MARKER}): hybrid never writes into such a folder; "
                                f"give --out a new or empty folder")
        parent = next(p for p in (folder.absolute(), *folder.absolute().parents) if p.exists())
        if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
            why = "is a file" if not parent.is_dir() else "may not be written"
            raise DataFileError(f"results folder {folder} cannot be created: {parent} {why}; "
                                f"give --out a folder you can write")
        return self

    def _older(self) -> bool:
        """Whether the marker is hybrid's, of a version before 1 (its files are known)."""
        try:
            head = json.loads(self.marker.read_text())
            version = head.get("version")
            return head.get("format") == MARKER_FORMAT and (not isinstance(version, int)
                                                            or version < 1)
        except (OSError, ValueError, AttributeError):
            return False

    def claim(self, overwrite: bool, resumable: bool = False) -> "Folder":
        """The folder for a new command: new, empty, free (it holds no results), or (with
        ``overwrite``) a results folder whose hybrid files are removed first; anything else
        is refused (DataFileError, check_claim)."""
        self.check_claim(overwrite, resumable)
        if self.is_marked():
            removed = self.clear()
            if removed:
                log.info("removed %d files of the earlier run in %s", removed, self.path)
            self.mark()                   # of this version now (an older one's too)
        return self.open()

    def open(self) -> "Folder":
        """Create the folder if needed and mark it; refuse (DataFileError) a folder that is
        neither empty nor marked, or that is a file."""
        if self.is_marked():
            return self
        self.check_claim(overwrite=True)
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self.mark()
        except OSError as exc:
            raise DataFileError(f"results folder {self.path} cannot be created or written "
                                f"({exc.strerror or exc}); give --out a folder you can "
                                f"write") from None
        return self

    def clear(self) -> int:
        """Remove the files hybrid writes (cleared()) from the folder, and the sub-folders of
        the layout once empty, and so from its RUNS that are results folders (with their
        marker, and the folder once empty); the number of files removed.  Nothing else is
        touched (the marker stays)."""
        removed = 0
        for kind in Folder.KINDS:
            if not kind.RUNS:
                continue
            for run in self.path.glob(kind.RUNS):
                if run.is_dir() and (run / MARKER).is_file():
                    removed += RunFolder(run).clear()
                    (run / MARKER).unlink()
                    removed += 1
                    if not any(run.iterdir()):
                        run.rmdir()
        for pattern in self.cleared():
            for path in self.path.glob(pattern):
                if path.is_file():
                    path.unlink()
                    removed += 1
        for kind in Folder.KINDS:
            for sub in kind.SUBFOLDERS:
                path = self.path / sub
                if path.is_dir() and not any(path.iterdir()):
                    path.rmdir()
        return removed

    def release(self) -> None:
        """Give the folder back (a run stopped before its first checkpoint kept nothing):
        its hybrid files and marker removed, so that the same command is accepted again.
        The folder itself stays, and anything else in it is left as it was."""
        self.clear()
        self.marker.unlink(missing_ok=True)


class RunFolder(Folder):
    """The results folder of one run (``hybrid run``; a study's model<N>/, a sweep's runs)."""

    COMMAND = "hybrid run"
    SERIES = "series.csv"
    SUMMARY = "summary.json"
    CASE = "case.json"
    FINAL_STATE = "final_state.npz"
    LAST_GOOD_STATE = "last_good_state.npz"
    CHECKPOINT = "checkpoint.npz"
    #: the checkpoint of hybrid before FORMAT_VERSION 1: a pickle, never read (it can run code)
    LEGACY_CHECKPOINT = "checkpoint.pkl"
    CRASH = "crash.txt"
    FRAMES = "frames"
    BASE_FRAME = "base.npz"
    GRAINS_FRAME = "grains_{:06d}.npz"
    FLUID_FRAME = "fluid_{:06d}.npz"
    #: the fluid frames as named in text (fluid.h5's metadata)
    FLUID_FRAMES = "frames/fluid_XXXXXX.npz"
    #: the name of a frame file: (grains|fluid), its index
    FRAME_NAME = re.compile(r"^(grains|fluid)_(\d{6})\.npz$")
    #: the reference fluid's frames as py-pde fields in py-pde's HDF5 storage
    FLUID_HISTORY = "fluid.h5"
    FIG5 = "fig5.png"
    FIG6 = "fig6.png"
    SNAPSHOTS = "snapshots.png"
    TOP_VIEW = "top_view.png"
    RENDER = "render_{}.png"
    VTK = "vtk"
    DISCHARGE_TABLE = "discharge.csv"
    DISCHARGE_FIGURE = "discharge.png"
    SUBFOLDERS = ("frames", "vtk")

    ENTRIES = (
        Entry((MARKER,), "marks the folder as a results folder: `{\"format\": "
                         "\"hybrid-results\", \"version\", \"hybrid\"}`"),
        Entry((CHECKPOINT,), "the run's whole state (below); rewritten every "
                             "`--checkpoint-interval` s"),
        Entry((SERIES,), "the time series, one row per output interval; columns "
              "`hybrid.core.metrics.series_columns(D)`, named in its header: `time, xrange, mean_y, "
              "mean_vy, max_y, min_y, kinetic_energy, max_speed` (s, m, m, m/s, m, m, J, m/s), "
              "and in 3D one more, `spread_radius` (m: the largest top-view distance "
              "sqrt(x^2 + z^2) of a grain centre from the release axis); `xrange` is max x - "
              "min x in both (in 3D the side view's x-extent)"),
        Entry((SUMMARY,), "scalars, status (`hybrid.core.status.Status`), message, costs (read by "
              "`hybrid study`, `pareto`, `ensemble`); the radii `radius_all`, `radius_90` (m) "
              "and `radii_measure` (which quantity they are): in 2D the x half-widths (half the "
              "shortest x-interval holding all / 90 % of the grain centres), in 3D the top-view "
              "circles about the pile's centroid `pile_centre` = [x, z] (m), the experiment's "
              "measure (docs/three_d.md)"),
        Entry((CASE,), "the validated case the run used"),
        Entry((DISCHARGE_TABLE, DISCHARGE_FIGURE), "with a `[source]`: the mass delivered, the "
              "pile's growth and the plume's spread in time (columns `hybrid.core.discharge.COLUMNS`;"
              " docs/discharge.md)"),
        Entry((FINAL_STATE, LAST_GOOD_STATE), "the state at the end (a run that finished: "
              "`hybrid.core.status.FINISHED`, settled or t_end) or the last good one (failed, "
              "crashed, interrupted): `time`, `pos`, `vel`, `omega`, `radius`, "
              "`solid_fraction`, `fluid_velocity`, `drag`, `contacts` of the mobile grains, "
              "`base_pos`, `base_radius`; points and vectors (k, D), D = 2 or 3, `omega` (n,) "
              "in 2D and (n, 3) in 3D"),
        Entry(("frames/", "frames/" + BASE_FRAME, "frames/grains_<XXXXXX>.npz",
               "frames/fluid_<XXXXXX>.npz"),
              "frames: the grains with their contact network, the fluid (docs/vtk.md lists "
              "their arrays)"),
        Entry((FLUID_HISTORY,), "with `--fluid reference`: the fluid frames as py-pde fields "
              "in py-pde's `FileStorage` (HDF5), rebuilt from `frames/fluid_*.npz` at the end "
              "of each run; read it with `pde.FileStorage` (docs/vtk.md)"),
        Entry((CRASH,), "the traceback of a crashed run"),
        Entry((FIG5, FIG6, SNAPSHOTS, TOP_VIEW, "render_<field>.png"), "figures (`top_view.png`:"
              " 3D runs only, the final pile from above with its two radius circles; "
              "`render_<field>.png`: `hybrid render`)"),
        Entry(("vtk/",), "`hybrid export` (or `hybrid run --vtk`): the VTK files below"),
        Entry((LEGACY_CHECKPOINT,), "the pickled checkpoint of hybrid before format version 1: "
              "never read, removed by `--overwrite`"),
    )

    # -- paths ------------------------------------------------------------------------
    @property
    def series(self) -> Path:
        return self.path / self.SERIES

    @property
    def summary(self) -> Path:
        return self.path / self.SUMMARY

    @property
    def case(self) -> Path:
        return self.path / self.CASE

    @property
    def final_state(self) -> Path:
        return self.path / self.FINAL_STATE

    @property
    def last_good_state(self) -> Path:
        return self.path / self.LAST_GOOD_STATE

    @classmethod
    def end_state_name(cls, status: str) -> str:
        """The state file a run of ``status`` ends with: the final state of a finished run,
        the last good state of any other."""
        return cls.FINAL_STATE if status in FINISHED else cls.LAST_GOOD_STATE

    def end_state(self, status: str) -> Path:
        return self.path / self.end_state_name(status)

    @property
    def states(self) -> tuple[Path, Path]:
        """The end states a run may have left, the final one first."""
        return self.final_state, self.last_good_state

    @property
    def checkpoint(self) -> Path:
        return self.path / self.CHECKPOINT

    @property
    def legacy_checkpoint(self) -> Path:
        return self.path / self.LEGACY_CHECKPOINT

    @property
    def crash(self) -> Path:
        return self.path / self.CRASH

    @property
    def frames(self) -> Path:
        return self.path / self.FRAMES

    @property
    def base_frame(self) -> Path:
        return self.frames / self.BASE_FRAME

    def grains_frame(self, index: int) -> Path:
        return self.frames / self.GRAINS_FRAME.format(index)

    def fluid_frame(self, index: int) -> Path:
        return self.frames / self.FLUID_FRAME.format(index)

    def grains_frames(self) -> list[Path]:
        """The grains frames, in order (empty without frames/)."""
        if not self.frames.is_dir():
            return []
        return sorted(p for p in self.frames.iterdir()
                      if (m := self.FRAME_NAME.match(p.name)) and m.group(1) == "grains")

    @property
    def fluid_history(self) -> Path:
        return self.path / self.FLUID_HISTORY

    @property
    def fig5(self) -> Path:
        return self.path / self.FIG5

    @property
    def fig6(self) -> Path:
        return self.path / self.FIG6

    @property
    def snapshots(self) -> Path:
        return self.path / self.SNAPSHOTS

    @property
    def top_view(self) -> Path:
        return self.path / self.TOP_VIEW

    def render(self, field: str) -> Path:
        return self.path / self.RENDER.format(field)

    @property
    def vtk(self) -> "VtkFolder":
        return VtkFolder(self.path / self.VTK)

    @property
    def discharge_table(self) -> Path:
        return self.path / self.DISCHARGE_TABLE

    @property
    def discharge_figure(self) -> Path:
        return self.path / self.DISCHARGE_FIGURE

    @classmethod
    def listing(cls, status: str) -> str:
        """The main files of a run of ``status``, for the line that ends ``hybrid run``."""
        return (f"{cls.SERIES}, {cls.SUMMARY}, {cls.FRAMES}/, {cls.CHECKPOINT}, "
                f"{cls.end_state_name(status)}")

    # -- the rules ----------------------------------------------------------------------
    def stopped_before_checkpoint(self) -> bool:
        """Whether the run here stopped before its first checkpoint with nothing worth
        keeping: no checkpoint, only files a run writes (frames, outputs), and any summary
        saying ``interrupted`` (a failed or finished run's results are kept)."""
        if self.checkpoint.is_file() or self.legacy_checkpoint.is_file():
            return False
        own = [self.path.glob(p) for p in self.patterns()]
        own = {p for found in own for p in found}
        if any(p not in own for p in self.present()):
            return False
        if not self.summary.is_file():
            return True
        try:
            return json.loads(self.summary.read_text()).get("status") == Status.INTERRUPTED
        except (OSError, ValueError, AttributeError):
            return False

    def holds_results(self) -> bool:
        """A run that stopped before its first checkpoint leaves the folder free: nothing in
        it can be resumed, and nothing of it is kept (issue 18, item 7)."""
        return super().holds_results() and not self.stopped_before_checkpoint()

    def check_resume(self) -> Path:
        """The checkpoint ``hybrid run --resume`` continues from; DataFileError naming what to
        run where there is none (or only the pickle of earlier versions), or where the
        folder is of another format."""
        if self.is_marked():
            self.format_version()
        if self.checkpoint.is_file():
            return self.checkpoint
        if self.legacy_checkpoint.is_file():
            raise DataFileError(
                f"{self.legacy_checkpoint} is a checkpoint in the pickle format of earlier "
                f"versions of hybrid, which is never loaded (a pickle can run any code); start "
                f"the run again with hybrid run CASE --out NEW_FOLDER (or --overwrite)")
        if self.is_marked() and not self.holds_results():
            raise DataFileError(
                f"no checkpoint in {self.path}: its run stopped before it wrote its first "
                f"checkpoint, so there is nothing to resume; start it anew with hybrid run "
                f"CASE --out {self.path} (the folder is free)")
        raise DataFileError(
            f"no checkpoint in {self.path}: 'hybrid run --resume' needs the results folder of a "
            f"run (it holds {self.CHECKPOINT}); give that folder, or start a run with "
            f"hybrid run CASE")


class VtkFolder(Folder):
    """A run's vtk/: the frames as VTK files for ParaView (``hybrid export``, docs/vtk.md).
    Not a results folder of its own: the run folder's rules hold; export rewrites it whole."""

    COMMAND = "hybrid export"
    CLAIMED = False                       # its entries are relative to the run folder
    GRAINS = "grains_{:06d}.vtu"
    FLUID = "fluid_{:06d}.vtr"
    GRAINS_SERIES = "grains.pvd"
    FLUID_SERIES = "fluid.pvd"
    #: the fixed base grains, written once per export: part 1 of every time of grains.pvd
    BASE = "base.vtu"
    #: the pvpython / ParaView script that opens the export framed on the mobile grains
    VIEW_SCRIPT = "open_in_paraview.py"
    #: files of an earlier export (or of hybrid before the .vtu grains files) replaced by export
    STALE = ("grains_*.vtu", "grains_*.vtp", "fluid_*.vtr", "base.vtp", BASE, VIEW_SCRIPT)
    ENTRIES = (
        Entry(("vtk/grains_<XXXXXX>.vtu",), "the mobile grains of one frame with their contact "
              "network (docs/vtk.md)"),
        Entry(("vtk/" + BASE,), "the fixed base grains, once (part 1 of every time of "
              "grains.pvd)"),
        Entry(("vtk/" + VIEW_SCRIPT,), "`paraview --script=` or `pvpython` it: the export "
              "framed on the mobile grains, colour ranges of all frames (docs/vtk.md)"),
        Entry(("vtk/fluid_<XXXXXX>.vtr",), "the reference fluid of one frame"),
        Entry(("vtk/" + GRAINS_SERIES, "vtk/" + FLUID_SERIES), "the time series (ParaView "
              "collections)"),
        Entry(("vtk/grains_<XXXXXX>.vtp", "vtk/base.vtp"), "files of hybrid before the .vtu "
              "grains files: removed by export and `--overwrite`"),
    )

    def grains(self, index: int) -> Path:
        return self.path / self.GRAINS.format(index)

    def fluid(self, index: int) -> Path:
        return self.path / self.FLUID.format(index)

    @property
    def grains_series(self) -> Path:
        return self.path / self.GRAINS_SERIES

    @property
    def fluid_series(self) -> Path:
        return self.path / self.FLUID_SERIES

    @property
    def base(self) -> Path:
        return self.path / self.BASE

    @property
    def view_script(self) -> Path:
        return self.path / self.VIEW_SCRIPT

    def stale(self) -> list[Path]:
        return [p for pattern in self.STALE for p in self.path.glob(pattern)]


class _Report:
    """report.md and report.json of an analysis command's folder."""

    REPORT = "report.md"
    REPORT_DATA = "report.json"

    @property
    def report(self) -> Path:
        return self.path / self.REPORT

    @property
    def report_data(self) -> Path:
        return self.path / self.REPORT_DATA


class StudyFolder(_Report, Folder):
    """``hybrid study``: the paper's Tables 3-5 over the models, one run folder per model."""

    COMMAND = "hybrid study"
    RUN = "model{}"
    RUNS = "model*"
    ENTRIES = (
        Entry((_Report.REPORT, _Report.REPORT_DATA), "the runs, Tables 3, 4 and 5 beside the "
              "paper's (docs/study.md)"),
        Entry((RunFolder.FIG5, RunFolder.FIG6), "the models overlaid (paper Figs. 5, 6)"),
        Entry(("model<N>/",), "the run of model N, a results folder of its own (with its "
              "marker): all of them go with `--overwrite`"),
    )

    @property
    def fig5(self) -> Path:
        return self.path / RunFolder.FIG5

    @property
    def fig6(self) -> Path:
        return self.path / RunFolder.FIG6

    def run(self, model: int) -> RunFolder:
        return RunFolder(self.path / self.RUN.format(model))


class CompareFolder(_Report, Folder):
    """``hybrid compare``: the models against the resolved reference fluid."""

    COMMAND = "hybrid compare"
    CHART = "accuracy_vs_cost.png"
    ENTRIES = (
        Entry((_Report.REPORT, _Report.REPORT_DATA), "the outcomes and the fluid velocity "
              "of each model against the reference"),
        Entry((CHART,), "each model's error against its cost"),
    )

    @property
    def chart(self) -> Path:
        return self.path / self.CHART


class CloudFolder(Folder):
    """``hybrid cloud``: the cloud-level model's prediction."""

    COMMAND = "hybrid cloud"
    ENTRIES = (Entry((RunFolder.SUMMARY,), "the prediction beside the experiment's and the "
                                           "paper's numbers (docs/cloud_model.md)"),)

    @property
    def summary(self) -> Path:
        return self.path / RunFolder.SUMMARY


class SweepFolder(_Report, Folder):
    """``hybrid sweep`` and ``hybrid study --seeds``: one run folder per point and seed."""

    COMMAND = "hybrid sweep"
    RECORD = "sweep.json"
    TABLE = "sweep.csv"
    PLOT = "sweep_{}.png"
    RUNS_FOLDER = "runs"
    KEPT = (RUNS_FOLDER,)
    ENTRIES = (
        Entry((RECORD,), "the sweep the folder is for; the same sweep again continues it"),
        Entry((TABLE,), "one row per run (docs/sweep.md)"),
        Entry(("sweep_<key>.png",), "each outcome and the cost against one varied key"),
        Entry((_Report.REPORT, _Report.REPORT_DATA), "the runs, the failed ones, mean +- sd "
              "per point"),
        Entry(("runs/<point>/seed<k>/",), "the run of one point and seed (below), with "
              "`task.json`: the run's arguments, the sha256 of the source of dem/, fluid_ref/ "
              "and hybrid/ that ran it, and its result (the cache, used only for the same "
              "arguments and code; docs/sweep.md)"),
    )

    @property
    def record(self) -> Path:
        return self.path / self.RECORD

    @property
    def table(self) -> Path:
        return self.path / self.TABLE

    def plot(self, key: str) -> Path:
        return self.path / self.PLOT.format(key)

    @property
    def runs(self) -> Path:
        return self.path / self.RUNS_FOLDER

    @classmethod
    def task_key(cls, point: str, seed: int) -> str:
        """The folder of the run of ``point`` and ``seed``, relative to the sweep's."""
        return f"{cls.RUNS_FOLDER}/{point}/seed{seed}"

    def tables(self) -> list[Path]:
        """The tables, plots, report and record: what a sweep writes beside its runs."""
        return [p for pattern in self.patterns() for p in self.path.glob(pattern)]

    def run_folders(self) -> list[Path]:
        """The folders of the runs, runs/<point>/seed<k>, sorted."""
        return sorted(self.runs.glob("*/seed*"))

    def points(self) -> list[Path]:
        """The folders of the points, runs/<point>."""
        return list(self.runs.glob("*"))

    def remove_runs(self) -> None:
        shutil.rmtree(self.runs, ignore_errors=True)


class ParetoFolder(Folder):
    """``hybrid pareto``: the speed-accuracy chart; rewritten by the same command, which
    reuses the finished runs of its runs/."""

    COMMAND = "hybrid pareto"
    CLAIMED = CLEARED = False
    CHART = "pareto.png"
    QUANTITIES = "pareto_quantities.png"
    TABLE = "pareto.csv"
    DATA = "pareto.json"
    REPORT = _Report.REPORT
    RUNS_FOLDER = SweepFolder.RUNS_FOLDER
    KEPT = (RUNS_FOLDER,)
    ENTRIES = (
        Entry((CHART, QUANTITIES), "outcome error against cost, panels (a)-(c); every "
              "quantity (docs/pareto.md)"),
        Entry((TABLE, DATA), "one row per run; the whole chart's numbers"),
        Entry((REPORT,), "what the chart shows, in words, then the numbers"),
        Entry(("runs/<configuration>/seed<k>/",), "the run of one configuration and seed "
              "(below)"),
    )

    @property
    def chart(self) -> Path:
        return self.path / self.CHART

    @property
    def quantities(self) -> Path:
        return self.path / self.QUANTITIES

    @property
    def table(self) -> Path:
        return self.path / self.TABLE

    @property
    def data(self) -> Path:
        return self.path / self.DATA

    @property
    def report(self) -> Path:
        return self.path / self.REPORT

    @property
    def runs(self) -> Path:
        return self.path / self.RUNS_FOLDER

    @classmethod
    def task_key(cls, configuration: str, seed: int) -> str:
        return SweepFolder.task_key(configuration, seed)


class ChartRunFolder(RunFolder):
    """A run of a sweep or of the Pareto chart: a run folder with the ensemble's record of
    its task (and, for the chart, the fluid velocity at the grains)."""

    COMMAND = "a run of hybrid sweep or hybrid pareto"
    CLAIMED = CLEARED = False
    TASK = "task.json"
    FLUID_AT_GRAINS = "fluid_at_grains.npz"
    ENTRIES = (
        Entry((TASK,), "the task's arguments, the code's hash and its result (hybrid.studies.ensemble)"),
        Entry((FLUID_AT_GRAINS,), "`hybrid pareto`: the fluid velocity at the grains at its "
              "snapshots, against the reference's"),
    )

    @property
    def task(self) -> Path:
        return self.path / self.TASK

    @property
    def fluid_at_grains(self) -> Path:
        return self.path / self.FLUID_AT_GRAINS


class StabilityFolder(Folder):
    """``hybrid stability``: the measured stability map; rewritten by the same command."""

    COMMAND = "hybrid stability"
    CLAIMED = CLEARED = False
    CHART = "stability.png"
    TABLE = "stability.csv"
    DATA = "stability.json"
    REPORT = _Report.REPORT
    ENTRIES = (
        Entry((CHART, TABLE, DATA, REPORT), "the map as a figure, a table, its numbers and in "
              "words (docs/stability.md)"),
    )

    def files(self) -> list[Path]:
        """chart, table, data, report."""
        return [self.path / n for n in (self.CHART, self.TABLE, self.DATA, self.REPORT)]

    @property
    def report(self) -> Path:
        return self.path / self.REPORT


class AdviceFolder(Folder):
    """``hybrid advise``: the advice; ``advice.json`` is the cache of ``hybrid run --model
    auto``, reused only for the same case and tolerance."""

    COMMAND = "hybrid advise"
    CLAIMED = CLEARED = False
    ADVICE = "advice.json"
    REPORT = "advice.md"
    COUNTERPART = "counterpart{}d.toml"
    ENTRIES = (
        Entry((ADVICE, REPORT), "the advice with its cache key; the same as tables "
              "(docs/advise.md)"),
        Entry(("counterpart<D>d.toml",), "the case's counterpart in the other dimension"),
    )

    @property
    def advice(self) -> Path:
        return self.path / self.ADVICE

    @property
    def report(self) -> Path:
        return self.path / self.REPORT

    def counterpart(self, dimension: int) -> Path:
        return self.path / self.COUNTERPART.format(dimension)


# -- docs/formats.md ----------------------------------------------------------------------
BEGIN = "<!-- layout: generated by python -m hybrid.core.layout from hybrid/core/layout.py -->"
END = "<!-- /layout -->"


def markdown() -> str:
    """The tables of every kind of folder, as docs/formats.md holds them between BEGIN and
    END."""
    out = [BEGIN]
    for kind in Folder.KINDS:
        rule = "claimed (marker, --overwrite)" if kind.CLAIMED else "rewritten in place"
        out += ["", f"**{kind.COMMAND}** (`hybrid.core.layout.{kind.__name__}`, {rule})", "",
                "| file | what |", "|------|------|"]
        out += [f"| {', '.join(f'`{n}`' for n in e.names)} | {e.what} |" for e in kind.ENTRIES]
    return "\n".join(out + ["", END])


def update_docs(path: Path) -> bool:
    """Rewrite the generated tables in ``path``; whether it changed."""
    text = Path(path).read_text()
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    new = head + markdown() + tail
    if new != text:
        results.write_text(Path(path), new)
    return new != text


if __name__ == "__main__":
    for doc in sys.argv[1:]:
        print(f"{doc}: {'rewritten' if update_docs(Path(doc)) else 'up to date'}")
