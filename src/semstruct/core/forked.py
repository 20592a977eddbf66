"""Independent jobs of one process run side by side in forked one-thread workers.

On a CPU, several one-thread torch jobs side by side give more throughput than one job on
every core (on the 2-core reference machine 1.2–1.6× for the chapters' trainings,
``benchmarks/bench_threads.py``). :func:`forked_map` runs ``fn`` over a list of items in
that many forked processes: the function and the items reach the workers through fork
(nothing is pickled on the way in, so closures and lambdas work), only each item's index
goes through the pipe, and the results come back pickled between this run's own processes
(never read from a file). A worker that dies (out of memory, killed) fails the whole map
with :class:`concurrent.futures.process.BrokenProcessPool` instead of hanging it.

Inside a worker every further :func:`forked_map` is a plain loop, so nested parallel
sections never oversubscribe the cores.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TypeVar

from semstruct.core.progress import tqdm

__all__ = ["forked_map", "in_worker"]

T = TypeVar("T")
R = TypeVar("R")

# The function and items of the running map, inherited by its workers through fork.
_SHARED: dict = {}
_IN_WORKER = False


def in_worker() -> bool:
    """True inside a worker of :func:`forked_map`."""
    return _IN_WORKER


def _init(threads: int) -> None:
    global _IN_WORKER
    from semstruct.core.threads import fixed_in_forked_worker

    _IN_WORKER = True
    fixed_in_forked_worker(threads)


def _call(index: int):
    return index, _SHARED["fn"](_SHARED["items"][index])


def forked_map(
    fn: Callable[[T], R], items: Sequence[T], *, workers: int, threads: int = 1, desc: str | None = None
) -> list[R]:
    """``[fn(item) for item in items]`` in up to ``workers`` forked processes of ``threads`` torch threads each.

    Parameters
    ----------
    fn : callable
        one job; it must not rely on side effects in this process (a worker's changes to
        shared state are lost) and its result must be picklable.
    items : sequence
        the jobs, ``N`` of them. Workers take them in this order, so put the longest first.
    workers : int
        processes at most; with 1 (or one item, or inside a worker) this is a plain loop in
        this process with its own thread setting.
    threads : int
        torch threads per worker.
    desc : str, optional
        a progress bar over the finished jobs.

    Returns
    -------
    list
        ``N`` results in item order. A job's result can differ in the last bits from the
        plain loop's when this process runs with another thread count.
    """
    items = list(items)
    if workers < 1 or threads < 1:
        raise ValueError(f"workers and threads must be at least 1, got workers={workers}, threads={threads}")
    if workers == 1 or len(items) <= 1 or _IN_WORKER:
        return [fn(item) for item in tqdm(items, desc=desc, disable=desc is None, leave=False)]
    if _SHARED:
        raise RuntimeError("forked_map is not re-entrant from the main process while a map runs")
    _SHARED.update(fn=fn, items=items)
    results: dict[int, R] = {}
    try:
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(min(workers, len(items)), mp_context=context, initializer=_init, initargs=(threads,)) as pool:
            futures = [pool.submit(_call, i) for i in range(len(items))]
            try:
                for future in tqdm(as_completed(futures), total=len(items), desc=desc, disable=desc is None, leave=False):
                    index, result = future.result()
                    results[index] = result
            except BaseException:
                for future in futures:  # the first failure ends the map: the jobs not started are dropped
                    future.cancel()
                raise
    finally:
        _SHARED.clear()
    return [results[i] for i in range(len(items))]
