"""The statuses a run ends with (summary.json "status"), in one place.

A run ends ``settled`` (the pile came to rest) or ``t_end`` (it reached its end time): both
are finished, and only they write ``final_state.npz`` (hybrid.core.layout) and exit 0.  An
``interrupted`` run (SIGINT, SIGTERM) continues with ``hybrid run --resume``; a ``failed``
one (NaN, energy blow-up, a diverging disturbance, a grain leaving the base) or a
``crashed`` one (an exception) keeps its last good state and last periodic checkpoint.
The ensemble of a sweep adds ``error`` (a task that raised) and ``refused`` (a case the
pre-run checks refused) for tasks that never became a run.

Members are strings (``Status.SETTLED == "settled"``), so a status read back from a
summary or a checkpoint compares with them as it is.
"""
from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    SETTLED = "settled"
    T_END = "t_end"
    INTERRUPTED = "interrupted"
    FAILED = "failed"
    CRASHED = "crashed"


#: a run that came to its end: it settled or reached t_end
FINISHED = frozenset({Status.SETTLED, Status.T_END})
#: statuses a checkpoint is written for (a failed or crashed run keeps its last good one)
RESUMABLE = FINISHED | {Status.INTERRUPTED}
