"""A procedural object in its canonical pose: coloured, part-labelled mesh with a caption (Ch. 4, Ch. 5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

CATEGORIES = ("bunny", "cat", "dog", "bird", "car", "chair", "lamp", "mug")


@dataclass(frozen=True, eq=False)
class ProceduralObject:
    """A coloured, part-labelled mesh in the canonical pose (front +y, up +z, inside the unit sphere).

    Attributes
    ----------
    mesh : trimesh.Trimesh
        F faces, built with ``process=False`` so face order is stable.
    face_colors : (F, 3) uint8
        Albedo of each face (part colour, with stripes or spots on the body).
    face_parts : (F,) int32
        Index into ``part_names`` of each face.
    part_names : tuple of str
        Part names (``"body"``, ``"eyes"``, ``"tail"`` …), for per-part evaluation (Ch. 5).
    category : str
        One of :data:`CATEGORIES`.
    caption : str
        Text prompt describing the object, e.g. ``"a red bunny"``, ``"a striped orange cat"``.

    Identity semantics (``eq=False``): objects hash by identity, so renderers can cache a
    per-object acceleration structure.
    """

    mesh: trimesh.Trimesh
    face_colors: np.ndarray
    face_parts: np.ndarray
    part_names: tuple[str, ...]
    category: str
    caption: str

    def part_mask(self, name: str) -> np.ndarray:
        """(F,) bool: faces of part ``name`` (all False if the object has no such part)."""
        if name not in self.part_names:
            return np.zeros(len(self.face_parts), dtype=bool)
        return self.face_parts == self.part_names.index(name)
