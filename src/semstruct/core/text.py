"""Text files read as UTF-8, with a decoding error that names the file, the byte and its line."""

from __future__ import annotations

from pathlib import Path

__all__ = ["read_utf8"]


def read_utf8(path: str | Path, error: type[Exception] = ValueError) -> str:
    """The contents of ``path`` decoded as UTF-8.

    Raises
    ------
    error
        ``"<path>: not UTF-8 text: byte 0x.. at position P (line L)"`` (``P``
        counted in bytes from 0), instead of the bare ``UnicodeDecodeError``.
    """
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise error(f"{path}: not UTF-8 text: byte 0x{data[err.start]:02x} at position {err.start} (line {line})") from None
