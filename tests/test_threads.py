"""Work made of many small matrices runs with one BLAS thread, and the setting is restored."""

from threadpoolctl import threadpool_info, threadpool_limits

from reduction.threads import one_blas_thread


def _blas_threads():
    return [d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"]


def test_one_blas_thread_inside_and_restored_after():
    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        seen = one_blas_thread(_blas_threads)()
        assert all(n == 1 for n in seen)
        assert _blas_threads() == before


def test_pools_listed_again_after_a_library_loads(monkeypatch):
    from reduction import threads
    counts = iter([(1, 0), (1, 0), (2, 0)])
    monkeypatch.setattr(threads, "loader_counts", lambda: next(counts))
    monkeypatch.setattr(threads, "_cache", {})
    first = threads.controller()
    assert threads.controller() is first          # nothing loaded: the same list
    assert threads.controller() is not first      # a library loaded: listed again


def test_loader_counts_move_when_a_library_loads():
    import subprocess
    import sys
    code = ("from reduction.threads import loader_counts; a = loader_counts(); import sqlite3; "
            "b = loader_counts(); print(a is None or b[0] > a[0])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
