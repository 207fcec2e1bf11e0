"""BLAS threads for work made of many small matrices.

A frequency response, a diagnosis or a batch of small factorizations is thousands of products
and factorizations of a few dozen unknowns each. Threaded BLAS (OpenBLAS with one thread per
core by default) only synchronises its threads there: measured on a 2-core machine, the 500
frequencies of the 69-unknown flexible 40 m stack took 0.84 s with two OpenBLAS threads and
0.12 s with one, and a diagnosis of ``mit-stack-a`` 20.6 s against 4.4 s. The functions that do
such work run with one BLAS thread (:func:`one_blas_thread`); large single products elsewhere
keep the library's setting.

Finding the thread pools means listing the process's loaded libraries (about 0.3-0.5 ms, a
seventh of a small stack's whole FRF), so the list is kept and found again only when the
dynamic loader reports that a library was loaded or unloaded since: on glibc systems
``dl_iterate_phdr`` carries the loader's load and unload counts (``dlpi_adds``,
``dlpi_subs``), read in under a microsecond. Where that is not available the pools are listed
at every call, as before. A BLAS loaded after the first call is therefore still limited.
"""

from __future__ import annotations

import ctypes
import functools

from threadpoolctl import ThreadpoolController


class _PhdrInfo(ctypes.Structure):
    """The leading fields of glibc's ``struct dl_phdr_info`` (``<link.h>``)."""
    _fields_ = [("dlpi_addr", ctypes.c_void_p), ("dlpi_name", ctypes.c_char_p), ("dlpi_phdr", ctypes.c_void_p),
                ("dlpi_phnum", ctypes.c_uint16), ("dlpi_adds", ctypes.c_ulonglong),
                ("dlpi_subs", ctypes.c_ulonglong)]


_CALLBACK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(_PhdrInfo), ctypes.c_size_t, ctypes.c_void_p)


class _LoadCounter:
    """The dynamic loader's (loads, unloads) counts, or None where they cannot be read."""

    def __init__(self):
        self._seen = None
        self._fn = None
        try:
            fn = ctypes.CDLL(None).dl_iterate_phdr
        except (AttributeError, OSError):
            return
        fn.argtypes = [_CALLBACK, ctypes.c_void_p]
        fn.restype = ctypes.c_int
        self._fn = fn
        self._callback = _CALLBACK(self._first)   # kept alive with the counter

    def _first(self, info, size, data):
        self._seen = ((info.contents.dlpi_adds, info.contents.dlpi_subs)
                      if size >= ctypes.sizeof(_PhdrInfo) else None)
        return 1   # the counts are the same in every entry: stop at the first

    def __call__(self):
        if self._fn is None:
            return None
        self._seen = None
        self._fn(self._callback, None)
        return self._seen


loader_counts = _LoadCounter()
_cache: dict = {}


def controller() -> ThreadpoolController:
    """The process's thread pools, listed again whenever a library was loaded or unloaded."""
    key = loader_counts()
    if key is None:
        return ThreadpoolController()
    if _cache.get("key") != key:
        _cache["controller"] = ThreadpoolController()
        _cache["key"] = key
    return _cache["controller"]


def one_blas_thread(fn):
    """Decorate ``fn`` to run with the BLAS libraries limited to one thread (restored after)."""
    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        with controller().limit(limits=1, user_api="blas"):
            return fn(*args, **kwargs)
    return wrapped
