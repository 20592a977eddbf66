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

from semstruct.core.runtime import Runtime, current
from semstruct.nn.training_run import join_process_group

__all__ = ["spread", "to_cpu"]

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


def spread(fn: Callable[[T], R], items: Sequence[T], *, runtime: Runtime | None = None) -> list[R]:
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

    Returns
    -------
    list
        ``N`` results in item order, on every rank. Rank ``r`` of ``W`` computed items
        ``r, r + W, …``.
    """
    runtime = runtime or current()
    items = list(items)
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return [fn(item) for item in items]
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
