"""Boundary validation shared by the wireframe metrics (§7.2.3)."""

from __future__ import annotations

import numpy as np


def _check_wireframe(vertices, edges, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Validated (N, 3) float64 vertices and (M, 2) int64 edges of argument ``name``.

    Empty inputs are allowed (0 vertices and/or 0 edges); anything else malformed raises
    a ValueError naming the argument.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.size == 0:
        v = v.reshape(0, 3)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{name}_vertices must have shape (N, 3), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}_vertices must be finite")
    e = np.asarray(edges)
    if e.size == 0:
        return v, np.zeros((0, 2), dtype=np.int64)
    if e.ndim != 2 or e.shape[1] != 2:
        raise ValueError(f"{name}_edges must have shape (M, 2), got {e.shape}")
    if not np.issubdtype(e.dtype, np.integer):
        if not (np.issubdtype(e.dtype, np.floating) and np.all(e == np.round(e))):
            raise ValueError(f"{name}_edges must hold integer vertex indices, got dtype {e.dtype}")
    e = e.astype(np.int64)
    if e.min() < 0 or e.max() >= len(v):
        raise ValueError(
            f"{name}_edges indices must lie in [0, {len(v) - 1}] for {len(v)} {name} vertices, "
            f"got range [{e.min()}, {e.max()}]"
        )
    return v, e
