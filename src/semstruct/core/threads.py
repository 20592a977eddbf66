"""How many torch threads a job uses when others run beside it: ``runtime.threads: auto``.

Two torch jobs that each use every core of a machine slow each other down far more than
they gain: on the 2-core reference machine a UNet training step takes 112 ms alone at 2
threads but about 405 ms in each of two such jobs at once, while two 1-thread jobs take
about 150 ms each. The policy here gives each of N concurrent semstruct jobs on C usable
cores ``max(1, C // N)`` threads (:func:`share`), where

* C is the number of cores this process may run on (:func:`usable_cores`,
  ``os.sched_getaffinity``), and
* N counts the live jobs in a small per-user registry (:class:`JobRegistry`): one file per
  job process, ``<pid>.job`` in ``$TMPDIR/semstruct-jobs-<uid>`` (or ``$SEMSTRUCT_JOBS_DIR``).
  A file is written under a temporary name and renamed, so a reader sees all of it or
  nothing; it is read as at most 512 bytes of JSON, never run, and a file that is not a
  regular file, does not parse or names another pid is ignored. A file whose process has
  ended (or whose pid now belongs to a process started later) is stale: it does not count
  and is removed. A folder that is not this user's own, or that others may write to, is not
  trusted: the job then counts only itself.

The policy is installed once per process (:func:`install`) and re-evaluated at cheap points
of the main thread, at most every :data:`REFRESH_S` seconds (:func:`refresh`, called by every
:meth:`semstruct.nn.training_run.TrainingRun.step` and progress-bar update): a job that
started alone drops to its share when a second one starts, and takes the cores back when
that one ends. ``torch.set_num_threads`` sizes the calling thread's OpenMP pool, so the
policy never acts from another thread.

A setting is ``"auto"`` (this policy), ``0`` (torch's own default, whatever else runs) or a
positive number of threads (fixed). Every installed policy that registers counts as a job
for the others, whatever its setting. Where a job starts, ``auto`` yields to a positive
``OMP_NUM_THREADS`` the caller set (:func:`entry_setting`): the standard OpenMP choice, which
``torchrun`` gives its ranks and ``make test-kernels`` its tests.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import stat
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "AUTO",
    "entry_setting",
    "fixed_in_forked_worker",
    "REFRESH_S",
    "JobRegistry",
    "ThreadPolicy",
    "install",
    "installed",
    "parse_threads",
    "refresh",
    "share",
    "uninstall",
    "usable_cores",
]

AUTO = "auto"
REFRESH_S = 2.0
"""The least seconds between two re-evaluations of an installed ``auto`` policy."""
JOBS_DIR_ENV = "SEMSTRUCT_JOBS_DIR"
_SUFFIX = ".job"
_MAX_BYTES = 512


def parse_threads(value: object) -> int | str:
    """A ``runtime.threads`` value as ``"auto"`` or a non-negative int.

    Parameters
    ----------
    value
        ``"auto"``, an integer ≥ 0 or a string of digits (an environment variable's value).

    Returns
    -------
    int or str
        ``"auto"``, ``0`` (torch's default) or a positive thread count.

    Raises
    ------
    ValueError
        for anything else (booleans, negative numbers, floats, other words).
    """
    if isinstance(value, str):
        text = value.strip().lower()
        if text == AUTO:
            return AUTO
        if text.isdigit():
            return int(text)
    elif isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return int(value)
    raise ValueError(f"must be 'auto' (a share of the cores per concurrent job), 0 (torch's default) or a positive number of threads")


def entry_setting(setting: object) -> int | str:
    """The setting a job starts with: ``setting``, except that ``auto`` yields to a positive ``OMP_NUM_THREADS``.

    Parameters
    ----------
    setting
        a ``runtime.threads`` value (:func:`parse_threads`).

    Returns
    -------
    int or str
        ``int(OMP_NUM_THREADS)`` when ``setting`` is ``auto`` and that variable is a positive
        integer in this process's environment; else ``setting`` parsed.
    """
    value = parse_threads(setting)
    omp = os.environ.get("OMP_NUM_THREADS", "").strip()
    if value == AUTO and omp.isdigit() and omp.isascii() and int(omp) > 0:
        return int(omp)
    return value


def usable_cores() -> int:
    """The number of cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity API (macOS)
        return max(1, os.cpu_count() or 1)


def share(cores: int, jobs: int) -> int:
    """Threads per job when ``jobs`` jobs share ``cores`` cores: ``max(1, cores // jobs)``.

    Parameters
    ----------
    cores : int
        usable cores (≥ 1).
    jobs : int
        concurrent jobs, this one included; fewer than 1 counts as 1.

    Returns
    -------
    int
        at least 1; a job never gets more than ``cores``.
    """
    return max(1, int(cores) // max(1, int(jobs)))


def _process_start(pid: int) -> str | None:
    """The start time of ``pid`` in clock ticks since boot (``/proc/<pid>/stat`` field 22); None where unreadable."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rfind(")") + 2 :].split()  # the command name may hold spaces and parentheses
    return fields[19] if len(fields) > 19 else None


def _process_state(pid: int) -> str | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rfind(")") + 2 :].split()
    return fields[0] if fields else None


def _alive(pid: int, start: str | None) -> bool:
    """Whether ``pid`` is a running process of this user that started at ``start`` (when known)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: the pid was reused since the file was written
        return False
    except OSError:
        return False
    if _process_state(pid) in ("Z", "X"):  # ended, not yet reaped by its parent
        return False
    if start is not None:
        now = _process_start(pid)
        if now is not None and now != start:
            return False
    return True


def default_folder() -> Path:
    """``$SEMSTRUCT_JOBS_DIR``, else ``<tempdir>/semstruct-jobs-<uid>``."""
    override = os.environ.get(JOBS_DIR_ENV)
    if override:
        return Path(override)
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return Path(tempfile.gettempdir()) / f"semstruct-jobs-{uid}"


class JobRegistry:
    """The live semstruct jobs of this user: one ``<pid>.job`` file per job process.

    Parameters
    ----------
    folder : Path, optional
        defaults to :func:`default_folder`; created (mode 700) when missing.
    """

    def __init__(self, folder: str | Path | None = None) -> None:
        self.folder = Path(folder) if folder is not None else default_folder()
        self._trusted: bool | None = None

    def trusted(self) -> bool:
        """Whether the folder exists (created if missing), is a real directory of this user and only this user writes to it."""
        if self._trusted is None:
            try:
                self.folder.mkdir(mode=0o700, parents=True, exist_ok=True)
                info = os.lstat(self.folder)
            except OSError:
                self._trusted = False
            else:
                own = not hasattr(os, "getuid") or info.st_uid == os.getuid()
                self._trusted = stat.S_ISDIR(info.st_mode) and own and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
            if not self._trusted:
                warnings.warn(f"{self.folder}: not a private folder of this user; concurrent semstruct jobs are not counted", stacklevel=2)
        return self._trusted

    def path(self, pid: int) -> Path:
        """The registration file of ``pid``."""
        return self.folder / f"{pid}{_SUFFIX}"

    def register(self, pid: int | None = None) -> bool:
        """Record ``pid`` (default: this process) as a live job; False where the folder is not trusted or not writable."""
        pid = os.getpid() if pid is None else int(pid)
        if not self.trusted():
            return False
        record = json.dumps({"pid": pid, "start": _process_start(pid)})
        try:
            fd, partial = tempfile.mkstemp(dir=self.folder, prefix=f".{pid}.", suffix=".tmp")
            try:
                with os.fdopen(fd, "w") as handle:
                    handle.write(record)
                os.replace(partial, self.path(pid))
            except BaseException:
                Path(partial).unlink(missing_ok=True)
                raise
        except OSError:
            return False
        return True

    def registered(self, pid: int | None = None) -> bool:
        """Whether ``pid``'s file exists."""
        return self.path(os.getpid() if pid is None else pid).is_file()

    def unregister(self, pid: int | None = None) -> None:
        """Remove ``pid``'s file (default: this process's) if present."""
        try:
            self.path(os.getpid() if pid is None else pid).unlink(missing_ok=True)
        except OSError:
            pass

    def _read(self, path: Path, pid: int) -> str | None | bool:
        """The recorded start time of a registration file; False for a file that is not a valid registration of ``pid``."""
        flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
        try:
            fd = os.open(path, flags)
        except OSError:
            return False
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):  # a FIFO or device would block or never end
                return False
            data = os.read(fd, _MAX_BYTES + 1)
        except OSError:
            return False
        finally:
            os.close(fd)
        if len(data) > _MAX_BYTES:
            return False
        try:
            record = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            return False
        if not isinstance(record, dict):
            return False
        start, recorded = record.get("start"), record.get("pid")
        if type(recorded) is not int or recorded != pid or not (start is None or isinstance(start, str)):
            return False
        return start

    def live(self) -> set[int]:
        """The pids of the registered jobs that are still running; stale files are removed, malformed ones ignored."""
        if not self.trusted():
            return set()
        try:
            names = os.listdir(self.folder)
        except OSError:
            return set()
        pids: set[int] = set()
        for name in names:
            stem = name[: -len(_SUFFIX)] if name.endswith(_SUFFIX) else ""
            if not (stem.isdigit() and stem.isascii()) or len(stem) > 10:
                continue
            pid, path = int(stem), self.folder / name
            start = self._read(path, pid)
            if start is False:
                continue
            if _alive(pid, start):
                pids.add(pid)
            else:
                try:
                    path.unlink(missing_ok=True)
                except OSError:
                    pass
        return pids


@dataclass
class ThreadPolicy:
    """The thread setting of this process and the registry it counts jobs in.

    Attributes
    ----------
    setting : int or str
        ``"auto"``, 0 or a positive count (:func:`parse_threads`).
    registry : JobRegistry
    registers : bool
        whether this process counts as a job for the others.
    cores : int or None
        usable cores; None: :func:`usable_cores` at each evaluation.
    every_s : float
        the least seconds between two evaluations in :meth:`refresh`.
    """

    setting: int | str
    registry: JobRegistry = field(default_factory=JobRegistry)
    registers: bool = True
    cores: int | None = None
    every_s: float = REFRESH_S
    _checked: float = -math.inf

    def jobs(self) -> int:
        """Concurrent jobs now, this process included."""
        return len(self.registry.live() | {os.getpid()})

    def threads(self) -> int:
        """The threads this process should use now; 0 for torch's default."""
        if self.setting != AUTO:
            return int(self.setting)
        return share(self.cores or usable_cores(), self.jobs())

    def apply(self) -> int:
        """Set torch's intra-op threads to :meth:`threads` (from the main thread only); the count in effect."""
        import torch

        if self.registers and not self.registry.registered():
            self.registry.register()  # also heals a file another job removed in a pid-reuse race
        self._checked = time.monotonic()
        wanted = self.threads()
        if wanted and wanted != torch.get_num_threads() and threading.current_thread() is threading.main_thread():
            torch.set_num_threads(wanted)
        return torch.get_num_threads()

    def refresh(self) -> int | None:
        """:meth:`apply` when the last evaluation is at least :attr:`every_s` old; None otherwise."""
        if self.setting != AUTO or time.monotonic() - self._checked < self.every_s:
            return None
        return self.apply()


_installed: ThreadPolicy | None = None
_lock = threading.Lock()


def _unregister_at_exit() -> None:
    policy = _installed
    if policy is not None and policy.registers:
        policy.registry.unregister()


atexit.register(_unregister_at_exit)


def install(setting: object, *, register: bool = True, registry: JobRegistry | None = None) -> ThreadPolicy:
    """Make ``setting`` this process's thread policy and apply it now.

    Parameters
    ----------
    setting
        ``"auto"``, 0 or a positive count (see :func:`parse_threads`).
    register : bool, optional
        count this process as a job for the others; once registered, a process stays so
        until it exits or :func:`uninstall` is called.
    registry : JobRegistry, optional
        defaults to :func:`default_folder`'s (or the installed policy's).

    Returns
    -------
    ThreadPolicy
        the installed policy.
    """
    global _installed
    value = parse_threads(setting)
    with _lock:
        previous = _installed
        if registry is None:
            registry = previous.registry if previous is not None else JobRegistry()
        if previous is not None and previous.registers and previous.registry.folder != registry.folder:
            previous.registry.unregister()
            previous = None
        registers = register or (previous is not None and previous.registers)
        _installed = ThreadPolicy(value, registry, registers=registers)
    _installed.apply()
    return _installed


def installed() -> ThreadPolicy | None:
    """The installed policy, if any."""
    return _installed


def refresh() -> int | None:
    """Re-evaluate the installed ``auto`` policy if it is due (a no-op without one): cheap enough for every step."""
    policy = _installed
    return None if policy is None else policy.refresh()


def fixed_in_forked_worker(count: int) -> None:
    """In a worker forked from a job: drop the policy it inherited and use ``count`` threads.

    The parent sized its workers; an inherited ``auto`` policy would resize them at its next
    refresh and register each worker as a job of its own. The parent's job file stays its own.
    """
    global _installed
    import torch

    _installed = None
    torch.set_num_threads(count)


def uninstall() -> None:
    """Remove the installed policy and its registration (torch's thread count stays as it is)."""
    global _installed
    with _lock:
        if _installed is not None and _installed.registers:
            _installed.registry.unregister()
        _installed = None
