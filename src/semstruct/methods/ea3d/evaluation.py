"""Scores of Chapter 5 (§5.4): UP-CLIP, 2D/3D mask quality and cross-view consistency of part masks.

* :func:`up_clip` is §5.4.2's Unmasked Preservation CLIP score,
  ``UP-CLIP(I_org, I_edit, M) = CosSim(CLIP(I_org ⊙ (1 − M)), CLIP(I_edit ⊙ (1 − M)))``,
  averaged over views, with any model that has ``encode_images`` (the in-domain
  :class:`~semstruct.nn.contrastive_clip.ContrastiveClip` by default, a real CLIP through
  its adapter). The masked-out region is set to the background white, the colour the
  model saw behind objects.
* Since the synthetic objects come with true part labels, masks are also scored against
  them: :func:`mask_iou` per view and over all views, :func:`part_occupancy` (true 3D part
  occupancy from generalised winding numbers of the part's closed primitives) for the 3D
  mask IoU, and :func:`cross_view_consistency`, the Fig. 5.5 question made a number: of the
  object's surface points seen in at least two views, the share whose label (in the part /
  not in the part) is the same in every view that sees it.
* :func:`segmenter_iou` scores the promptable segmenter on held-out part renders per prompt
  kind, and :func:`mask_cost` measures §5.4.3's cost comparison (FLOPs counted by
  ``torch.utils.flop_counter``, wall time, parameters) of a view's mask from an occupancy
  network against one segmenter pass.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch
import trimesh
from torch.utils.flop_counter import FlopCounterMode

from semstruct.core.resource_usage import median_seconds
from semstruct.methods.ea3d.masks import max_along_ray, render_occupancy_masks
from semstruct.methods.ea3d.segmenter.inference import segment
from semstruct.nn.object_field import ray_box, ray_samples, view_rays
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import cast_pixels, default_intrinsics
from semstruct.types.procedural_object import ProceduralObject

__all__ = [
    "count_flops",
    "cross_view_consistency",
    "mask_cost",
    "mask_iou",
    "part_occupancy",
    "segmenter_iou",
    "up_clip",
    "winding_numbers",
]


def mask_iou(pred, true) -> float:
    """Intersection over union of two boolean masks of equal shape (1 when both are empty)."""
    pred, true = np.asarray(pred, dtype=bool), np.asarray(true, dtype=bool)
    if pred.shape != true.shape:
        raise ValueError(f"masks must have the same shape, got {pred.shape} and {true.shape}")
    union = np.logical_or(pred, true).sum()
    return 1.0 if union == 0 else float(np.logical_and(pred, true).sum() / union)


def up_clip(model, original, edited, masks) -> float:
    """§5.4.2's UP-CLIP: mean over views of the cosine similarity of the CLIP embeddings of ``original`` and ``edited`` outside ``masks``.

    ``original``, ``edited`` (N, H, W, 3) uint8; ``masks`` (N, H, W) bool, True where the
    edit happens (``M``); masked pixels become white in both images.
    """
    original, edited, masks = np.asarray(original), np.asarray(edited), np.asarray(masks, dtype=bool)
    if original.shape != edited.shape or original.shape[:-1] != masks.shape:
        raise ValueError(f"original {original.shape}, edited {edited.shape} and masks {masks.shape} must describe the same views")
    keep = ~masks[..., None]
    a = np.where(keep, original, 255).astype(np.uint8)
    b = np.where(keep, edited, 255).astype(np.uint8)
    with torch.no_grad():
        ea, eb = model.encode_images(a), model.encode_images(b)
    return float(torch.nn.functional.cosine_similarity(ea, eb, dim=-1).mean())


def winding_numbers(points: np.ndarray, triangles: np.ndarray, pairs: int = 1 << 21) -> np.ndarray:
    """Generalised winding number (P,) of closed triangle soups ``triangles`` (F, 3, 3) at ``points`` (P, 3).

    Sum of the signed solid angles of the triangles seen from each point over 4π (Van
    Oosterom & Strackee): about 1 inside one closed, outward-oriented shell, the number of
    shells inside several overlapping ones, 0 outside. Points go in chunks of about
    ``pairs`` point–triangle pairs.
    """
    tri = torch.as_tensor(np.asarray(triangles), dtype=torch.float64)
    pts = torch.as_tensor(np.asarray(points), dtype=torch.float64)
    chunk = max(1, pairs // max(len(tri), 1))
    out = []
    for s in range(0, len(pts), chunk):
        rel = tri[None] - pts[s : s + chunk, None, None, :]  # (P, F, 3, 3)
        a, b, c = rel[:, :, 0], rel[:, :, 1], rel[:, :, 2]
        la, lb, lc = a.norm(dim=-1), b.norm(dim=-1), c.norm(dim=-1)
        det = (a * torch.cross(b, c, dim=-1)).sum(-1)
        den = la * lb * lc + (a * b).sum(-1) * lc + (b * c).sum(-1) * la + (c * a).sum(-1) * lb
        out.append((2.0 * torch.atan2(det, den)).sum(dim=1) / (4.0 * np.pi))
    return torch.cat(out).numpy() if out else np.zeros(0)


def part_occupancy(obj: ProceduralObject, points: np.ndarray) -> np.ndarray:
    """Index of the part whose closed primitives contain each point (P,), −1 outside the object.

    A point inside several parts (where they interpenetrate) takes the one with the largest
    winding number.
    """
    points = np.asarray(points, dtype=np.float64)
    tris = obj.mesh.triangles
    winding = np.zeros((len(obj.part_names), len(points)))
    for k in range(len(obj.part_names)):
        part = tris[obj.face_parts == k]
        if not len(part):
            continue
        # outside its bounding box a closed part winds 0: only the points inside need the solid angles
        lo, hi = part.reshape(-1, 3).min(axis=0), part.reshape(-1, 3).max(axis=0)
        inside = np.flatnonzero(((points >= lo) & (points <= hi)).all(axis=1))
        winding[k, inside] = winding_numbers(points[inside], part)
    label = winding.argmax(axis=0)
    return np.where(winding.max(axis=0) > 0.5, label, -1)


def cross_view_consistency(masks, obj: ProceduralObject, poses, K, *, samples: int = 4000, seed: int = 0, depth_tolerance: float = 0.02) -> float:
    """Share of the object's surface points seen in ≥ 2 views whose label in ``masks`` (N, H, W) bool is the same in all of them.

    ``samples`` points are drawn uniformly on ``obj.mesh``; a point is seen in a view when
    it projects inside the image and the view's first hit along that pixel's ray (the
    object's own ray-cast depth) lies within ``depth_tolerance`` of the point's depth.
    """
    masks = np.asarray(masks, dtype=bool)
    poses = np.asarray(poses)
    n, h, w = masks.shape
    if poses.shape != (n, 4, 4):
        raise ValueError(f"poses must have shape {(n, 4, 4)}, got {poses.shape}")
    points, _ = trimesh.sample.sample_surface(obj.mesh, samples, seed=seed)
    labels = np.full((n, len(points)), -1, dtype=np.int8)
    for i in range(n):
        _, _, depth, _ = cast_pixels(obj, K, poses[i], w, h)
        depth = depth.reshape(h, w)
        cam = (points - poses[i][:3, 3]) @ poses[i][:3, :3]
        z = cam[:, 2]
        uv = cam[:, :2] / np.maximum(z[:, None], 1e-9) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
        u, v = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
        inside = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        seen = np.zeros(len(points), dtype=bool)
        seen[inside] = np.abs(depth[v[inside], u[inside]] - z[inside]) < depth_tolerance
        labels[i, seen] = masks[i, v[seen], u[seen]]
    seen_count = (labels >= 0).sum(axis=0)
    multi = seen_count >= 2
    if not multi.any():
        return float("nan")
    ones = (labels == 1).sum(axis=0)
    agree = (ones == 0) | (ones == seen_count)
    return float(agree[multi].mean())




def segmenter_iou(segmenter, images, parts, nouns, kind: str, *, grounder=None, min_pixels: int = 4) -> float:
    """Mean mask IoU of ``segmenter`` on held-out views, one prompt per visible non-support part.

    ``images`` (N, H, W, 3) uint8, ``parts`` (N, H, W) true part ids (0 the support, −1
    background), ``nouns[i]`` the part names of view ``i``. ``kind``: ``"point"`` clicks the
    part's pixel nearest its centroid, ``"box"`` gives its tight box, ``"text"`` its noun
    through ``grounder``. Parts with fewer than ``min_pixels`` visible pixels are skipped.
    """
    if kind not in ("point", "box", "text"):
        raise ValueError(f"kind must be 'point', 'box' or 'text', got {kind!r}")
    ious = []
    for i, names in enumerate(nouns):
        for k in range(1, len(names)):
            truth = parts[i] == k
            if truth.sum() < min_pixels:
                continue
            ys, xs = np.nonzero(truth)
            if kind == "point":
                j = np.argmin((xs - xs.mean()) ** 2 + (ys - ys.mean()) ** 2)
                prompt = {"points": [[xs[j], ys[j]]]}
            elif kind == "box":
                prompt = {"boxes": [[xs.min(), ys.min(), xs.max(), ys.max()]]}
            else:
                prompt = {"text": names[k], "grounder": grounder}
            ious.append(mask_iou(segment(segmenter, images[i : i + 1], **prompt)[0], truth))
    return float(np.mean(ious)) if ious else float("nan")


def count_flops(fn) -> int:
    """Floating-point operations of ``fn()`` as ``torch.utils.flop_counter`` counts them (matrix products and convolutions; gathers are free)."""
    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


@torch.no_grad()
def mask_cost(network, segmenter, size: int, n_samples: int, *, repeats: int = 3) -> pd.DataFrame:
    """§5.4.3's cost of one ``size``×``size`` view's mask: an occupancy network (max over ``n_samples`` per ray) against one segmenter pass.

    Rows ``"occupancy network"`` and ``"segmenter"``; columns ``GFLOPs per query`` (one
    point for the network, one view for the segmenter: the chapter's 0.0012 vs 14),
    ``GFLOPs per view``, ``ms per view`` (median of ``repeats`` after a warm-up) and
    ``parameters``. The hash-grid lookups of the network are gathers, which the counter
    does not count.
    """
    K = default_intrinsics(size, size)
    pose = orbit_pose(30.0, 20.0)[None]
    origins, dirs = view_rays(pose, K, size, size)
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    near, far = ray_box(origins, dirs)
    points = ray_samples(origins, dirs, near, far, n_samples).points
    image = torch.full((1, 3, size, size), 0.5)
    prompt = segmenter.encode_prompts((size, size), boxes=torch.tensor([[size / 8, size / 8, size / 2, size / 2]]))
    network.eval()
    segmenter.eval()
    seg_flops = count_flops(lambda: segmenter(image, prompt))
    rows = {
        "occupancy network": {
            "GFLOPs per query": count_flops(lambda: network(torch.zeros(1, 3))) / 1e9,
            "GFLOPs per view": count_flops(lambda: max_along_ray(network, points)) / 1e9,
            "ms per view": 1e3 * median_seconds(lambda: render_occupancy_masks([network], pose, K, size, size, n_samples=n_samples), repeats),
            "parameters": sum(p.numel() for p in network.parameters()),
        },
        "segmenter": {
            "GFLOPs per query": seg_flops / 1e9,
            "GFLOPs per view": seg_flops / 1e9,
            "ms per view": 1e3 * median_seconds(lambda: segmenter(image, prompt), repeats),
            "parameters": sum(p.numel() for p in segmenter.parameters()),
        },
    }
    return pd.DataFrame.from_dict(rows, orient="index")
