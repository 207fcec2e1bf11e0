"""BLAS threads for work made of many small matrices.

A frequency response, a diagnosis or a batch of small factorizations is thousands of products
and factorizations of a few dozen unknowns each. Threaded BLAS (OpenBLAS with one thread per
core by default) only synchronises its threads there: measured on a 2-core machine, the 500
frequencies of the 69-unknown flexible 40 m stack took 0.84 s with two OpenBLAS threads and
0.12 s with one, and a diagnosis of ``mit-stack-a`` 20.6 s against 4.4 s. The functions that do
such work run with one BLAS thread (:func:`one_blas_thread`); large single products elsewhere
keep the library's setting.
"""

from __future__ import annotations

import functools

from threadpoolctl import ThreadpoolController


@functools.lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    """The thread pools of the process, found at the first limited call: listing them reads the loaded
    libraries (a fraction of a millisecond to a millisecond and a half per call, a fifth of a small stack's
    whole FRF). numpy's and scipy's BLAS are loaded by then (this package imports both); a BLAS loaded later
    still would keep its own setting."""
    return ThreadpoolController()


def one_blas_thread(fn):
    """Decorate ``fn`` to run with the BLAS libraries limited to one thread (restored after)."""
    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        with _controller().limit(limits=1, user_api="blas"):
            return fn(*args, **kwargs)
    return wrapped
