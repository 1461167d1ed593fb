"""Run many independent tasks (simulations) in worker processes, cached per task, with an ETA.

A :class:`Task` names a picklable top-level function and its JSON-able keyword
arguments.  :func:`run_tasks` gives every task its own folder ``root/<key>/``
and calls ``fn(out_dir=that folder, **kwargs)`` in a worker; the function
returns a JSON-able dict (its result).  When it returns, ``task.json`` (the
arguments, the digest of the code that ran it, the result and the wall time) is
written into the folder; a later call with the same arguments and the same code
finds it and reuses the result without running the task again, so an
interrupted ensemble continues where it stopped, and a result of code since
changed (an upgrade, a fix) is run again rather than mixed in.  A task
whose function raised is reported with status "error" and the exception text,
never stops the others, and is not cached (it runs again next time).

The executor is anything with ``submit(fn, *args, **kwargs) -> Future`` in the
sense of :mod:`concurrent.futures`: :func:`process_pool` by default (spawned
processes with one numba thread each, so that workers do not oversubscribe
the cores), a thread pool, or a Dask client's ``get_executor()`` (:mod:`hybrid.studies.cluster`).
A task whose worker died (a broken pool, Dask's KilledWorker) is an "error" like one that
raised.
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import multiprocessing
import os
import time
import traceback
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

import hybrid
from hybrid.core import results
from hybrid.core.layout import ChartRunFolder

log = logging.getLogger(__name__)

#: Environment of each worker process: one numba thread per worker (the
#: workers themselves fill the cores).  It must be in place before numba is
#: imported, which happens while the worker imports the parent's main module.
WORKER_ENVIRONMENT = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
#: Statuses (a result's "status") counted as failed in the progress line ("refused": the
#: pre-run stability check refused the run's case).
FAILED = ("error", "failed", "crashed", "refused")
#: Statuses not cached: the task runs again next time (an exception, Ctrl-C).
NOT_CACHED = ("error", "interrupted")


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(out_dir=root/key, **kwargs)`` -> JSON-able dict.

    key: unique name, also the task's folder; group: tasks of one group cost
    about the same wall time (the ETA uses it); fn: a module-level function
    (workers import it); kwargs: JSON-able arguments (compared to the cache).
    """
    key: str
    group: str
    fn: Callable[..., dict]
    kwargs: dict = field(default_factory=dict)


@dataclass
class Outcome:
    """What became of one task: its result dict, wall time (s) and whether it was cached."""
    task: Task
    result: dict
    wall_seconds: float
    cached: bool


@contextmanager
def environment(values: dict[str, str]):
    """os.environ with ``values`` set, restored on exit: processes spawned inside inherit them."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes, each started with WORKER_ENVIRONMENT.

    The processes are started here (a spawn pool starts all its workers at the
    first submit), inside the changed environment, which is restored at once.
    """
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    with environment(WORKER_ENVIRONMENT):
        pool.submit(os.getpid).result()
    return pool


#: the packages whose source decides a task's result, and the folder that holds them (found
#: from the hybrid package, not from this module's depth in it)
CODE_PACKAGES = ("dem", "fluid_ref", "hybrid")
SOURCE_ROOT = Path(hybrid.__file__).resolve().parent.parent


@lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 of the source files (.py) of CODE_PACKAGES, in path order: the code of a result."""
    h = hashlib.sha256()
    for package in CODE_PACKAGES:
        for path in sorted((SOURCE_ROOT / package).rglob("*.py")):
            h.update(path.relative_to(SOURCE_ROOT).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def _jsonable(spec: dict) -> Any:
    """The task's arguments as JSON would give them back (tuples become lists, ...)."""
    return json.loads(json.dumps(spec))


def cached_outcome(task: Task, root: Path) -> Outcome | None:
    """The finished result of ``task`` in root/key/task.json, if it ran with the same arguments
    and the same code (code_digest)."""
    record = _record(task, root)
    if record is None or record.get("code") != code_digest():
        return None
    return Outcome(task, record["result"], record["wall_seconds"], True)


def _record(task: Task, root: Path) -> dict | None:
    """root/key/task.json if it holds a result of ``task``'s arguments (of any code)."""
    try:
        record = json.loads(ChartRunFolder(Path(root) / task.key).task.read_text())
    except (OSError, ValueError):
        return None
    return record if record.get("kwargs") == _jsonable(task.kwargs) else None


def _call(fn, out_dir: str, kwargs: dict) -> tuple[dict, float]:
    """Worker side: run one task; an exception becomes a result with status "error"."""
    t0 = time.perf_counter()
    try:
        result = fn(out_dir=out_dir, **kwargs)
    except Exception as exc:                      # noqa: BLE001 - reported, the others go on
        result = {"status": "error", "message": f"{type(exc).__name__}: {exc}",
                  "traceback": traceback.format_exc()}
    return result, time.perf_counter() - t0


def _store(task: Task, root: Path, result: dict, wall: float) -> None:
    folder = ChartRunFolder(Path(root) / task.key)
    folder.path.mkdir(parents=True, exist_ok=True)
    results.write_text(folder.task, json.dumps({"key": task.key, "group": task.group,
                                                "kwargs": _jsonable(task.kwargs),
                                                "code": code_digest(), "result": result,
                                                "wall_seconds": wall}, indent=1))


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    m, s = divmod(int(round(seconds)), 60)
    return f"{m}m{s:02d}s" if m else f"{s}s"


class _Eta:
    """Time left (s): each unfinished task costs the mean wall time of its group's finished
    tasks (of all finished tasks if its group has none yet), spread over ``workers``."""

    def __init__(self, workers: int):
        self.workers = max(1, workers)
        self.walls: dict[str, list[float]] = {}

    def add(self, group: str, wall: float) -> None:
        self.walls.setdefault(group, []).append(wall)

    def left(self, pending: list[Task]) -> float:
        every = [w for ws in self.walls.values() for w in ws]
        if not every:
            return math.nan
        fallback = sum(every) / len(every)
        total = sum(sum(self.walls[t.group]) / len(self.walls[t.group]) if t.group in self.walls
                    else fallback for t in pending)
        return total / self.workers


def run_tasks(tasks: list[Task], root: Path, executor: Executor | None = None,
              workers: int | None = None, progress: Callable[[str], None] = log.info,
              label: str = "tasks") -> list[Outcome]:
    """Run (or reuse) every task; returns their outcomes in the order of ``tasks``.

    executor: None for a :func:`process_pool` of ``workers`` processes (default:
    the machine's cores), made here and shut down at the end; a given executor
    is used as it is and left open.  workers: the parallelism, for the ETA.
    progress(line) receives a line per finished task: done / total, failed,
    elapsed, ETA.  Results with a status in NOT_CACHED are not stored.
    """
    root = Path(root)
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError("task keys must be unique: " + ", ".join(sorted({k for k in keys if keys.count(k) > 1})))
    workers = workers or os.cpu_count() or 1
    outcomes: dict[str, Outcome] = {}
    eta = _Eta(workers)
    for t in tasks:
        hit = cached_outcome(t, root)
        if hit is not None:
            outcomes[t.key] = hit
            eta.add(t.group, hit.wall_seconds)
    todo = [t for t in tasks if t.key not in outcomes]
    stale = sum(_record(t, root) is not None for t in todo)
    progress(f"{label}: {len(tasks)} in all, {len(outcomes)} finished before (reused), "
             f"{len(todo)} to run on {workers} workers"
             + (f" ({stale} finished before by other code: run again)" if stale else ""))
    if not todo:
        return [outcomes[k] for k in keys]
    own = executor is None
    pool = process_pool(workers) if own else executor
    start = time.perf_counter()
    failed = 0
    try:
        futures: dict[Future, Task] = {}
        for t in todo:
            out_dir = root / t.key
            out_dir.mkdir(parents=True, exist_ok=True)
            futures[pool.submit(_call, t.fn, str(out_dir), t.kwargs)] = t
        pending = list(todo)
        for fut in as_completed(futures):
            t = futures[fut]
            try:
                result, wall = fut.result()
            except Exception as exc:             # noqa: BLE001 - _call catches the task's own
                why = "died" if isinstance(exc, BrokenProcessPool) else "could not run the task"
                result, wall = {"status": "error", "message": f"the worker process {why} "
                                f"({type(exc).__name__}: {exc})"}, 0.0
            status = result.get("status")
            if status not in NOT_CACHED:
                _store(t, root, result, wall)
                eta.add(t.group, wall)
            failed += status in FAILED
            outcomes[t.key] = Outcome(t, result, wall, False)
            pending.remove(t)
            why = f" ({result.get('message')})" if status in FAILED else ""
            progress(f"{label}: {len(tasks) - len(pending)}/{len(tasks)} done, {failed} failed | "
                     f"elapsed {_clock(time.perf_counter() - start)} | ETA "
                     f"{_clock(eta.left(pending))} | {t.key}: {status} in {wall:.1f} s{why}")
    finally:
        if own:
            pool.shutdown(wait=True, cancel_futures=True)
    return [outcomes[k] for k in keys]
