"""3D reconstruction metrics of §2.4.3 and §3.4.1 (Tables 2.1, 3.1): accuracy,
completeness, precision, recall and F-score between a predicted and a ground-truth
surface, as Murez et al. [75] define them and as NeuralRecon/PlanarRecon's released
``eval_mesh`` computes them (threshold 5 cm, voxel down-sampling 2 cm).

Conventions shared with those peers:

* both clouds are first voxel down-sampled like Open3D's ``voxel_down_sample`` (one point
  per occupied voxel, the mean of its points, grid anchored half a voxel below the
  cloud's minimum corner);
* ``acc`` is the mean distance from each predicted point to its nearest GT point,
  ``comp`` the mean distance from each GT point to its nearest predicted point;
* ``prec`` is the fraction of predicted points with distance to GT strictly below the
  threshold, ``recall`` the fraction of GT points strictly within the threshold of the
  prediction (the NeuralRecon/PlanarRecon versions; Atlas's release swaps the two).
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from semstruct.geometry.plane_voxels import voxel_down_sample

__all__ = ["geometry_metrics", "mesh_geometry_metrics"]


def geometry_metrics(
    pred_points: np.ndarray,
    gt_points: np.ndarray,
    threshold: float = 0.05,
    down_sample: float | None = 0.02,
) -> dict[str, float]:
    """Accuracy, completeness, precision, recall and F-score of §2.4.3 / §3.4.1.

    Parameters
    ----------
    pred_points : (N, 3) float array
        Predicted surface points (e.g. mesh vertices or surface samples), metres.
    gt_points : (M, 3) float array
        Ground-truth surface points, metres.
    threshold : float
        Distance (m) below which a point counts as correct; 0.05 as the peers.
    down_sample : float or None
        Voxel size (m) of the down-sampling applied to both clouds first
        (:func:`voxel_down_sample`); 0.02 as the peers; ``None`` keeps the clouds as given.

    Returns
    -------
    dict with float values
        ``acc`` mean pred→GT distance (lower is better), ``comp`` mean GT→pred distance,
        ``prec`` fraction of pred points closer than ``threshold`` to GT, ``recall``
        fraction of GT points closer than ``threshold`` to pred, ``fscore``
        2·prec·recall/(prec+recall), 0 when both are 0.
        If either cloud is empty, ``acc = comp = inf`` and ``prec = recall = fscore = 0``
        (the peers return NaN there).
    """
    pred = np.asarray(pred_points, dtype=np.float64).reshape(-1, 3)
    gt = np.asarray(gt_points, dtype=np.float64).reshape(-1, 3)
    if down_sample:
        pred, gt = voxel_down_sample(pred, down_sample), voxel_down_sample(gt, down_sample)
    if len(pred) == 0 or len(gt) == 0:
        return {"acc": np.inf, "comp": np.inf, "prec": 0.0, "recall": 0.0, "fscore": 0.0}
    dist_pred_to_gt = cKDTree(gt).query(pred, k=1)[0]
    dist_gt_to_pred = cKDTree(pred).query(gt, k=1)[0]
    prec = float(np.mean(dist_pred_to_gt < threshold))
    recall = float(np.mean(dist_gt_to_pred < threshold))
    fscore = 2.0 * prec * recall / (prec + recall) if prec + recall > 0 else 0.0
    return {
        "acc": float(dist_pred_to_gt.mean()),
        "comp": float(dist_gt_to_pred.mean()),
        "prec": prec,
        "recall": recall,
        "fscore": fscore,
    }


def _sample(mesh: trimesh.Trimesh, count: int, seed: int) -> np.ndarray:
    """``count`` area-weighted surface samples (0 for a mesh without area)."""
    if len(mesh.faces) == 0 or mesh.area <= 0:
        return np.zeros((0, 3))
    return np.asarray(trimesh.sample.sample_surface(mesh, count, seed=seed)[0])


def mesh_geometry_metrics(
    pred_mesh: trimesh.Trimesh,
    gt_mesh: trimesh.Trimesh,
    n_samples: int = 200_000,
    rng: int | np.random.Generator | None = None,
    **kw,
) -> dict[str, float]:
    """:func:`geometry_metrics` on ``n_samples`` area-weighted points sampled on each mesh.

    The dissertation "densely samples points on the predicted planes" (§2.4.3); the
    peers' ``eval_mesh`` reads the mesh files as point clouds, i.e. uses the vertices.
    For that exact protocol call ``geometry_metrics(pred.vertices, gt.vertices)``.

    Parameters
    ----------
    pred_mesh, gt_mesh : trimesh.Trimesh
    n_samples : int
        Points sampled on each mesh (``trimesh.sample.sample_surface``).
    rng : int, numpy Generator or None
        Seed for the two samplings; the same seed gives the same metrics.
    **kw
        ``threshold`` and ``down_sample``, passed to :func:`geometry_metrics`.

    Returns
    -------
    dict, as :func:`geometry_metrics`; a mesh without faces or area gives an empty cloud.
    """
    seeds = np.random.default_rng(rng).integers(0, 2**63 - 1, size=2)
    pred = _sample(pred_mesh, n_samples, int(seeds[0]))
    gt = _sample(gt_mesh, n_samples, int(seeds[1]))
    return geometry_metrics(pred, gt, **kw)
