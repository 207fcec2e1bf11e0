"""Temporaries of many small-matrix batches kept on the heap, where a process's allocator
settings would hand each one back to the system.

A batch of small systems allocates arrays of a few hundred kilobytes to a few megabytes and
frees them, batch after batch. glibc keeps such blocks on its heap for reuse (its mmap
threshold rises to the largest block freed) unless a ``MALLOC_*`` setting turns that off. The
Dask nanny sets ``MALLOC_TRIM_THRESHOLD_=65536`` in every worker's environment (to give
memory back between tasks); with it, every block of 128 KiB or more is a fresh ``mmap``,
whose pages fault in on first touch and are unmapped on free. Measured on a 10^4-variant
sweep chunk of 40m-cubes: 340 000 page faults against 45 000 in process, 0.45 s of kernel time
in 3.7 s. :func:`heap_temporaries` keeps the blocks on the heap while its work runs and
returns the heap to the system (``malloc_trim``) when the last such work in the process ends,
so the process holds no more memory between tasks than the setting asks.
"""

from __future__ import annotations

import os
import threading
from contextlib import contextmanager
from functools import lru_cache

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3       # glibc's mallopt parameters (malloc.h)
_HEAP_LOCK = threading.Lock()
_HEAP_USERS: list = []                              # chunks running in this process's threads


@contextmanager
def heap_temporaries():
    """Within: blocks up to 32 MiB come from the heap and stay there for reuse; after (when
    no other thread of the process is within): the process's ``MALLOC_TRIM_THRESHOLD_`` and
    ``MALLOC_MMAP_THRESHOLD_`` (or glibc's 128 KiB) back, and the heap trimmed. Only with
    glibc and where ``MALLOC_TRIM_THRESHOLD_`` is set; a no-op elsewhere (glibc's default
    already keeps the blocks)."""
    libc = _glibc() if "MALLOC_TRIM_THRESHOLD_" in os.environ else None
    if libc is None:
        yield
        return
    with _HEAP_LOCK:
        if not _HEAP_USERS:
            libc.mallopt(_M_MMAP_THRESHOLD, 32 << 20)
            libc.mallopt(_M_TRIM_THRESHOLD, 1 << 30)
        _HEAP_USERS.append(1)
    try:
        yield
    finally:
        with _HEAP_LOCK:
            _HEAP_USERS.pop()
            if not _HEAP_USERS:          # the last chunk of a worker's threads: Dask's settings back
                libc.mallopt(_M_TRIM_THRESHOLD, _env_int("MALLOC_TRIM_THRESHOLD_", 128 << 10))
                libc.mallopt(_M_MMAP_THRESHOLD, _env_int("MALLOC_MMAP_THRESHOLD_", 128 << 10))
                libc.malloc_trim(0)


def _env_int(name: str, default: int) -> int:
    try:
        return int(os.environ.get(name, default))
    except ValueError:
        return default


@lru_cache(maxsize=1)
def _glibc():
    """The C library if it is glibc (it has ``mallopt`` and ``malloc_trim``), else None."""
    import ctypes
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
        libc.malloc_trim.argtypes = [ctypes.c_size_t]
        return libc
    except (OSError, AttributeError):
        return None
