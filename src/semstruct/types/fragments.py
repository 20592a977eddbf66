"""Chapter 2's fragments: keyframes with a voxel grid and its targets, grouped per room."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from semstruct.types.plane_scene import PlaneScene


def voxel_centers(origin: np.ndarray, dims: Sequence[int], voxel_size: float) -> np.ndarray:
    """Centres ``(X·Y·Z, 3)`` of the grid, in ``[i, j, k]`` C order."""
    axes = [np.arange(n) for n in dims]
    ijk = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return np.asarray(origin, np.float64) + voxel_size * ijk


@dataclass(frozen=True)
class FragmentSettings:
    """Generator settings of one data split.

    ``voxel_size`` is 4 cm in PlanarRecon; the CPU profiles use coarser voxels.
    ``label_cutoff`` is in metres (PlanarRecon: 0.36 m at 4 cm voxels).
    ``shape`` and ``n_furniture`` go to :func:`semstruct.data.synth.rooms.random_room`
    (``None`` draws them), so two validation sets can differ in room layout.
    """

    width: int = 80
    height: int = 60
    voxel_size: float = 0.16
    max_depth: float = 3.0
    label_cutoff: float = 0.32
    trunc_voxels: float = 2.0
    keyframes_per_fragment: int = 9
    max_fragments: int = 4
    walk_frames: int = 400
    shape: str | None = None
    n_furniture: int | None = None
    clutter: bool = True

    def __post_init__(self) -> None:
        checks = {
            "width": self.width >= 8,
            "height": self.height >= 8,
            "voxel_size": self.voxel_size > 0,
            "max_depth": self.max_depth > 0,
            "label_cutoff": self.label_cutoff > 0,
            "trunc_voxels": self.trunc_voxels > 0,
            "keyframes_per_fragment": self.keyframes_per_fragment >= 2,
            "max_fragments": self.max_fragments >= 1,
            "walk_frames": self.walk_frames >= 2,
        }
        for name, ok in checks.items():
            if not ok:
                raise ValueError(f"FragmentSettings.{name} is out of range: {getattr(self, name)!r}")


@dataclass(frozen=True, eq=False)
class Fragment:
    """One fragment of V keyframes and its voxel grid (X, Y, Z).

    Attributes
    ----------
    scene : int
        index of the room in its set.
    fragment_id : int
        position of the fragment along the walk.
    frame_ids : np.ndarray
        (V,) walkthrough frame indices of the keyframes.
    K : np.ndarray
        (3, 3) intrinsics of the H × W images.
    poses : np.ndarray
        (V, 4, 4) camera-to-world, OpenCV frame.
    colors : np.ndarray
        (V, H, W, 3) uint8.
    depths : np.ndarray
        (V, H, W) float32 perfect z-depth, 0 on a miss and beyond ``max_depth``.
    plane_ids : np.ndarray
        (V, H, W) int32 scene plane id per pixel (0 = non-planar).
    origin : np.ndarray
        (3,) centre of voxel (0, 0, 0)
    voxel_size : float
        edge in metres
    tsdf, weight : np.ndarray
        (X, Y, Z) float32 fused targets (tsdf in [−1, 1], 1 where unseen).
    occupancy : np.ndarray
        (X, Y, Z) bool, observed voxels inside the truncation band.
    labels : np.ndarray
        (X, Y, Z) int64 scene plane id of each occupied voxel, 0 elsewhere.
    """

    scene: int
    fragment_id: int
    frame_ids: np.ndarray
    K: np.ndarray
    poses: np.ndarray
    colors: np.ndarray
    depths: np.ndarray
    plane_ids: np.ndarray
    origin: np.ndarray
    voxel_size: float
    tsdf: np.ndarray
    weight: np.ndarray
    occupancy: np.ndarray
    labels: np.ndarray

    @property
    def dims(self) -> tuple[int, int, int]:
        return tuple(int(n) for n in self.tsdf.shape)

    def centers(self) -> np.ndarray:
        """(X·Y·Z, 3) voxel centres in ``[i, j, k]`` C order."""
        return voxel_centers(self.origin, self.dims, self.voxel_size)


@dataclass(frozen=True, eq=False)
class FragmentScene:
    """A room, its fragments and its evaluation reference.

    Attributes
    ----------
    index : int
        position in the set
    scene : PlaneScene
        the room (``scene.planes`` are the GT planes)
    fragments : list[Fragment]
        in walk order.
    gt_points : np.ndarray
        (P, 3) planar surface seen by the keyframes
    gt_labels : np.ndarray
        (P,) their plane ids (≥ 1)
    """

    index: int
    scene: PlaneScene
    fragments: list[Fragment]
    gt_points: np.ndarray
    gt_labels: np.ndarray
    settings: FragmentSettings = field(default_factory=FragmentSettings)
