"""Model files read with ``torch.load(weights_only=True)`` and errors that name the file.

``weights_only=True`` rebuilds tensors and plain containers only, so a pickled payload in
a model file is refused without running. What torch raises for a file that is not what a
loader expects (``UnpicklingError`` with advice to turn the protection off, ``RuntimeError``
from its zip reader, a bare ``EOFError`` or ``KeyError``, a ``KeyError`` for a missing entry
later) says neither which file nor what was expected; :func:`load_checkpoint` says both.
"""

from __future__ import annotations

import pickle
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["CheckpointError", "load_checkpoint", "checkpoint_contents"]


class CheckpointError(ValueError):
    """A model file is not the kind a loader expects; the message names the file and the kind."""


def load_checkpoint(path: str | Path, what: str, *, fmt: str | None = None, keys: Sequence[str] = ()) -> dict[str, Any]:
    """``torch.load(path, map_location="cpu", weights_only=True)`` of a dict, checked against what the caller expects.

    Parameters
    ----------
    path : str or Path
        the model file (a state dict or a dict of configuration and state dicts).
    what : str
        the kind of file, for messages (``"cut model"``).
    fmt : str, optional
        when given, the dict's ``"format"`` entry must equal it.
    keys : Sequence[str], optional
        entries the dict must hold.

    Raises
    ------
    FileNotFoundError
        naming ``path`` and ``what`` when it is not a file.
    CheckpointError
        naming ``path`` and ``what`` when the file is empty, truncated,
        not a torch file, holds pickled objects other than tensors and containers, is
        not a dict, or lacks ``fmt`` or ``keys``.
    """
    import torch

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise CheckpointError(
            f"{path} is not a {what}: not a readable torch file of tensors and plain containers "
            "(foreign bytes, or pickled objects, which are refused without running them)"
        ) from None
    except Exception as err:  # torch's readers also raise RuntimeError, EOFError, KeyError, AssertionError on damaged files
        detail = str(err).split(".")[0] or type(err).__name__
        raise CheckpointError(f"{path} is not a {what}: not a readable torch file, truncated or corrupt ({detail})") from None
    if not isinstance(blob, dict):
        raise CheckpointError(f"{path} is not a {what}: it holds a {type(blob).__name__}, not a dict")
    if fmt is not None and blob.get("format") != fmt:
        raise CheckpointError(f"{path} is not a {what} (expected format {fmt!r}, found {blob.get('format')!r})")
    missing = [key for key in keys if key not in blob]
    if missing:
        raise CheckpointError(f"{path} is not a {what}: it lacks {missing}")
    return blob


@contextmanager
def checkpoint_contents(path: str | Path, what: str) -> Iterator[None]:
    """Build models from a loaded file: a missing entry or weights that do not fit become a :class:`CheckpointError`.

    ``KeyError`` (an entry the file lacks), ``TypeError`` or ``ValueError`` (a
    configuration of the wrong fields or values) and ``RuntimeError`` (``load_state_dict``
    of mismatched weights) raised inside the block are re-raised naming ``path`` and ``what``.
    """
    try:
        yield
    except KeyError as err:
        raise CheckpointError(f"{path} is not a {what}: it lacks the entry {err.args[0]!r}") from None
    except (TypeError, ValueError, RuntimeError) as err:
        detail = " ".join(str(err).split())[:300]
        raise CheckpointError(f"{path} is not a {what}: its contents do not fit ({type(err).__name__}: {detail})") from None
