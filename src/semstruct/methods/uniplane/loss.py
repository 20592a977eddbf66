"""UniPlane losses: MaskFormer's mask classification loss (Eq. 2.1) and the per-voxel losses.

Queries are matched to GT plane masks by the Hungarian algorithm with MaskFormer's cost
−p(plane) + BCE + dice; Eq. (2.1) is then a cross-entropy over all queries (unmatched →
no-object, down-weighted by MaskFormer's ``eos_coef = 0.1``) plus, for matched queries, a
binary mask loss (BCE + dice) and an L1 loss on the plane parameters. Track queries
(§2.3.3) are matched by identity instead (TrackFormer), see :func:`track_match`.
"""

from __future__ import annotations

import dataclasses

from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment
from torch.nn import functional as F

from semstruct.methods.uniplane.network import QueryOutput, VoxelOutput, local_planes
from semstruct.types.fragments import Fragment

__all__ = [
    "NO_OBJECT_WEIGHT",
    "FragmentTargets",
    "fragment_targets",
    "pairwise_bce",
    "pairwise_dice",
    "matching_cost",
    "hungarian_match",
    "track_match",
    "mask_classification_loss",
    "voxel_losses",
]

NO_OBJECT_WEIGHT = 0.1  # MaskFormer's eos_coef (Cheng et al. 2021), the weight of the no-object class


@dataclass
class FragmentTargets:
    """GT of one fragment for the losses.

    ``occupancy``, ``tsdf`` (X·Y·Z,) float;
    ``occupied`` (M,) flat indices of GT-occupied voxels; ``masks`` (M, G) float GT plane masks
    over them; ``plane_ids`` (G,) scene plane ids of the mask columns; ``planes`` (G, 4) local
    (n, d_local); ``planar`` (P,) flat indices of voxels with a GT plane and their per-voxel
    targets ``normal`` (P, 3), ``offset`` (P,), ``center`` (P, 3) (voxel → plane centroid).
    """

    occupancy: torch.Tensor
    tsdf: torch.Tensor
    occupied: torch.Tensor
    masks: torch.Tensor
    plane_ids: np.ndarray
    planes: torch.Tensor
    planar: torch.Tensor
    normal: torch.Tensor
    offset: torch.Tensor
    center: torch.Tensor

    def to(self, device: torch.device | str) -> FragmentTargets:
        """The same targets with their tensors on ``device`` (``plane_ids`` stays a numpy array)."""
        return FragmentTargets(**{
            f.name: getattr(self, f.name).to(device) if isinstance(getattr(self, f.name), torch.Tensor) else getattr(self, f.name)
            for f in dataclasses.fields(self)
        })


def fragment_targets(fragment: Fragment, scene_planes: np.ndarray, *, min_voxels: int = 5) -> FragmentTargets:
    """Targets of a fragment from its voxel GT and the room's planes ``(K, 4)`` (label k ↔ row k − 1).

    Planes with fewer than ``min_voxels`` occupied voxels get no mask (their voxels are
    background for Eq. 2.1) but keep their per-voxel targets.
    """
    labels = fragment.labels.reshape(-1)
    occupied = np.flatnonzero(fragment.occupancy.reshape(-1))
    ids, counts = np.unique(labels[occupied], return_counts=True)
    keep = ids[(ids > 0) & (counts >= min_voxels)]
    planar = np.flatnonzero(labels > 0)
    lab = labels[planar]
    centres = fragment.centers()[planar]
    present = np.unique(lab)
    local = np.zeros((len(scene_planes) + 1, 4))
    local[present] = local_planes(scene_planes[present - 1], fragment)
    centroid = np.zeros((len(scene_planes) + 1, 3))
    for k in present:
        centroid[k] = centres[lab == k].mean(axis=0)
    f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    return FragmentTargets(
        occupancy=f32(fragment.occupancy.reshape(-1)),
        tsdf=f32(fragment.tsdf.reshape(-1)),
        occupied=torch.as_tensor(occupied),
        masks=f32(labels[occupied][:, None] == keep[None, :]),
        plane_ids=keep,
        planes=f32(local[keep]),
        planar=torch.as_tensor(planar),
        normal=f32(local[lab, :3]),
        offset=f32(local[lab, 3]),
        center=f32(centroid[lab] - centres),
    )


def pairwise_bce(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(Q, G) mean binary cross-entropy over the M voxels between mask logits (M, Q) and targets (M, G)."""
    pos, neg = F.softplus(-logits), F.softplus(logits)  # −log σ(x), −log(1 − σ(x))
    return (pos.T @ target + neg.T @ (1.0 - target)) / max(logits.shape[0], 1)


def pairwise_dice(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(Q, G) dice loss 1 − (2|m ∩ t| + 1) / (|m| + |t| + 1) between soft masks σ(logits) (M, Q) and targets (M, G)."""
    prob = logits.sigmoid()
    return 1.0 - (2.0 * prob.T @ target + 1.0) / (prob.sum(0)[:, None] + target.sum(0)[None, :] + 1.0)


def matching_cost(class_logits: torch.Tensor, mask_logits: torch.Tensor, masks: torch.Tensor) -> torch.Tensor:
    """(Q, G) MaskFormer matching cost −p_q(plane) + BCE + dice."""
    p_plane = class_logits.softmax(dim=1)[:, 0]
    return -p_plane[:, None] + pairwise_bce(mask_logits, masks) + pairwise_dice(mask_logits, masks)


def hungarian_match(class_logits: torch.Tensor, mask_logits: torch.Tensor, masks: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-cost one-to-one matching σ of queries to GT masks (Q ≥ G).

    Parameters
    ----------
    class_logits : torch.Tensor
        (Q, 2), column 0 = plane, 1 = no-object.
    mask_logits : torch.Tensor
        (M, Q)
    masks : torch.Tensor
        (M, G) binary

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        ``(queries (G',), gts (G',))`` matched index pairs, G' = min(Q, G).
    """
    if masks.shape[1] == 0 or class_logits.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    rows, cols = linear_sum_assignment(matching_cost(class_logits, mask_logits, masks).detach().cpu().numpy())
    return rows.astype(np.int64), cols.astype(np.int64)


def track_match(
    class_logits: torch.Tensor, mask_logits: torch.Tensor, masks: torch.Tensor, plane_ids: np.ndarray, track_ids: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """TrackFormer matching: the first K queries are track queries with fixed targets.

    Track query j targets the GT mask of scene plane ``track_ids[j]`` if the fragment has it
    (else no-object); the remaining (detection) queries are Hungarian-matched to the GT masks
    no track claimed.

    Parameters
    ----------
    plane_ids : np.ndarray
        (G,) scene plane id of each mask column
    track_ids : np.ndarray
        (K,) scene plane id of each track query
    """
    k = len(track_ids)
    column = {int(p): g for g, p in enumerate(plane_ids)}
    tracked = [(j, column[int(p)]) for j, p in enumerate(track_ids) if int(p) in column]
    taken = {g for _, g in tracked}
    free = np.array([g for g in range(len(plane_ids)) if g not in taken], np.int64)
    rows, cols = hungarian_match(class_logits[k:], mask_logits[:, k:], masks[:, free])
    queries = np.array([j for j, _ in tracked] + list(rows + k), np.int64)
    gts = np.array([g for _, g in tracked] + list(free[cols]), np.int64)
    return queries, gts


def mask_classification_loss(
    queries: QueryOutput,
    masks: torch.Tensor,
    planes: torch.Tensor,
    match: tuple[np.ndarray, np.ndarray],
    *,
    no_object_weight: float = NO_OBJECT_WEIGHT,
) -> dict[str, torch.Tensor]:
    """Eq. (2.1) under a matching σ, plus the plane-parameter L1 of the matched queries.

    ``cls`` is the cross-entropy over all Q queries (target plane if matched, else
    no-object), averaged with class weights (1 for plane, ``no_object_weight`` for
    no-object) as in MaskFormer; ``bce`` and ``dice`` are the mask losses and ``plane`` the L1
    of the (normal, d_local) parameters, each averaged over the matched pairs (0 if none).

    Parameters
    ----------
    queries : QueryOutput
        class_logits (Q, 2), mask_logits (M, Q), planes (Q, 4).
    masks : torch.Tensor
        (M, G) GT masks
    planes : torch.Tensor
        (G, 4) GT local planes
    match : tuple[np.ndarray, np.ndarray]
        (queries, gts) index pairs
    """
    device = queries.class_logits.device
    q_idx, g_idx = (torch.as_tensor(a, dtype=torch.long, device=device) for a in match)
    target = torch.ones(queries.class_logits.shape[0], dtype=torch.long, device=device)
    target[q_idx] = 0
    weight = torch.tensor([1.0, no_object_weight], device=device)
    out = {"cls": F.cross_entropy(queries.class_logits, target, weight=weight)}
    zero = queries.mask_logits.sum() * 0.0
    if len(q_idx) == 0:
        return {**out, "bce": zero, "dice": zero, "plane": zero}
    logits, gt = queries.mask_logits[:, q_idx], masks[:, g_idx]
    out["bce"] = F.binary_cross_entropy_with_logits(logits, gt)
    prob = logits.sigmoid()
    out["dice"] = (1.0 - (2.0 * (prob * gt).sum(0) + 1.0) / (prob.sum(0) + gt.sum(0) + 1.0)).mean()
    out["plane"] = (queries.planes[q_idx] - planes[g_idx]).abs().sum(1).mean()
    return out


def voxel_losses(voxels: VoxelOutput, targets: FragmentTargets) -> dict[str, torch.Tensor]:
    """Per-voxel losses as NeuralRecon's ``compute_loss``, plus PlanarRecon's plane attributes.

    Occupancy BCE over the voxels inside some view's frustum, occupied voxels weighted by
    ``(1 − p) / p`` with ``p`` their share (voxels behind the surfaces are seen but free:
    their GT TSDF is 1); TSDF L1 over the GT-occupied voxels (over all voxels the L1 optimum
    would be the constant 1 of the free majority); normal 1 − cos, offset L1 and centre L1
    (summed over xyz) over GT planar voxels.
    """
    seen = voxels.seen.reshape(-1)
    target = targets.occupancy[seen]
    share = target.mean().clamp(1e-3, 1 - 1e-3)
    occupied = targets.occupied
    out = {
        "occupancy": F.binary_cross_entropy_with_logits(voxels.occupancy.reshape(-1)[seen], target, pos_weight=(1 - share) / share),
        "tsdf": (voxels.tsdf.reshape(-1)[occupied] - targets.tsdf[occupied]).abs().mean(),
    }
    p = targets.planar
    if len(p) == 0:
        zero = voxels.normal.sum() * 0.0
        return {**out, "normal": zero, "offset": zero, "center": zero}
    normal = voxels.normal.reshape(3, -1)[:, p].T
    out["normal"] = (1.0 - (normal * targets.normal).sum(1)).mean()
    out["offset"] = (voxels.offset.reshape(-1)[p] - targets.offset).abs().mean()
    out["center"] = (voxels.center.reshape(3, -1)[:, p].T - targets.center).abs().sum(1).mean()
    return out

