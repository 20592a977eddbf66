"""Scoring PlanarNeRF meshes (Tables 3.1–3.2): on Chapter 2's rooms and on any rendered walkthrough.

* :func:`evaluate_on_room` scores a mesh on a Chapter 2 validation room exactly as the
  Chapter 2 methods are scored (:func:`semstruct.methods.uniplane.evaluation.evaluate_scene`):
  against the planar surface the keyframes see (``room.gt_points``), with the same
  Acc/Comp/Prec/Recall/F-score and the Atlas label transfer for VOI/RI/SC. The predicted
  points are the culled mesh's vertices (marching-cubes spacing), each labelled by the
  plane branch, so PlanarNeRF and the Chapter 2 baselines share reference and metrics.
* :func:`evaluate_mesh` scores a mesh against the depth of a walkthrough's frames (the
  Replica and Neural RGB-D scenes of Fig. 3.7, which have no plane-sample reference).
"""

from __future__ import annotations

import numpy as np

from semstruct.geometry.camera import backproject
from semstruct.metrics.geometry import geometry_metrics
from semstruct.metrics.segmentation import plane_segmentation_metrics, transfer_labels
from semstruct.types.fragments import FragmentScene
from semstruct.types.room_views import RoomViews

__all__ = ["evaluate_on_room", "evaluate_mesh"]


def evaluate_on_room(vertices: np.ndarray, vertex_labels: np.ndarray, room: FragmentScene, *, threshold: float) -> dict[str, float]:
    """Table 3.1/3.2 metrics of mesh vertices ``(V, 3)`` with labels ``(V,)`` on a Chapter 2 room.

    Keys ``comp, acc, recall, prec, fscore, voi, ri, sc, planes`` (distinct labels > 0 on
    the vertices). An empty mesh scores ``acc = comp = inf``, F-score 0 and the
    segmentation of a single all-zero label, as an empty plane set does in Chapter 2.
    """
    verts = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    labels = np.asarray(vertex_labels, dtype=np.int64).ravel()
    geo = geometry_metrics(verts, room.gt_points, threshold=threshold, down_sample=None)
    seg = plane_segmentation_metrics(room.gt_labels, transfer_labels(room.gt_points, verts, labels))
    return {
        **{k: geo[k] for k in ("comp", "acc", "recall", "prec", "fscore")},
        **seg,
        "planes": float(len(np.unique(labels[labels > 0]))),
    }


def evaluate_mesh(
    vertices: np.ndarray,
    vertex_labels: np.ndarray,
    views: RoomViews,
    *,
    frames: np.ndarray | None = None,
    stride: int = 1,
    threshold: float = 0.05,
    down_sample: float | None = 0.02,
) -> dict[str, float]:
    """Tables 3.1/3.2 metrics of a mesh against the surface the frames see.

    GT: the depths of ``frames`` (default all; ``views`` rendered without depth noise
    give the perfect depth), back-projected every ``stride``-th pixel. Geometry
    (``acc, comp, prec, recall, fscore``, :func:`~semstruct.metrics.geometry.geometry_metrics`)
    uses all GT points; segmentation (``voi, ri, sc``) uses the planar GT points with their
    plane ids, each labelled with its nearest vertex's label (Atlas transfer, as §2.4.2).
    """
    index = range(len(views.frames)) if frames is None else np.asarray(frames).ravel()
    pts, ids = [], []
    for i in index:
        frame = views.frames[int(i)]
        depth = np.zeros_like(frame.depth, dtype=np.float64)
        depth[::stride, ::stride] = frame.depth[::stride, ::stride]
        p, pix = backproject(depth, views.K, views.poses[int(i)])
        pts.append(p)
        ids.append(frame.plane_ids.ravel()[pix])
    gt_points, gt_ids = np.concatenate(pts), np.concatenate(ids)
    out = geometry_metrics(vertices, gt_points, threshold=threshold, down_sample=down_sample)
    planar = gt_ids > 0
    pred = transfer_labels(gt_points[planar], vertices, np.asarray(vertex_labels, dtype=np.int64))
    out.update(plane_segmentation_metrics(gt_ids[planar], pred))
    return out
