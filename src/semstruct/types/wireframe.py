"""The wireframe type of §7.2: 3D vertices joined by undirected straight edges."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def canonical_edges(edges: np.ndarray) -> np.ndarray:
    """Undirected edges as sorted pairs, self-loops and duplicates removed.

    Parameters
    ----------
    edges : np.ndarray
        (M, 2) integer vertex indices, in any direction.

    Returns
    -------
    np.ndarray
        (K, 2) int64 array, each row ``(i, j)`` with ``i < j``, rows unique and sorted.
    """
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    edges = np.sort(edges, axis=1)
    edges = edges[edges[:, 0] != edges[:, 1]]
    if len(edges) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    return np.unique(edges, axis=0)


@dataclass(frozen=True)
class Wireframe:
    """A wireframe: ``vertices`` (N, 3) float64 in metres, ``edges`` (M, 2) int64 indices.

    Edges are undirected; construction validates shapes and index ranges but keeps the
    edge list as given (duplicates and direction are the caller's business, so that
    corruptions and metrics can see them). Use :func:`canonical_edges` to normalise.
    """

    vertices: np.ndarray
    edges: np.ndarray

    def __post_init__(self) -> None:
        vertices = np.asarray(self.vertices, dtype=np.float64)
        if vertices.size == 0:
            vertices = vertices.reshape(0, 3)
        edges = np.asarray(self.edges, dtype=np.int64)
        if edges.size == 0:
            edges = edges.reshape(0, 2)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(f"wireframe vertices must have shape (N, 3), got {vertices.shape}")
        if edges.ndim != 2 or edges.shape[1] != 2:
            raise ValueError(f"wireframe edges must have shape (M, 2), got {edges.shape}")
        if not np.all(np.isfinite(vertices)):
            raise ValueError("wireframe vertices must be finite")
        if len(edges) and (edges.min() < 0 or edges.max() >= len(vertices)):
            raise ValueError(
                f"wireframe edge indices must lie in [0, {len(vertices) - 1}], "
                f"got range [{edges.min()}, {edges.max()}]"
            )
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "edges", edges)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    def segments(self) -> np.ndarray:
        """(M, 2, 3) endpoints of every edge."""
        return self.vertices[self.edges]

    def edge_lengths(self) -> np.ndarray:
        """(M,) Euclidean length of every edge."""
        seg = self.segments()
        return np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)

    def diameter(self) -> float:
        """Largest distance between two vertices (0 for fewer than two)."""
        if self.n_vertices < 2:
            return 0.0
        diff = self.vertices[:, None, :] - self.vertices[None, :, :]
        return float(np.sqrt((diff**2).sum(-1)).max())
