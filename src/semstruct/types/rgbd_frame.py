"""One RGB-D frame: colour, z-depth, plane instance ids and mesh face ids per pixel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RGBDFrame:
    """One rendered view.

    Attributes
    ----------
    color : (H, W, 3) uint8
        View-independent albedo from :func:`semstruct.render.textures.procedural_color` of the hit face's material (black on a miss).
    depth : (H, W) float32
        z-depth in metres, 0 where nothing is hit (or where noise dropped the reading).
    plane_ids : (H, W) int32
        GT plane instance of the hit face (0 = non-planar or miss).
    face_ids : (H, W) int64
        Index of the hit mesh face, −1 on a miss.
    """

    color: np.ndarray
    depth: np.ndarray
    plane_ids: np.ndarray
    face_ids: np.ndarray
