"""Where the chunks of a sweep run: in process, on a local process pool or on a Dask
cluster. Each chunk is evaluated by :func:`ssstack.studies.metrics.evaluate_chunk_checked`
wherever it runs, so every backend gives the same results, bit for bit, in chunk order.
A worker compiles the sweep once (:func:`ssstack.studies.metrics.compiled_sweep` caches it
per process) and reuses it for every chunk it gets.

On Dask, a task carries the :class:`Job` (what every chunk shares: stack-file data,
parameters, metrics, frequencies; a few kilobytes, cheaper to send with each of the few tasks
than to scatter first, a round trip to every worker) and its :class:`Chunk` (its variants'
parameter values as columns), each as one object: Dask does not walk their thousands of
entries when it submits the task. The workers' BLAS runs on one thread (the Dask nanny's
default environment), as the chunk evaluation wants it.
"""

from __future__ import annotations

from dataclasses import dataclass

from reduction.heap import heap_temporaries

from .metrics import evaluate_chunk_checked
from .spec import column_rows


@dataclass(frozen=True)
class Job:
    """The arguments every chunk shares: the stack-file data, the parameters, the metrics
    and the frequencies (the leading arguments of :func:`evaluate_chunk_checked`), the path
    (``"auto"``: compiled where it can be, ``"rebuild"``), the compiled path's engine and
    kernel threads (:func:`ssstack.studies.batch.evaluate_compiled`). Not a tuple: Dask takes
    it as one value (a few kilobytes pickled), without walking the stack-file data."""

    base_data: dict
    parameters: tuple
    metrics: tuple
    freq_hz: object
    path: str = "auto"
    engine: str = "auto"
    threads: int = 1

    def run(self, chunk: "Chunk"):
        """The :class:`~ssstack.studies.metrics.ChunkResult` of one chunk."""
        return evaluate_chunk_checked(self.base_data, self.parameters, self.metrics, self.freq_hz, chunk.rows(),
                                      self.path, engine=self.engine, threads=self.threads)


@dataclass(frozen=True)
class Chunk:
    """A chunk of a sweep's variants: their parameter values as columns ({name: values},
    a slice of :func:`ssstack.studies.spec.variant_columns`) and their number."""

    columns: dict
    size: int

    def __len__(self) -> int:
        return self.size

    def rows(self) -> list:
        """The variants as parameter dicts."""
        return column_rows(self.columns, 0, self.size)

    @property
    def nbytes(self) -> int:
        """About what the chunk takes to send (an array's bytes; 16 a value in a list)."""
        return sum(v.nbytes if hasattr(v, "nbytes") else 16 * len(v) for v in self.columns.values())


def chunks_of(columns: dict, n: int, size: int) -> list:
    """The ``n`` variants of ``columns`` cut into :class:`Chunk` s of ``size`` (the last one
    shorter)."""
    return [Chunk({k: v[a:min(n, a + size)] for k, v in columns.items()}, min(n, a + size) - a)
            for a in range(0, n, size)]


def run_job(job: Job, chunk: Chunk):
    """``job.run(chunk)``: the function a pool or a Dask worker runs (with the chunk's
    temporaries kept on the heap, :func:`reduction.heap.heap_temporaries`)."""
    with heap_temporaries():
        return job.run(chunk)


class _Progress:
    """A tqdm bar counting variants, or nothing."""

    def __init__(self, total: int, show: bool):
        self.bar = None
        if show:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit="variant")

    def update(self, n: int) -> None:
        if self.bar:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar:
            self.bar.close()


def run_in_process(job: Job, chunks: list, progress: _Progress) -> list:
    results = []
    for c in chunks:
        results.append(job.run(c))
        progress.update(len(c))
    return results


def run_in_pool(job: Job, chunks: list, progress: _Progress, workers: int) -> list:
    from concurrent.futures import ProcessPoolExecutor

    results = []
    with ProcessPoolExecutor(max_workers=workers) as ex:
        futs = [ex.submit(run_job, job, c) for c in chunks]
        for fu in futs:
            results.append(fu.result())
            progress.update(results[-1].n_variants)
    return results


def run_on_dask(job: Job, chunks: list, progress: _Progress, scheduler) -> list:
    """The chunks on a Dask scheduler: an address (connected for this call, closed after) or a
    ``distributed.Client`` (used as it is and left open). The tasks go in a few ``map`` s of
    up to :data:`GROUP_BYTES` each: the client batches what it sends the scheduler 10 ms
    apart, so tasks submitted one by one after the first waited 10 ms (the second worker
    started that much after the first), and Dask warns about a graph over 10 MB. Without a
    progress bar the results come in one ``gather`` (one request per worker); with one, as
    each task completes (a request per task: about 1.5 ms more of the client's CPU each)."""
    from contextlib import nullcontext

    from dask.distributed import Client, as_completed

    with Client(scheduler, set_as_default=False) if isinstance(scheduler, str) else nullcontext(scheduler) as client:
        fut = [f for g in _groups(chunks, GROUP_BYTES) for f in client.map(run_job, [job] * len(g), g, pure=False)]
        if progress.bar is None:
            return client.gather(fut)
        order = {f.key: i for i, f in enumerate(fut)}
        done = {}
        for f, r in as_completed(fut, with_results=True, loop=client.loop):
            done[order[f.key]] = r
            progress.update(r.n_variants)
    return [done[i] for i in range(len(chunks))]


#: The most chunk data a Dask submission carries (Dask warns above 10 MB).
GROUP_BYTES = 4 << 20


def _groups(chunks: list, limit: int):
    """Consecutive chunks in groups of at most ``limit`` bytes (at least one chunk each)."""
    group, size = [], 0
    for c in chunks:
        if group and size + c.nbytes > limit:
            yield group
            group, size = [], 0
        group.append(c)
        size += c.nbytes
    if group:
        yield group


def run_chunks(job: Job, chunks: list, *, workers: int = 0, scheduler=None, progress: bool = False) -> list:
    """The results of every chunk, in order: a list of
    :class:`~ssstack.studies.metrics.ChunkResult` (its ``columns``: a float array per metric).

    Parameters
    ----------
    job : Job
    chunks : list of Chunk
    workers : int
        0 in process; N > 0 a local process pool of N workers.
    scheduler : str or distributed.Client, optional
        A Dask scheduler address (``tcp://host:port``), connected for this call, or a
        connected ``distributed.Client``, which several sweeps can share (connecting and
        closing cost about 25 ms a sweep, a tenth of a 10^3-variant sweep on 2 workers).
    progress : bool
        Show a tqdm progress bar.
    """
    bar = _Progress(sum(len(c) for c in chunks), progress)
    try:
        if scheduler:
            return run_on_dask(job, chunks, bar, scheduler)
        if workers and workers > 0:
            return run_in_pool(job, chunks, bar, workers)
        return run_in_process(job, chunks, bar)
    finally:
        bar.close()
