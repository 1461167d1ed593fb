"""The user errors of hybrid: what a command stops on with a message naming the field or file
and the fix (exit 2, never a traceback; hybrid.cli).  At the bottom of the layers: every
module may raise them, and this one imports nothing of hybrid (docs/architecture.md).

dem's own user errors stay in dem, which imports nothing of hybrid: dem.timestep.TimeStepError,
dem.bed.PourError, dem.registry.UnknownLaw.
"""
from __future__ import annotations

from pathlib import Path


class CaseError(ValueError):
    """A user error in a case file or on the command line."""


class OptionError(CaseError):
    """A user error in a command-line option; the message names the option and the fix."""


class DataFileError(CaseError):
    """A file hybrid should read is missing, damaged, foreign or of a later format."""


class MemoryRefused(CaseError):
    """The scene will not fit the memory available; the message has both numbers."""


class StabilityRefused(CaseError):
    """The pre-run check predicts that the case certainly fails and names a better choice."""


class ResultsWriteError(OSError):
    """A results file could not be written (disk full, no permission); the previous one is intact."""

    def __init__(self, path: Path, exc: OSError):
        super().__init__(exc.errno, f"could not write {path}: {exc.strerror or exc}")
        self.path = Path(path)
