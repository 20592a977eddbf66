"""Progress bars that read well in a terminal, in JupyterLab and in an executed notebook.

:func:`tqdm` and :func:`trange` take what ``tqdm.tqdm`` and ``tqdm.trange`` take and pick
one of three displays, once per process (:func:`progress_mode`):

``"terminal"``
    stderr is a terminal: tqdm's own live bar.
``"widget"``
    a kernel started by a Jupyter server (JupyterLab) with ipywidgets installed:
    ``tqdm.notebook``'s live widget.
``"final"``
    anywhere else, above all a notebook that papermill executes: nothing while the loop
    runs and one line, the bar's final state, when it ends (none for ``leave=False``), so
    the executed notebook holds one line per loop instead of every update. When the
    environment variable :data:`TERMINAL_ENV` names a terminal device (the chapter runner
    sets it to its own), a live bar is drawn there too, one row below the runner's cell bar.

``SEMSTRUCT_PROGRESS`` set to one of the three names overrides the choice.
"""

from __future__ import annotations

import os
import sys
from functools import cache
from typing import IO, Any

from tqdm.std import tqdm as _std_tqdm

from semstruct.core.threads import refresh as refresh_threads

__all__ = ["MODE_ENV", "TERMINAL_ENV", "progress_mode", "terminal_env", "tqdm", "trange"]

MODE_ENV = "SEMSTRUCT_PROGRESS"
TERMINAL_ENV = "SEMSTRUCT_PROGRESS_TERMINAL"
MODES = ("terminal", "widget", "final")


def _in_jupyter_server_kernel() -> bool:
    # JupyterLab's server names the document in JPY_SESSION_NAME; papermill's kernels have none.
    shell = sys.modules.get("IPython")
    if shell is None or "JPY_SESSION_NAME" not in os.environ:
        return False
    ipython = shell.get_ipython()
    return ipython is not None and hasattr(ipython, "kernel")


@cache
def progress_mode() -> str:
    """The display this process uses: ``"terminal"``, ``"widget"`` or ``"final"``.

    Returns
    -------
    str
        ``$SEMSTRUCT_PROGRESS`` when it is one of the three; else ``"widget"`` in a
        JupyterLab kernel with ipywidgets, ``"terminal"`` when stderr is a terminal, and
        ``"final"`` otherwise.

    Raises
    ------
    ValueError
        ``$SEMSTRUCT_PROGRESS`` is set to something else.
    """
    forced = os.environ.get(MODE_ENV)
    if forced:
        if forced not in MODES:
            raise ValueError(f"{MODE_ENV}={forced!r}: expected one of {', '.join(MODES)}")
        return forced
    if _in_jupyter_server_kernel():
        try:
            import ipywidgets  # noqa: F401
        except ImportError:
            return "final"
        return "widget"
    stream = sys.stderr
    return "terminal" if hasattr(stream, "isatty") and stream.isatty() else "final"


def terminal_env() -> dict[str, str]:
    """The environment entry that lets a child process draw live bars on this terminal.

    Returns
    -------
    dict[str, str]
        ``{TERMINAL_ENV: <device>}`` when stderr is a terminal, else ``{}``.
    """
    try:
        return {TERMINAL_ENV: os.ttyname(sys.stderr.fileno())} if sys.stderr.isatty() else {}
    except (AttributeError, OSError, ValueError):
        return {}


@cache
def _terminal() -> IO[str] | None:
    device = os.environ.get(TERMINAL_ENV)
    if not device:
        return None
    try:
        return open(device, "w", buffering=1, encoding="utf-8")  # noqa: SIM115 (kept for the process)
    except OSError:
        return None


class FinalLineBar(_std_tqdm):
    """``tqdm`` that writes only its final state, and a live bar to the run's terminal if any.

    Parameters
    ----------
    *args, **kwargs
        as for ``tqdm.tqdm``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._live = None
        terminal = _terminal()
        if terminal is not None and not kwargs.get("disable", False):
            live_kwargs = {k: v for k, v in kwargs.items() if k not in ("file", "leave", "position")}
            # row 0 of the terminal is the runner's per-cell bar
            row = 1 + sum(isinstance(bar, FinalLineBar) for bar in _std_tqdm._instances)
            self._live = _std_tqdm(*args, file=terminal, leave=False, position=row, **live_kwargs)
        kwargs.setdefault("mininterval", float("inf"))
        super().__init__(*args, **kwargs)
        if "ncols" not in kwargs:
            self.ncols = None  # tqdm sized it to the terminal behind a kernel's stderr; a notebook line has its own width

    def __iter__(self):
        """Yield the iterable's items, counting each (``tqdm.tqdm``'s fast loop would skip the live bar).

        Yields
        ------
        object
            the items of the wrapped iterable.
        """
        if self.disable:
            for item in self.iterable:
                yield item
                refresh_threads()
            return
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def update(self, n: float = 1) -> bool | None:
        """Advance by ``n`` (and the terminal's live bar with it).

        Parameters
        ----------
        n : float, optional
            increment.

        Returns
        -------
        bool or None
            as ``tqdm.tqdm.update``.
        """
        refresh_threads()  # a loop's cheap point on the main thread: the thread policy's share may change
        if self._live is not None:
            self._live.update(n)
        return super().update(n)

    def set_postfix(self, *args: Any, **kwargs: Any) -> None:
        """Set the postfix of this bar and of the terminal's live bar.

        Parameters
        ----------
        *args, **kwargs
            as ``tqdm.tqdm.set_postfix``.
        """
        if self._live is not None:
            self._live.set_postfix(*args, **kwargs)
        super().set_postfix(*args, **kwargs)

    def set_description(self, *args: Any, **kwargs: Any) -> None:
        """Set the description of this bar and of the terminal's live bar.

        Parameters
        ----------
        *args, **kwargs
            as ``tqdm.tqdm.set_description``.
        """
        if self._live is not None:
            self._live.set_description(*args, **kwargs)
        super().set_description(*args, **kwargs)

    def display(self, msg: str | None = None, pos: int | None = None) -> bool:
        """Draw nothing while the loop runs (:meth:`close` writes the final line).

        Parameters
        ----------
        msg, pos
            as ``tqdm.tqdm.display``; ignored.

        Returns
        -------
        bool
            ``True``, as ``tqdm.tqdm.display``.
        """
        return True

    def close(self) -> None:
        """Close the terminal's live bar and write this bar's final state as one line (none for ``leave=False``)."""
        if self._live is not None:
            self._live.close()
        if self.disable:
            return
        leave = abs(self.pos) == 0 if self.leave is None else self.leave
        self._ema_dt = lambda: None  # the overall rate, as tqdm's own final line
        line = self.__str__()
        self.disable = True
        self._decr_instances(self)
        if leave:
            # one write, no carriage return: a notebook keeps it as one line of output
            self.fp.write(line + "\n")
            self.fp.flush()


def _bar_class() -> type[_std_tqdm]:
    mode = progress_mode()
    if mode == "widget":
        from tqdm.notebook import tqdm as widget_tqdm

        return widget_tqdm
    return _std_tqdm if mode == "terminal" else FinalLineBar


def tqdm(*args: Any, **kwargs: Any) -> _std_tqdm:
    """A progress bar for this process's display (see the module docstring).

    Parameters
    ----------
    *args, **kwargs
        as for ``tqdm.tqdm`` (an iterable, ``total``, ``desc``, ``disable``, ``leave``, …).

    Returns
    -------
    tqdm.std.tqdm
        the bar; iterate over it or use it as a context manager, as with ``tqdm.tqdm``.
    """
    return _bar_class()(*args, **kwargs)


def trange(*args: Any, **kwargs: Any) -> _std_tqdm:
    """``tqdm(range(*args), **kwargs)``.

    Parameters
    ----------
    *args
        the arguments of ``range``.
    **kwargs
        as for :func:`tqdm`.

    Returns
    -------
    tqdm.std.tqdm
        the bar over the range.
    """
    return tqdm(range(*args), **kwargs)
