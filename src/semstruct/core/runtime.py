"""Where and how the trainings run: device, precision, threads, the checkpoint store.

``params.yaml``'s ``runtime`` section picks them; ``semstruct run`` passes the validated
values to the notebook's kernel as environment variables (:func:`environment`), so every
training and inference loop of every chapter reads the same choice through
:func:`current` without a parameter of its own. A notebook opened in JupyterLab without
them runs on ``auto`` (CUDA when there is one), full precision, torch's own thread count
(unless ``SEMSTRUCT_THREADS`` is set, as ``make lab`` does) and no checkpoint store.

Threads: ``auto`` shares the usable cores among the semstruct jobs running at once
(:mod:`semstruct.core.threads`); a kernel started by ``semstruct run`` installs that policy
when it first imports ``semstruct`` and registers itself as a job (``SEMSTRUCT_JOB=1``).

Precision names follow Lightning's: ``32`` (float32), ``bf16-mixed`` (autocast to
bfloat16, float32 weights) and ``16-mixed`` (autocast to float16 with a gradient scaler,
CUDA only).
"""

from __future__ import annotations

import os
import re
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path

from semstruct.core.threads import AUTO, JobRegistry, entry_setting, install, installed, parse_threads, share, usable_cores

__all__ = [
    "PRECISIONS",
    "Runtime",
    "RuntimeUnavailable",
    "current",
    "environment",
    "install_from_environment",
    "resolve_device",
]

PRECISIONS = ("32", "bf16-mixed", "16-mixed")
DEVICE_PATTERN = re.compile(r"^(auto|cpu|cuda|cuda:\d+)$")
_ENV = {
    "device": "SEMSTRUCT_DEVICE",
    "precision": "SEMSTRUCT_PRECISION",
    "threads": "SEMSTRUCT_THREADS",
    "job": "SEMSTRUCT_JOB",
    "checkpoints": "SEMSTRUCT_CHECKPOINTS",
    "checkpoint_every_s": "SEMSTRUCT_CHECKPOINT_EVERY_S",
}


class RuntimeUnavailable(ValueError):
    """The requested device or precision does not exist on this machine."""


def resolve_device(spec: str) -> str:
    """The torch device a ``runtime.device`` value names on this machine.

    Parameters
    ----------
    spec : str
        ``auto`` (``cuda`` when CUDA is available, else ``cpu``), ``cpu``, ``cuda`` or ``cuda:N``.

    Returns
    -------
    str
        ``"cpu"``, ``"cuda"`` or ``"cuda:N"``.

    Raises
    ------
    RuntimeUnavailable
        for a value outside those forms, CUDA asked for where torch sees none, or a
        device index beyond the devices present.
    """
    import torch

    if not DEVICE_PATTERN.match(str(spec)):
        raise RuntimeUnavailable(f"{spec!r} is not a device; allowed: auto, cpu, cuda, cuda:N")
    if spec == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if spec == "cpu":
        return spec
    if not torch.cuda.is_available():
        raise RuntimeUnavailable(
            f"{spec!r} asked for, but torch sees no CUDA device here (torch {torch.__version__}); use auto or cpu"
        )
    if ":" in spec and int(spec.split(":")[1]) >= torch.cuda.device_count():
        raise RuntimeUnavailable(f"{spec!r} asked for, but only {torch.cuda.device_count()} CUDA device(s) are present")
    return spec


@dataclass(frozen=True)
class Runtime:
    """A resolved runtime choice.

    Attributes
    ----------
    device : str
        a torch device string (``cpu``, ``cuda``, ``cuda:N``), already resolved.
    precision : str
        one of :data:`PRECISIONS`.
    threads : int or str
        torch intra-op threads: ``"auto"`` (a share of the usable cores per concurrent
        semstruct job, :mod:`semstruct.core.threads`), 0 (torch's default) or a fixed count.
    checkpoints : Path or None
        the folder trainings write their checkpoints to and reuse finished ones from;
        None: no checkpoints, every training runs from the start.
    checkpoint_every_s : float
        the least time between two checkpoints of a running training; 0 writes one at
        every step the loop offers.
    """

    device: str = "cpu"
    precision: str = "32"
    threads: int | str = 0
    checkpoints: Path | None = None
    checkpoint_every_s: float = 120.0

    def __post_init__(self) -> None:
        if self.precision not in PRECISIONS:
            raise RuntimeUnavailable(f"precision {self.precision!r}: allowed {', '.join(PRECISIONS)}")
        if self.precision == "16-mixed" and not self.device.startswith("cuda"):
            raise RuntimeUnavailable("precision '16-mixed' needs a CUDA device (float16 autocast is a GPU path); use bf16-mixed or 32")
        try:
            object.__setattr__(self, "threads", parse_threads(self.threads))
        except ValueError as err:
            raise RuntimeUnavailable(f"threads {self.threads!r}: {err}") from None

    @property
    def device_type(self) -> str:
        """``"cpu"`` or ``"cuda"``, as :func:`torch.autocast` wants it."""
        return self.device.split(":")[0]

    def autocast(self) -> AbstractContextManager:
        """The autocast context of the precision: a no-op at ``32``."""
        if self.precision == "32":
            return nullcontext()
        import torch

        dtype = torch.bfloat16 if self.precision == "bf16-mixed" else torch.float16
        return torch.autocast(self.device_type, dtype=dtype)

    def apply_threads(self, *, register: bool = False) -> int:
        """Install :attr:`threads` as this process's thread policy and apply it (:func:`semstruct.core.threads.install`).

        Parameters
        ----------
        register : bool, optional
            count this process as a job for the other semstruct jobs' ``auto`` policies.

        Returns
        -------
        int
            torch's intra-op thread count afterwards.
        """
        return install(self.threads, register=register).apply()


def environment(
    device: str, precision: str, threads: int | str, checkpoints: str | Path | None, checkpoint_every_s: float = 120.0
) -> dict[str, str]:
    """The environment variables that carry a runtime choice into a notebook kernel.

    ``OMP_NUM_THREADS`` is set too, so that the kernel's OpenMP and BLAS pools start at the
    right size: ``threads`` when positive, for ``auto`` the share of the cores the kernel
    will have beside the jobs running now (the kernel re-evaluates it as jobs come and go).
    ``SEMSTRUCT_JOB=1`` makes the kernel register as a job. ``auto`` yields to a positive
    ``OMP_NUM_THREADS`` of this process (:func:`semstruct.core.threads.entry_setting`): the
    kernel then runs at that fixed count.

    Returns
    -------
    dict[str, str]
        variable name to value.
    """
    threads = entry_setting(threads)
    env = {
        _ENV["device"]: str(device),
        _ENV["precision"]: str(precision),
        _ENV["threads"]: str(threads),
        _ENV["job"]: "1",
        _ENV["checkpoint_every_s"]: repr(float(checkpoint_every_s)),
    }
    if checkpoints is not None:
        env[_ENV["checkpoints"]] = str(checkpoints)
    if threads == AUTO:
        env["OMP_NUM_THREADS"] = str(share(usable_cores(), len(JobRegistry().live() - {os.getpid()}) + 1))
    elif threads:
        env["OMP_NUM_THREADS"] = str(int(threads))
    return env


def current() -> Runtime:
    """The runtime the environment asks for (see :func:`environment`), with the device resolved.

    Without ``SEMSTRUCT_THREADS`` the threads are those of the policy this process installed
    (:func:`semstruct.core.threads.install`), else torch's default (0). The thread policy is
    installed and applied; under ``SEMSTRUCT_JOB=1`` the process registers as a job.

    Raises
    ------
    RuntimeUnavailable
        when the environment names a device or precision this machine lacks.
    """
    checkpoints = os.environ.get(_ENV["checkpoints"])
    threads = os.environ.get(_ENV["threads"])
    if threads is None:  # a command that installed its own policy (semstruct cuts, a benchmark) keeps it
        policy = installed()
        threads = policy.setting if policy is not None else 0
    runtime = Runtime(
        device=resolve_device(os.environ.get(_ENV["device"], "auto")),
        precision=os.environ.get(_ENV["precision"], "32"),
        threads=threads,
        checkpoints=Path(checkpoints) if checkpoints else None,
        checkpoint_every_s=float(os.environ.get(_ENV["checkpoint_every_s"], "120")),
    )
    runtime.apply_threads(register=os.environ.get(_ENV["job"]) == "1")
    return runtime


def install_from_environment() -> None:
    """Install the thread policy ``SEMSTRUCT_THREADS`` names, registering as a job under ``SEMSTRUCT_JOB=1``; nothing when unset.

    ``semstruct/__init__.py`` calls it, so a notebook kernel follows the policy from its
    first ``import semstruct``, before any training builds its runtime.
    """
    value = os.environ.get(_ENV["threads"])
    if value:
        install(value, register=os.environ.get(_ENV["job"]) == "1")
