"""hybrid.ensemble with a thread pool (the executor is swappable): a finished task is not run
again, changed arguments are, an exception is reported as "error", is not cached, and does
not stop the other tasks; the progress lines carry the count and an ETA.
"""
import json
from concurrent.futures import ThreadPoolExecutor

from hybrid import ensemble

CALLS = []


def _square(out_dir, x):
    CALLS.append(x)
    if x < 0:
        raise ValueError("negative")
    return {"status": "done", "y": x * x}


def test_ensemble_reuses_finished_tasks_and_reports_exceptions(tmp_path):
    tasks = [ensemble.Task(f"t{x}", "sq", _square, {"x": x}) for x in (2, 3, -1)]
    lines = []
    with ThreadPoolExecutor(2) as pool:
        first = ensemble.run_tasks(tasks, tmp_path, executor=pool, workers=2, progress=lines.append)
        assert [o.result.get("y") for o in first] == [4, 9, None]
        assert first[2].result["status"] == "error" and "negative" in first[2].result["message"]
        assert sorted(CALLS) == [-1, 2, 3]
        assert any("ETA" in l and "3/3 done, 1 failed" in l for l in lines)
        CALLS.clear()
        again = ensemble.run_tasks(tasks[:2] + [ensemble.Task("t2b", "sq", _square, {"x": 5})]
                                   + [tasks[2]], tmp_path, executor=pool, workers=2,
                                   progress=lines.append)
    assert sorted(CALLS) == [-1, 5]                          # t2, t3 reused; the error reruns
    assert [o.cached for o in again] == [True, True, False, False]
    assert json.loads((tmp_path / "t3" / "task.json").read_text())["result"]["y"] == 9
    changed = [ensemble.Task("t2", "sq", _square, {"x": 7})]
    with ThreadPoolExecutor(1) as pool:
        assert ensemble.run_tasks(changed, tmp_path, executor=pool)[0].result["y"] == 49


def _numba_threads():
    import numba
    return numba.config.NUMBA_NUM_THREADS


def test_process_pool_workers_run_one_numba_thread_each():
    import os
    before = os.environ.get("NUMBA_NUM_THREADS")
    pool = ensemble.process_pool(2)
    try:
        assert os.environ.get("NUMBA_NUM_THREADS") == before     # the parent is left as it was
        assert [pool.submit(_numba_threads).result() for _ in range(4)] == [1] * 4
    finally:
        pool.shutdown()
