"""A rendered walkthrough of one room: intrinsics, poses, frames and keyframes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semstruct.types.plane_scene import PlaneScene
from semstruct.types.rgbd_frame import RGBDFrame


@dataclass(frozen=True)
class RoomViews:
    """A rendered walkthrough of one room.

    Attributes
    ----------
    scene : PlaneScene
        the room.
    K : np.ndarray
        (3, 3) intrinsics of the rendered frames.
    poses : np.ndarray
        (F, 4, 4) camera-to-world of every frame.
    frames : list[RGBDFrame]
        the F rendered RGB-D frames.
    keyframes : np.ndarray
        indices of the keyframes into ``frames``.
    """

    scene: PlaneScene
    K: np.ndarray
    poses: np.ndarray
    frames: list[RGBDFrame]
    keyframes: np.ndarray
