"""Per-scene optimisations dealt over the ``torchrun`` ranks (Ch. 3 online runs, Ch. 4 text-to-3D scenes, Ch. 5 fits).

A per-scene optimisation (a NeRF fitted to one scene, one online PlanarNeRF run, one
text-to-3D field) shares nothing with the next scene's, so several processes need no
gradient exchange: :func:`spread` runs scene ``i`` on rank ``i mod W`` and gathers every
rank's results, so each rank gets the whole list in scene order and the chapter's code
after the loop runs as with one process. With one process it is a plain loop.

Each scene's optimisation must depend only on its own inputs (its own seed, not the
global random state left by the previous scene), so that its result is the same on
whichever rank it runs; the chapters' per-scene functions take a per-scene seed.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import torch

from semstruct.core import threads
from semstruct.core.forked import forked_map
from semstruct.core.runtime import Runtime, current
from semstruct.nn.training_run import join_process_group

__all__ = ["local_workers", "side_by_side", "spread", "to_cpu"]

T = TypeVar("T")
R = TypeVar("R")


def to_cpu(value: Any) -> Any:
    """``value`` with every tensor and module moved to the CPU, through dicts, lists, tuples and dataclasses."""
    if isinstance(value, (torch.Tensor, torch.nn.Module)):
        return value.cpu()
    if isinstance(value, dict):
        return {k: to_cpu(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) and not hasattr(value, "_fields"):
        return type(value)(to_cpu(v) for v in value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.replace(value, **{f.name: to_cpu(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init})
    return value


def local_workers(runtime: Runtime) -> int:
    """Forked workers of a one-process :func:`spread`: the threads this job may use, on the CPU; else 1.

    Under an ``auto`` or fixed thread policy (:mod:`semstruct.core.threads`) the count is
    the policy's (this job's share of the cores), not torch's current setting, which a
    notebook may lower for its own small-tensor loops; without a policy or under 0 (torch's
    default) it is torch's thread count. A forked process cannot use its parent's CUDA
    context, so on an accelerator the scenes run one after the other in this process.
    """
    if runtime.device_type != "cpu" or torch.cuda.is_initialized():
        return 1
    policy = threads.installed()
    return max(1, (policy.threads() if policy is not None else 0) or torch.get_num_threads())


def spread(fn: Callable[[T], R], items: Sequence[T], *, runtime: Runtime | None = None, workers: int | None = None) -> list[R]:
    """``[fn(item) for item in items]``, the items dealt over the ``torchrun`` ranks.

    Parameters
    ----------
    fn : callable
        one scene's optimisation; its result is gathered by pickling between this run's
        own processes (never read from a file), so it must be picklable. Tensors and
        modules in dicts, lists, tuples and dataclasses come back on the CPU.
    items : sequence
        the scenes (or their specifications), ``N`` of them.
    runtime : Runtime, optional
        device and processes; defaults to :func:`semstruct.core.runtime.current`. On CUDA
        each rank works on ``cuda:LOCAL_RANK``.
    workers : int, optional
        forked one-thread workers when there is one process (default
        :func:`local_workers`; 1 is a plain loop in this process).

    Returns
    -------
    list
        ``N`` results in item order, on every rank. Rank ``r`` of ``W`` computed items
        ``r, r + W, …``. A result from a one-thread worker can differ in the last bits from
        one computed with more threads.
    """
    runtime = runtime or current()
    items = list(items)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return forked_map(fn, items, workers=local_workers(runtime) if workers is None else workers)
    import torch.distributed as dist

    join_process_group(runtime)
    rank = dist.get_rank()
    if runtime.device_type == "cuda":
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    mine = {i: to_cpu(fn(items[i])) for i in range(rank, len(items), world)}
    gathered: list[dict[int, R] | None] = [None] * world
    dist.all_gather_object(gathered, mine)
    results = {i: r for part in gathered for i, r in (part or {}).items()}
    return [results[i] for i in range(len(items))]


def side_by_side(fn: Callable[[T], R], items: Sequence[T], *, runtime: Runtime | None = None) -> list[R]:
    """``[fn(item) for item in items]`` for independent trainings that each use every ``torchrun`` rank.

    A training that is data-parallel under ``torchrun`` (Ch. 2's four networks, Ch. 4's
    fine-tunes) needs all ranks at once, so there the items run one after the other. With
    one process they run in the forked one-thread workers of :func:`spread`
    (:func:`local_workers`). ``fn``'s result must be picklable.
    """
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        return [fn(item) for item in items]
    return spread(fn, items, runtime=runtime)
