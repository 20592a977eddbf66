"""The one runner every heavy training goes through: device, precision, DDP, checkpoints, resume, reuse.

A training loop keeps its own step (its batches, its loss) and hands the rest to a
:class:`TrainingRun`:

* **device and precision** from :func:`semstruct.core.runtime.current`: the run's
  :attr:`TrainingRun.device`, :meth:`TrainingRun.autocast` around the forward pass and
  :meth:`TrainingRun.step` for backward, gradient clipping and the optimizer (with a
  gradient scaler at ``16-mixed``). Data stay on the CPU until a batch is made.
* **several processes** under ``torchrun``: when ``WORLD_SIZE`` > 1 the run joins the
  process group (NCCL on CUDA, gloo on the CPU), :meth:`TrainingRun.distributed` wraps
  the module whose ``forward`` returns the loss in
  :class:`~torch.nn.parallel.DistributedDataParallel` (batch norm becomes
  :class:`~torch.nn.SyncBatchNorm` on CUDA, so its statistics are the global batch's), and
  :meth:`TrainingRun.shard` gives each rank its rows of the global batch. Every rank draws
  the same global batch from the same seed, so the gradient DDP averages is the gradient
  of the global batch's mean loss: the same training as one process, whatever the number
  of processes.
* **checkpoints, resume and reuse** in the runtime's checkpoint folder, keyed by a hash of
  the training's name, configuration, inputs, the tracked modules' initial weights, the
  precision and the code it runs (:func:`semstruct.core.source_digest.code_digest`).
  :meth:`TrainingRun.restore` loads a finished training instead of running it again,
  or resumes a killed one from its last checkpoint (weights, optimizer, gradient scaler,
  the torch and numpy random states, the step and the loop's own state), so the resumed
  run ends where the uninterrupted one would. Files are written atomically by rank 0.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from torch import nn

from semstruct.core.atomic import atomic_outputs
from semstruct.core.checkpoint import load_checkpoint
from semstruct.core.runtime import Runtime, current
from semstruct.core.source_digest import code_digest
from semstruct.core.threads import refresh as refresh_threads

__all__ = ["TrainingRun", "fingerprint", "join_process_group", "FORMAT"]

FORMAT = "semstruct-training-checkpoint-1"
T = TypeVar("T")


def _feed(digest: "hashlib._Hash", item: Any) -> None:
    if isinstance(item, torch.Tensor):
        item = item.detach().cpu()
        digest.update(f"tensor{item.dtype}{tuple(item.shape)}".encode())
        digest.update(item.reshape(-1).contiguous().view(torch.uint8).numpy().tobytes() if item.numel() else b"")
    elif isinstance(item, np.ndarray):
        digest.update(f"array{item.dtype}{item.shape}".encode())
        digest.update(np.ascontiguousarray(item).tobytes())
    elif isinstance(item, Mapping):
        digest.update(b"{")
        for key in sorted(item, key=str):
            _feed(digest, str(key))
            _feed(digest, item[key])
        digest.update(b"}")
    elif isinstance(item, (list, tuple)):
        digest.update(f"[{len(item)}".encode())
        for element in item:
            _feed(digest, element)
        digest.update(b"]")
    elif dataclasses.is_dataclass(item) and not isinstance(item, type):
        _feed(digest, type(item).__qualname__)
        _feed(digest, {f.name: getattr(item, f.name) for f in dataclasses.fields(item)})
    elif isinstance(item, np.generic):
        _feed(digest, item.item())
    elif item is None or isinstance(item, (bool, int, float, str, Path)):
        digest.update(f"{type(item).__name__}:{item!r}".encode())
    else:
        raise TypeError(f"cannot fingerprint a {type(item).__name__}; pass tensors, arrays, dataclasses, containers or scalars")


def _plain(value: Any) -> Any:
    """``value`` with numpy scalars as Python numbers, so that ``torch.load(weights_only=True)`` reads it back."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {key: _plain(v) for key, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_plain(v) for v in value)
    return value


def fingerprint(*items: Any) -> str:
    """SHA-256 of nested configuration and data: tensors and arrays by dtype, shape and bytes.

    Parameters
    ----------
    *items
        tensors, numpy arrays, dataclasses, mappings, sequences, scalars, strings or paths.

    Returns
    -------
    str
        64 hex digits.

    Raises
    ------
    TypeError
        for an object of another kind (its hash would not be stable).
    """
    digest = hashlib.sha256()
    for item in items:
        _feed(digest, item)
    return digest.hexdigest()


@dataclass
class _Tracked:
    modules: dict[str, nn.Module] = field(default_factory=dict)
    optimizers: dict[str, torch.optim.Optimizer] = field(default_factory=dict)
    schedulers: dict[str, Any] = field(default_factory=dict)
    generators: dict[str, torch.Generator] = field(default_factory=dict)
    numpy_rngs: dict[str, np.random.Generator] = field(default_factory=dict)


def join_process_group(runtime: Runtime) -> None:
    """Join the ``torchrun`` process group once per process (``env://`` rendezvous)."""
    import torch.distributed as dist

    if dist.is_initialized() or int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return
    backend = "nccl" if runtime.device_type == "cuda" else "gloo"
    dist.init_process_group(backend=backend)


class TrainingRun:
    """Device, precision, processes and checkpoints of one training (see the module docstring).

    Parameters
    ----------
    name : str
        the training's name, also its checkpoint folder's prefix (``"ch4_base"``).
    config
        the training's settings (a dataclass or mapping); part of the key.
    inputs
        its training data (tensors, arrays, captions …); part of the key.
    code : str
        the module that holds the loop; its import closure is part of the key.
    runtime : Runtime, optional
        defaults to :func:`semstruct.core.runtime.current`; its ``checkpoint_every_s`` is
        the least time between two checkpoints.
    """

    def __init__(
        self,
        name: str,
        config: Any,
        inputs: Any = (),
        *,
        code: str,
        runtime: Runtime | None = None,
    ) -> None:
        self.runtime = runtime or current()
        join_process_group(self.runtime)
        self.name = name
        self._identity = (name, config, inputs, self.runtime.precision, code_digest(code))
        self._tracked = _Tracked()
        self._key: str | None = None
        self._every = self.runtime.checkpoint_every_s
        self._last_save = time.monotonic()
        self._scaler = torch.amp.GradScaler("cuda") if self.runtime.precision == "16-mixed" else None

    # -- processes -------------------------------------------------------------------
    @property
    def world_size(self) -> int:
        """The number of processes training together (1 without ``torchrun``)."""
        import torch.distributed as dist

        return dist.get_world_size() if dist.is_initialized() else 1

    @property
    def rank(self) -> int:
        """This process's rank (0 without ``torchrun``)."""
        import torch.distributed as dist

        return dist.get_rank() if dist.is_initialized() else 0

    @property
    def is_main(self) -> bool:
        """Whether this process writes checkpoints and results (rank 0)."""
        return self.rank == 0

    @property
    def device(self) -> torch.device:
        """The device of this process: the runtime's, or ``cuda:LOCAL_RANK`` under ``torchrun`` on CUDA."""
        if self.runtime.device_type == "cuda" and self.world_size > 1:
            return torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        return torch.device(self.runtime.device)

    def distributed(self, module: nn.Module, **ddp_options: Any) -> nn.Module:
        """``module`` on :attr:`device`, wrapped in DDP when several processes train.

        Parameters
        ----------
        module : nn.Module
            a module whose ``forward`` computes the loss of a batch (or the output the
            loss is taken of), holding every trained parameter.
        **ddp_options
            passed to :class:`~torch.nn.parallel.DistributedDataParallel`.

        Returns
        -------
        nn.Module
            ``module`` itself with one process.
        """
        module.to(self.device)
        if self.world_size == 1:
            return module
        if self.device.type == "cuda":
            module = nn.SyncBatchNorm.convert_sync_batchnorm(module)
        device_ids = [self.device.index] if self.device.type == "cuda" else None
        return nn.parallel.DistributedDataParallel(module, device_ids=device_ids, **ddp_options)

    def shard(self, n: int) -> slice:
        """This rank's rows of a global batch of ``n`` rows (contiguous, sizes differing by at most one).

        Raises
        ------
        ValueError
            when ``n`` is smaller than :attr:`world_size` (a rank would get no rows).
        """
        world, rank = self.world_size, self.rank
        if n < world:
            raise ValueError(f"a batch of {n} rows cannot be split over {world} processes")
        bounds = np.linspace(0, n, world + 1).round().astype(int) if n % world else np.arange(world + 1) * (n // world)
        return slice(int(bounds[rank]), int(bounds[rank + 1]))

    def share(self, items: Sequence[T]) -> list[T]:
        """This rank's items of a schedule that trains one item per step (a fragment, a cloud).

        Rank ``r`` of ``W`` takes items ``r, r + W, …``: each step trains ``W`` items, one
        per process. The ranks may get unequal counts: run the loop inside
        :meth:`joined`. With one process: ``items`` itself.
        """
        return list(items) if self.world_size == 1 else list(items[self.rank :: self.world_size])

    def joined(self, module: nn.Module):
        """DDP's context for uneven inputs around a loop over :meth:`share` (a no-op with one process).

        A process that runs out of items first keeps taking part in the others' gradient
        all-reduces; the gradients are averaged over the processes still training.
        """
        if not isinstance(module, nn.parallel.DistributedDataParallel):
            return nullcontext()
        return module.join(divide_by_initial_world_size=False)

    def weight(self, n: int) -> float:
        """The factor on this rank's mean loss that makes DDP's average the global batch's mean.

        DDP averages the ranks' gradients; with ``k`` of the ``n`` rows here, the mean loss
        of this rank times ``world_size · k / n`` averages to the gradient of the mean over
        all ``n`` rows, also when the shards differ in size. 1.0 with one process.
        """
        rows = self.shard(n)
        return self.world_size * (rows.stop - rows.start) / n if self.world_size > 1 else 1.0

    def total(self, value: float) -> float:
        """``value`` summed over the processes (a count or a sum of losses for a log line)."""
        if self.world_size == 1:
            return value
        import torch.distributed as dist

        buffer = torch.tensor([float(value)], dtype=torch.float64)
        dist.all_reduce(buffer)
        return float(buffer.item())

    # -- precision -------------------------------------------------------------------
    def autocast(self):
        """The runtime's autocast context for the forward pass."""
        return self.runtime.autocast()

    def step(
        self,
        loss: torch.Tensor,
        optimizer: torch.optim.Optimizer,
        *,
        clip: float | None = None,
        parameters: Iterable[torch.Tensor] | None = None,
    ) -> None:
        """Backward pass, optional gradient-norm clipping of ``parameters`` and the optimizer step.

        At ``16-mixed`` the loss is scaled and the step skipped on overflow
        (:class:`torch.amp.GradScaler`); the gradients are zeroed first. Every step is also
        a point where the ``auto`` thread policy re-evaluates its share of the cores (at most
        every few seconds, :func:`semstruct.core.threads.refresh`).
        """
        refresh_threads()
        optimizer.zero_grad(set_to_none=True)
        if self._scaler is None:
            loss.backward()
            if clip is not None:
                nn.utils.clip_grad_norm_(list(parameters), clip)
            optimizer.step()
            return
        self._scaler.scale(loss).backward()
        if clip is not None:
            self._scaler.unscale_(optimizer)
            nn.utils.clip_grad_norm_(list(parameters), clip)
        self._scaler.step(optimizer)
        self._scaler.update()

    # -- checkpoints -----------------------------------------------------------------
    def track(
        self,
        *,
        modules: Mapping[str, nn.Module],
        optimizers: Mapping[str, torch.optim.Optimizer] = {},
        schedulers: Mapping[str, Any] = {},
        generators: Mapping[str, torch.Generator] = {},
        numpy_rngs: Mapping[str, np.random.Generator] = {},
    ) -> None:
        """Name the objects whose state a checkpoint holds; their current weights become part of the key.

        ``schedulers`` are learning-rate schedulers (anything with ``state_dict`` and
        ``load_state_dict``).
        """
        self._tracked = _Tracked(dict(modules), dict(optimizers), dict(schedulers), dict(generators), dict(numpy_rngs))
        initial = {name: module.state_dict() for name, module in self._tracked.modules.items()}
        self._key = fingerprint(*self._identity, initial)[:16]

    @property
    def key(self) -> str:
        """16 hex digits identifying this training; available after :meth:`track`."""
        if self._key is None:
            raise RuntimeError("call track() before asking for the key")
        return self._key

    @property
    def folder(self) -> Path | None:
        """``<checkpoints>/<name>-<key>``, or None without a checkpoint store."""
        if self.runtime.checkpoints is None:
            return None
        return self.runtime.checkpoints / f"{self.name}-{self.key}"

    def _state(self, step: int, extra: Any, finished: bool) -> dict[str, Any]:
        t = self._tracked
        state = {
            "format": FORMAT,
            "name": self.name,
            "key": self.key,
            "step": step,
            "finished": finished,
            "modules": {name: module.state_dict() for name, module in t.modules.items()},
            "extra": _plain(extra),
            # also in a finished training's file: loading it leaves every random state where
            # the training would have, so what runs after it does not depend on the reuse
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
            "generators": {name: g.get_state() for name, g in t.generators.items()},
            "numpy_rngs": {name: json.dumps(r.bit_generator.state) for name, r in t.numpy_rngs.items()},
        }
        if not finished:
            state |= {
                "optimizers": {name: opt.state_dict() for name, opt in t.optimizers.items()},
                "schedulers": {name: sched.state_dict() for name, sched in t.schedulers.items()},
                "scaler": None if self._scaler is None else self._scaler.state_dict(),
            }
        return state

    def _write(self, filename: str, state: dict[str, Any]) -> None:
        with atomic_outputs(self.folder / filename) as (partial,):
            torch.save(state, partial)
        label = self.folder / "config.json"  # for a reader of the store; never read back
        if not label.exists():
            label.write_text(json.dumps({"name": self.name, "key": self.key}) + "\n")

    def restore(self) -> tuple[str, int, Any]:
        """Load a finished training, or resume from the last checkpoint.

        Returns
        -------
        tuple[str, int, Any]
            ``("finished", steps, extra)`` with the tracked modules holding the trained
            weights and the random states as the training left them (the loop returns
            ``extra`` as its result); ``("resumed", step,
            extra)`` with every tracked state as it was after ``step`` (the loop goes on
            at ``step + 1``); or ``("fresh", -1, None)``.
        """
        folder = self.folder
        if folder is None:
            return "fresh", -1, None
        for filename, status in (("final.pt", "finished"), ("last.pt", "resumed")):
            path = folder / filename
            if not path.is_file():
                continue
            state = load_checkpoint(path, "training checkpoint", fmt=FORMAT, keys=("key", "step", "modules", "extra"))
            t = self._tracked
            for name, module in t.modules.items():
                module.load_state_dict(state["modules"][name])
            if status == "resumed":
                for name, opt in t.optimizers.items():
                    opt.load_state_dict(state["optimizers"][name])
                for name, sched in t.schedulers.items():
                    sched.load_state_dict(state["schedulers"][name])
                if self._scaler is not None and state["scaler"] is not None:
                    self._scaler.load_state_dict(state["scaler"])
            torch.set_rng_state(state["torch_rng"])
            if state["cuda_rng"] and torch.cuda.is_available():
                torch.cuda.set_rng_state_all(state["cuda_rng"])
            for name, g in t.generators.items():
                g.set_state(state["generators"][name])
            for name, r in t.numpy_rngs.items():
                r.bit_generator.state = json.loads(state["numpy_rngs"][name])
            return status, int(state["step"]), state["extra"]
        return "fresh", -1, None

    def checkpoint(self, step: int, extra: Any, *, force: bool = False) -> None:
        """Write the state after ``step`` when a checkpoint is due (rank 0, with a store).

        ``extra`` is the loop's own state needed to go on (its history, best weights …):
        tensors, containers and scalars.
        """
        if self.folder is None or not self.is_main:
            return
        if not force and time.monotonic() - self._last_save < self._every:
            return
        self._write("last.pt", self._state(step, extra, finished=False))
        self._last_save = time.monotonic()

    def finish(self, step: int, extra: Any) -> None:
        """Record the trained weights and the loop's result, so that the same training is loaded next time."""
        if self.folder is None or not self.is_main:
            return
        self._write("final.pt", self._state(step, extra, finished=True))
        (self.folder / "last.pt").unlink(missing_ok=True)
