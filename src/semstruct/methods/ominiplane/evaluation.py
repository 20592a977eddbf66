"""Scoring a plane reconstruction of one observed cloud with the shared plane metrics.

Used by §7.1 (and later chapters): segmentation (VOI, RI, SC), plane-level precision and
recall and mask IoU (Table 7.1), and the geometry of the planar surface: the predicted
planar points projected onto their planes against the true surface points of the same
pixels projected onto their GT planes (Chamfer distance and the NeuralRecon geometry metrics).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from semstruct.metrics.geometry import geometry_metrics
from semstruct.metrics.planes import chamfer_distance, mask_iou, plane_precision_recall
from semstruct.metrics.segmentation import plane_segmentation_metrics
from semstruct.types.point_cloud import PointCloud


@dataclass(frozen=True, kw_only=True)
class PlaneEvalSettings:
    """Thresholds of the plane-level true positive and of the geometry F-score.

    §7.1's values come from :func:`semstruct.chapters.ch7_omniplane.plane_eval_settings`.
    """

    iou_thresh: float
    normal_deg: float
    offset: float
    geometry_threshold: float


def project_to_planes(points: np.ndarray, labels: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """(M, 3) the points with a label > 0, each moved onto its plane (``n·x − d = 0``)."""
    keep = labels > 0
    p, plane = points[keep], planes[labels[keep] - 1]
    return p - (np.sum(p * plane[:, :3], axis=1) - plane[:, 3])[:, None] * plane[:, :3]


def evaluate_planes(
    cloud: PointCloud,
    pred_planes: np.ndarray,
    pred_labels: np.ndarray,
    gt_planes: np.ndarray,
    true_cloud: PointCloud,
    settings: PlaneEvalSettings,
) -> dict[str, float]:
    """Every plane metric of one prediction.

    Parameters
    ----------
    cloud : PointCloud
        the observed cloud the prediction labels (``cloud.plane_ids`` is the GT).
    pred_planes : np.ndarray
        (K, 4) predicted planes
    pred_labels : np.ndarray
        (N,) labels 0..K of ``cloud``'s points
    gt_planes : np.ndarray
        (G, 4) the scene's planes (``gt_planes[k-1]`` for id k).
    true_cloud : PointCloud
        the same frames observed with perfect depth, the reference surface.

    Returns
    -------
    dict[str, float]
        ``voi, ri, sc, mask_iou, precision, recall, chamfer, acc, comp, prec, recall_geo, fscore``.
    """
    seg = plane_segmentation_metrics(cloud.plane_ids, pred_labels)
    pr = plane_precision_recall(
        cloud.plane_ids,
        pred_labels,
        gt_planes,
        pred_planes,
        iou_thresh=settings.iou_thresh,
        normal_deg=settings.normal_deg,
        offset=settings.offset,
    )
    pred_surface = project_to_planes(cloud.points, pred_labels, pred_planes)
    gt_surface = project_to_planes(true_cloud.points, true_cloud.plane_ids, gt_planes)
    geo = geometry_metrics(pred_surface, gt_surface, threshold=settings.geometry_threshold, down_sample=None)
    chamfer = chamfer_distance(pred_surface, gt_surface) if len(pred_surface) else float("inf")
    return {
        "voi": seg["voi"],
        "ri": seg["ri"],
        "sc": seg["sc"],
        "mask_iou": float(np.nan_to_num(mask_iou(cloud.plane_ids, pred_labels))),
        # a method that finds no plane scores 0 (not NaN), so that averages over scenes punish it
        "precision": 0.0 if pr["n_pred"] == 0 else pr["precision"],
        "recall": 0.0 if pr["n_gt"] == 0 else pr["recall"],
        "chamfer": chamfer,
        "acc": geo["acc"],
        "comp": geo["comp"],
        "prec": geo["prec"],
        "recall_geo": geo["recall"],
        "fscore": geo["fscore"],
    }


Prediction = tuple[np.ndarray, np.ndarray]


def evaluate_items(
    items: Sequence[dict],
    gt_planes: Sequence[np.ndarray],
    predict: Callable[[PointCloud, np.random.Generator], Prediction],
    seed: int,
    settings: PlaneEvalSettings,
) -> tuple[pd.DataFrame, list[Prediction]]:
    """Predict and score every observed cloud.

    Parameters
    ----------
    items : Sequence[dict]
        dicts with ``scene`` (index into ``gt_planes``), ``setup``, ``cloud`` and
        ``truth`` (see :func:`semstruct.data.synth.plane_views.observe_setups`).
    gt_planes : Sequence[np.ndarray]
        (G, 4) planes of each scene.
    predict : Callable[[PointCloud, np.random.Generator], Prediction]
        ``(cloud, rng) -> (planes, labels)``; item ``i`` gets the generator seeded
        ``(seed, i)``, so two methods or variants see the same random state per item.

    Returns
    -------
    tuple[pd.DataFrame, list[Prediction]]
        One row per item (``setup, scene, planes`` and every metric of
        :func:`evaluate_planes`) and the predictions in item order.
    """
    rows, predictions = [], []
    for i, item in enumerate(items):
        planes, labels = predict(item["cloud"], np.random.default_rng((seed, i)))
        predictions.append((planes, labels))
        scores = evaluate_planes(item["cloud"], planes, labels, gt_planes[item["scene"]], item["truth"], settings)
        rows.append({"setup": item["setup"], "scene": item["scene"], "planes": len(planes), **scores})
    return pd.DataFrame(rows), predictions
