"""Argument checks shared by the segmenter's networks and settings."""

from __future__ import annotations

import numpy as np


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _positive_int(value, name: str) -> int:
    if not _is_int(value) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _channels(channels, name: str) -> tuple[int, ...]:
    channels = tuple(channels)
    if len(channels) < 2:
        raise ValueError(f"{name} must list at least two UNet levels, got {channels!r}")
    for c in channels:
        _positive_int(c, f"{name} entries")
    return tuple(int(c) for c in channels)
