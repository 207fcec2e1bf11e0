"""Candidates screened and fitted side by side: a pool of forked worker processes.

A diagnosis evaluates many independent candidates (each a few solves or low-rank updates and a
short least-squares fit); :func:`pmap` spreads them over the machine's cores. The workers are
*forked*: they start with the diagnosis's state as it is (the problem, the current model, its
factorizations), so nothing but the results crosses between processes, and the results are
plain numbers and arrays (no candidate, whose effect maker is a closure). Where forking is not
available, or other threads run (forking them is unsafe), or there is one core or one item,
the items are evaluated in process, in order. Either way the results are those of the same
functions on the same inputs, in the same order.

The number of workers is ``SSSTACK_WORKERS`` if set (``0`` or ``auto``: the cores this process
may use, at most :data:`MAX_WORKERS`); by default ``1``, in process. The pool is opt-in because a
worker's caches do not flow back: which candidates are evaluated by a low-rank update of a kept
factorization and which by a direct solve then depends on the split, and the two differ at
round-off, which a data set whose TFs are zero by symmetry can amplify into a different local
minimum of a fit (seen on a sensor offset of 40m-cubes). In process the path is one and the
results repeat exactly.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
from typing import Callable, Sequence

MAX_WORKERS = 4
"""Workers by default at most (a diagnosis has a few dozen candidates per step)."""

_TASK: tuple | None = None          # (function, items, counter) of the running pmap, inherited by the workers


def workers() -> int:
    """How many workers :func:`pmap` uses (see the module's description)."""
    env = os.environ.get("SSSTACK_WORKERS", "").strip().lower()
    if env not in ("0", "auto"):
        try:
            return max(1, int(env)) if env else 1
        except ValueError:
            return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:           # (not on Linux)
        cores = os.cpu_count() or 1
    return max(1, min(MAX_WORKERS, cores))


def _call(i: int):
    fn, items, counter = _TASK
    n0, u0 = (counter.n, counter.updates) if counter is not None else (0, 0)
    out = fn(items[i])
    if counter is None:
        return out, 0, 0
    return out, counter.n - n0, counter.updates - u0


def can_fork() -> bool:
    """Whether worker processes may be forked here (the ``fork`` start method, no other thread)."""
    return "fork" in mp.get_all_start_methods() and threading.active_count() == 1


def pmap(fn: Callable, items: Sequence, counter=None, n_workers: int | None = None) -> list:
    """``[fn(x) for x in items]``, on forked workers when there are several cores and items.

    Parameters
    ----------
    fn : callable
        Evaluated on each item; it must return numbers, arrays, tuples of them or ``None``.
    items : sequence
    counter : SolveCount, optional
        The problem's tally of solves, to which the workers' solves and updates are added.
    n_workers : int, optional
        Workers (default :func:`workers`).
    """
    global _TASK
    n = workers() if n_workers is None else n_workers
    items = list(items)
    if n <= 1 or len(items) < 2 or _TASK is not None or not can_fork():
        return [fn(x) for x in items]
    _TASK = (fn, items, counter)
    try:
        with mp.get_context("fork").Pool(min(n, len(items))) as pool:
            got = pool.map(_call, range(len(items)), chunksize=1)
    finally:
        _TASK = None
    out = []
    for res, dn, du in got:
        if counter is not None:
            counter.n += dn
            counter.updates += du
        out.append(res)
    return out
