"""Where the chunks of a sweep run: in process, on a local process pool or on a Dask
cluster. Each chunk is evaluated by :func:`ssstack.studies.metrics.evaluate_chunk_checked`
wherever it runs, so every backend gives the same results, bit for bit, in chunk order.
A worker compiles the sweep once (:func:`ssstack.studies.metrics.compiled_sweep` caches it
per process) and reuses it for every chunk it gets.
"""

from __future__ import annotations

from typing import NamedTuple

from .metrics import evaluate_chunk_checked


class Job(NamedTuple):
    """The arguments every chunk shares: the stack-file data, the parameters, the metrics
    and the frequencies (the leading arguments of :func:`evaluate_chunk_checked`), and
    the path (``"auto"``: compiled where it can be, ``"rebuild"``)."""

    base_data: dict
    parameters: tuple
    metrics: tuple
    freq_hz: object
    path: str = "auto"

    def run(self, chunk: list):
        """The :class:`~ssstack.studies.metrics.ChunkResult` of one chunk."""
        return evaluate_chunk_checked(self.base_data, self.parameters, self.metrics, self.freq_hz, chunk, self.path)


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
        futs = [ex.submit(evaluate_chunk_checked, *job[:4], c, job.path) for c in chunks]
        for fu in futs:
            results.append(fu.result())
            progress.update(results[-1].n_variants)
    return results


def run_on_dask(job: Job, chunks: list, progress: _Progress, scheduler: str) -> list:
    from dask.distributed import Client, as_completed

    with Client(scheduler) as client:
        fut = [client.submit(evaluate_chunk_checked, *job[:4], c, job.path, pure=False) for c in chunks]
        done = {}
        for f in as_completed(fut):
            i = fut.index(f)
            done[i] = f.result()
            progress.update(done[i].n_variants)
    return [done[i] for i in range(len(chunks))]


def run_chunks(job: Job, chunks: list, *, workers: int = 0, scheduler: str | None = None,
               progress: bool = False) -> list:
    """The results of every chunk, in order: a list of
    :class:`~ssstack.studies.metrics.ChunkResult` (its ``columns``: a float array per metric).

    Parameters
    ----------
    job : Job
    chunks : list of lists of parameter dicts
    workers : int
        0 in process; N > 0 a local process pool of N workers.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``): chunks are submitted with
        ``dask.distributed.Client``.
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
