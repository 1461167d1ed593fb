"""Dask as an executor of :mod:`hybrid.studies.ensemble`: a ``distributed.LocalCluster`` or a running
cluster (``dask scheduler`` plus ``dask worker`` processes), as a concurrent.futures executor.

The local cluster has one worker process per core with one thread each
(``n_workers=cores, threads_per_worker=1``), and every worker process starts with
:data:`hybrid.studies.ensemble.WORKER_ENVIRONMENT` (NUMBA_NUM_THREADS=1 and the BLAS/OpenMP thread
counts 1), set by its Nanny (``env=``) when the process starts, before a task imports numba:
numba's own threads would otherwise oversubscribe the cores the workers already fill.  The
cluster is also started inside that environment: a spawned worker re-imports the parent's
main module (hybrid.cli, which imports numba) before its Nanny sets ``env``, and numba reads
NUMBA_NUM_THREADS when it is imported.  On a
cluster started by hand the workers' environment is theirs: start them with
``NUMBA_NUM_THREADS=1 dask worker ADDRESS --nthreads 1`` (docs/sweep.md); each sweep run
records the numba thread count its worker saw.
"""
from __future__ import annotations

import logging
import os
from concurrent.futures import Executor
from contextlib import contextmanager
from typing import Iterator

from hybrid.core.case import CaseError
from hybrid.studies.ensemble import WORKER_ENVIRONMENT, environment

log = logging.getLogger(__name__)

#: seconds to wait for a scheduler given by --scheduler to answer, and for its first worker
CONNECT_TIMEOUT = 20.0


@contextmanager
def dask_executor(scheduler: str | None = None, workers: int | None = None
                  ) -> Iterator[tuple[Executor, int]]:
    """(executor, number of workers) on a LocalCluster of ``workers`` processes (default: the
    machine's cores), or on the running cluster at ``scheduler`` (tcp://host:port); closed on
    exit (a local cluster is shut down, a running one is left running).  CaseError if the
    scheduler cannot be reached or has no worker."""
    from distributed import Client, LocalCluster  # dask: ~1.1 s to import, only a cluster needs it
    if workers is not None and workers < 1:
        raise CaseError(f"--workers {workers}: at least one worker is needed; leave it out to "
                        f"use every core")
    cluster = None
    if scheduler:
        if workers is not None:
            raise CaseError("--workers sizes the local cluster; with --scheduler the running "
                            "cluster's workers are used: drop --workers")
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise CaseError(f"--scheduler {scheduler}: no Dask scheduler answers there ({exc}); "
                            f"start one with 'dask scheduler' and give its address "
                            f"(tcp://host:8786), or drop --scheduler for a local cluster") from None
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        except TimeoutError:
            client.close()
            raise CaseError(f"--scheduler {scheduler}: the scheduler has no worker after "
                            f"{CONNECT_TIMEOUT:g} s; start some with 'NUMBA_NUM_THREADS=1 dask "
                            f"worker {scheduler} --nthreads 1'") from None
    else:
        n = workers or os.cpu_count() or 1
        with environment(WORKER_ENVIRONMENT):     # inherited at spawn, see the module doc
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   env=dict(WORKER_ENVIRONMENT))
        client = Client(cluster)
    try:
        count = sum(client.nthreads().values())
        log.info("dask: %d worker threads at %s", count, client.scheduler.address)
        yield client.get_executor(), max(1, count)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
