"""Scoring a scene's planes against its ground truth (§2.4.2–2.4.4, Tables 2.1–2.4).

* Geometry (Table 2.1): the predicted planes are densely sampled (each labelled voxel as a
  square of one voxel edge on its plane) and compared with the planar surface the keyframes
  see, with the Atlas/NeuralRecon metrics (Acc, Comp, Prec, Recall, F-score at
  ``threshold``).
* Segmentation (Table 2.2): every GT point takes the label of its nearest predicted sample
  (the Atlas semantic transfer of §2.4.2), then VOI, RI and SC against the GT plane ids.
* Normal error (Fig. 2.4): the angle between each GT point's plane normal and the normal of
  the predicted plane it was transferred to (unsigned, degrees).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from semstruct.geometry.plane_sets import dense_plane_points
from semstruct.metrics.geometry import geometry_metrics
from semstruct.metrics.segmentation import plane_segmentation_metrics
from semstruct.types.fragments import FragmentScene
from semstruct.types.plane_set import PlaneSet

__all__ = ["SCENE_METRICS", "evaluate_scene", "normal_errors"]

SCENE_METRICS = ("comp", "acc", "recall", "prec", "fscore", "voi", "ri", "sc", "normal_error_deg", "planes")


def _nearest(plane_set: PlaneSet, gt_points: np.ndarray, per_side: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    points, labels = dense_plane_points(plane_set, per_side)
    if len(points) == 0:
        return points, labels, np.zeros(len(gt_points), np.int64)
    return points, labels, labels[cKDTree(points).query(gt_points)[1]]


def normal_errors(plane_set: PlaneSet, room: FragmentScene, *, per_side: int = 3) -> np.ndarray:
    """(P,) degrees between each GT point's plane normal and its transferred predicted plane's normal (90 when none)."""
    _, _, transferred = _nearest(plane_set, room.gt_points, per_side)
    if len(plane_set.planes) == 0:
        return np.full(len(room.gt_points), 90.0)
    gt_n = room.scene.planes[room.gt_labels - 1, :3]
    pred_n = plane_set.planes[np.maximum(transferred, 1) - 1, :3]
    cos = np.clip(np.abs(np.sum(gt_n * pred_n, axis=1)), 0.0, 1.0)
    return np.where(transferred > 0, np.degrees(np.arccos(cos)), 90.0)


def evaluate_scene(plane_set: PlaneSet, room: FragmentScene, *, threshold: float, per_side: int = 3) -> dict[str, float]:
    """Every Table 2.1/2.2 metric of one scene's planes (keys :data:`SCENE_METRICS`).

    An empty prediction scores ``acc = comp = inf``, F-score 0, and the segmentation of a
    single all-zero label.
    """
    points, _, transferred = _nearest(plane_set, room.gt_points, per_side)
    geo = geometry_metrics(points, room.gt_points, threshold=threshold, down_sample=None)
    seg = plane_segmentation_metrics(room.gt_labels, transferred)
    return {
        **{k: geo[k] for k in ("comp", "acc", "recall", "prec", "fscore")},
        **seg,
        "normal_error_deg": float(np.mean(normal_errors(plane_set, room, per_side=per_side))),
        "planes": float(len(plane_set.planes)),
    }
