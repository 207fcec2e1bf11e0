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
