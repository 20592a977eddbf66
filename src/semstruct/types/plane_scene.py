"""A procedural indoor scene: its mesh, per-face plane instances and materials."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh


@dataclass(frozen=True, eq=False)
class PlaneScene:
    """A GT mesh with per-face plane instances and materials (world frame).

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The whole scene, F faces, built with ``process=False`` so face order is stable.
    face_plane_ids : (F,) int32
        0 = non-planar, k in 1..K = plane ``planes[k - 1]``.
    planes : (K, 4) float64
        Rows ``(nx, ny, nz, d)``, unit normal, ``n·x − d = 0``, ``d ≥ 0`` (for ``d == 0``
        the first non-zero normal component is positive).
    face_material : (F,) int32
        Indices into :data:`semstruct.render.textures.MATERIALS`.
    footprint : (V, 2) float64
        Counter-clockwise room outline on the floor (empty for hand-made scenes).
    obstacles : (N, 4) float64
        Axis-aligned floor footprints ``(xmin, ymin, xmax, ymax)`` of everything standing
        on the floor (furniture, floor clutter, doors).
    height : float
        Floor-to-ceiling height in metres (0 for hand-made scenes).

    Identity semantics (``eq=False``): scenes hash by identity, so renderers can cache
    per-scene acceleration structures.
    """

    mesh: trimesh.Trimesh
    face_plane_ids: np.ndarray
    planes: np.ndarray
    face_material: np.ndarray
    footprint: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    height: float = 0.0

