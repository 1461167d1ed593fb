"""hybrid.studies.ensemble with a thread pool (the executor is swappable): a finished task is not run
again, changed arguments are, an exception is reported as "error", is not cached, and does
not stop the other tasks; the progress lines carry the count and an ETA.
"""
import json
from concurrent.futures import ThreadPoolExecutor

from hybrid.studies import ensemble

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


def test_a_result_of_other_code_is_run_again(tmp_path):
    """task.json records the digest of the code that ran the task: a result of other code
    (here the digest of a source tree one byte longer) is not reused, and the progress line
    says why; the digest follows the source files."""
    task = ensemble.Task("t4", "sq", _square, {"x": 4})
    lines = []
    with ThreadPoolExecutor(1) as pool:
        ensemble.run_tasks([task], tmp_path, executor=pool, progress=lines.append)
        path = tmp_path / "t4" / "task.json"
        record = json.loads(path.read_text())
        assert record["code"] == ensemble.code_digest()
        path.write_text(json.dumps({**record, "code": "0" * 64}))
        CALLS.clear()
        rerun = ensemble.run_tasks([task], tmp_path, executor=pool, progress=lines.append)
    assert CALLS == [4] and not rerun[0].cached
    assert "1 finished before by other code: run again" in lines[-2]
    assert json.loads(path.read_text())["code"] == ensemble.code_digest()


def test_code_digest_follows_the_source(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "law.py").write_text("K = 1\n")
    monkeypatch.setattr(ensemble, "SOURCE_ROOT", tmp_path)
    monkeypatch.setattr(ensemble, "CODE_PACKAGES", ("pkg",))
    digests = []
    for text in ("K = 1\n", "K = 2\n", "K = 1\n"):
        (pkg / "law.py").write_text(text)
        ensemble.code_digest.cache_clear()
        digests.append(ensemble.code_digest())
    ensemble.code_digest.cache_clear()
    assert digests[0] != digests[1] and digests[0] == digests[2]
