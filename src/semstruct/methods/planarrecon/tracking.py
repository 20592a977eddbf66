"""PlanarRecon's heuristic tracking and fusion of per-fragment planes into one scene.

This is the "heuristic-heavy tracking and fusion module" that UniPlane replaces (§2.1,
§2.3.3). Order of operations of the released code (``neu-vi/PlanarRecon``,
``models/tracking_and_fusion.py``, ``TrackFuse.forward`` at test time), per fragment:

1. ``compute_iou``: for each new plane ``i`` (its voxels ``B``) and every scene plane
   ``s`` whose label volume it hits (``A`` = all voxels labelled ``s``),
   ``IoU = |A ∩ B| / min(|A| + |B| − |A ∩ B|, 4000)``, ``|n_s · n_i|`` and ``|d_s − d_i|``
   of the normalised planes;
2. ``matching``: the candidate with the highest ``IoU + SuperGlue score`` wins and is
   accepted when ``IoU ≥ 0.01``, ``|n_s · n_i| ≥ 0.866`` and the SuperGlue score
   ``≥ 0.01``; otherwise the plane gets a new id ``max + 1``;
3. ``fusion``: a matched plane's parameters become ``(p_new + w · p_old) / (1 + w)`` with a
   learned ``w = sigmoid(MLP(GRU(features)))``; the label volume takes the fragment's
   voxels, but voxels that already carry a scene label keep it;
4. at the end (``utils.SaveScene.save_scene_eval``) planes with ``≤ 10`` voxels are dropped.

What cannot be matched here, and what replaces it:

* no learned features: the SuperGlue score is left out of the argmax and of the gate
  (the pure-heuristic variant), and the learned fusion weight is replaced by voxel-count
  weights ``(|B| p_new + |A| p_old) / (|A| + |B|)``;
* the released code computes ``|d_s − d_i|`` but never gates on it; ``offset_max``
  adds that gate (None = off, as released), with the normal signs aligned first (the
  released code compares raw offsets, which is wrong for opposite normals);
* the released code restricts candidates to scene voxels inside the fragment's bounding
  volume; since a match needs a voxel overlap anyway, that restriction is implicit here;
* fragment voxels are found by voxelising the fragment's points at ``voxel_size``
  (``floor(p / voxel_size)``), because the synthetic fragments' grids are not on one
  lattice as ScanNet's are.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from semstruct.geometry.planes import canonical_plane
from semstruct.types.plane_set import PlaneSet

__all__ = ["heuristic_track", "PLANARRECON_IOU_MIN", "PLANARRECON_NORMAL_COS_MIN", "PLANARRECON_MIN_VOXELS"]

PLANARRECON_IOU_MIN = 0.01
PLANARRECON_NORMAL_COS_MIN = 0.866
PLANARRECON_MIN_VOXELS = 10
# compute_iou caps the IoU denominator at max_num = 4000 voxels.
_PLANARRECON_IOU_CAP = 4000


def _normalised(plane: np.ndarray) -> np.ndarray:
    return plane / np.linalg.norm(plane[:3])


def heuristic_track(
    fragment_sets: Sequence[PlaneSet],
    *,
    voxel_size: float | None = None,
    iou_min: float = PLANARRECON_IOU_MIN,
    normal_cos_min: float = PLANARRECON_NORMAL_COS_MIN,
    offset_max: float | None = None,
    min_voxels: int = PLANARRECON_MIN_VOXELS,
    iou_cap: int | None = _PLANARRECON_IOU_CAP,
) -> PlaneSet:
    """Track and fuse fragment plane sets (in walk order) into one scene PlaneSet.

    Parameters
    ----------
    fragment_sets : PlaneSets in world coordinates; their points are voxel centres (or any
        points, voxelised here at ``voxel_size``).
    voxel_size : grid of the label volume; None = the first set's ``voxel_size``.
    iou_min : minimum voxel IoU of a match (PlanarRecon 0.01).
    normal_cos_min : minimum ``|n₁ · n₂|`` of a match (PlanarRecon 0.866, i.e. 30°).
    offset_max : maximum offset difference (metres) after aligning normal signs; None = no
        offset gate (the released code).
    min_voxels : scene planes with ``≤ min_voxels`` voxels are dropped at the end
        (PlanarRecon ``len(ind) > 10``).
    iou_cap : cap of the IoU denominator (PlanarRecon 4000 voxels); None = no cap.

    Returns
    -------
    PlaneSet: canonical ``planes (K, 4)``; ``points (M, 3)``: one point per labelled voxel
    (the first point that claimed it); ``labels (M,)`` in 1..K, ids renumbered in order of
    first appearance.
    """
    sets = list(fragment_sets)
    if voxel_size is None:
        if not sets:
            raise ValueError("heuristic_track needs voxel_size when no fragment set is given")
        voxel_size = float(sets[0].voxel_size)
    if not voxel_size > 0:
        raise ValueError(f"voxel_size must be positive, got {voxel_size}")

    voxel_label: dict[tuple[int, int, int], int] = {}
    voxel_point: dict[tuple[int, int, int], np.ndarray] = {}
    params: dict[int, np.ndarray] = {}  # scene id -> normalised (n, d)
    count: dict[int, int] = {}  # scene id -> voxels in the label volume
    next_id = 1

    for fs in sets:
        if len(fs.planes) == 0:
            continue
        keys = np.floor(np.asarray(fs.points, np.float64) / voxel_size).astype(np.int64)
        new_ids = np.zeros(len(fs.planes) + 1, np.int64)
        fused: dict[int, tuple[np.ndarray, float]] = {}  # id -> (weighted sum, weight)
        plane_voxels = []
        for k in range(1, len(fs.planes) + 1):
            own = {tuple(v) for v in keys[fs.labels == k]}
            plane_voxels.append(own)
            if not own:
                continue
            b = len(own)
            new_plane = _normalised(np.asarray(fs.planes[k - 1], np.float64))
            hits: dict[int, int] = {}
            for v in own:
                s = voxel_label.get(v)
                if s is not None:
                    hits[s] = hits.get(s, 0) + 1
            best, best_iou = 0, -1.0
            for s, c in hits.items():
                denom = count[s] + b - c
                if iou_cap is not None:
                    denom = min(denom, iou_cap)
                iou = c / denom
                if iou > best_iou:
                    best, best_iou = s, iou
            if best:
                old = params[best]
                cos = float(old[:3] @ new_plane[:3])
                aligned = new_plane if cos >= 0 else -new_plane
                ok = best_iou >= iou_min and abs(cos) >= normal_cos_min
                if offset_max is not None:
                    ok &= abs(aligned[3] - old[3]) <= offset_max
                if ok:
                    new_ids[k] = best
                    # Voxel-count weights stand in for the learned fusion weight; two
                    # planes of one fragment matching one scene plane are both fused in.
                    total, weight = fused.get(best, (count[best] * old, count[best]))
                    fused[best] = (total + b * aligned, weight + b)
                    continue
            new_ids[k] = next_id
            fused[next_id] = (b * new_plane, b)
            count[next_id] = 0
            next_id += 1
        # fusion: parameters first, then the label volume (existing labels win).
        params.update({s: _normalised(t / w) for s, (t, w) in fused.items()})
        for k in range(1, len(fs.planes) + 1):
            sid = int(new_ids[k])
            if sid == 0:
                continue
            pts = fs.points[fs.labels == k]
            kk = keys[fs.labels == k]
            for v, p in zip(map(tuple, kk), pts):
                if v not in voxel_label:
                    voxel_label[v] = sid
                    voxel_point[v] = p
                    count[sid] += 1

    keep = [s for s in sorted(params) if count.get(s, 0) > min_voxels]
    remap = {s: i for i, s in enumerate(keep, start=1)}
    planes = np.array([canonical_plane(params[s][:3], params[s][3]) for s in keep], np.float64).reshape(-1, 4)
    vox = [v for v, s in voxel_label.items() if s in remap]
    points = np.array([voxel_point[v] for v in vox], np.float64).reshape(-1, 3)
    labels = np.array([remap[voxel_label[v]] for v in vox], np.int64)
    return PlaneSet(planes, points, labels, voxel_size)
