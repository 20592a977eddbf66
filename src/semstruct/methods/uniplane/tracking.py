"""UniPlane inference: fragment prediction (§2.3.2) and query tracking over a scene (§2.3.3).

A fragment's planes come from its kept queries; with track queries (the previous
fragment's plane embeddings) first in the query list, a plane found by track query j
continues the scene plane that query j stood for. :func:`merge_tracked` is that
bookkeeping as a pure function over :class:`~semstruct.types.plane_set.PlaneSet` arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from semstruct.methods.uniplane.network import UniPlaneNet, grid_center, world_planes
from semstruct.types.fragments import Fragment
from semstruct.types.plane_set import PlaneSet

__all__ = ["FragmentPrediction", "predict_fragment", "assign_voxels", "merge_tracked", "query_track", "mask_plane_parameters"]


@dataclass(frozen=True, eq=False)
class FragmentPrediction:
    """Predictions of one fragment (numpy).

    Attributes
    ----------
    occupancy_prob, tsdf : (X, Y, Z) np.ndarray
        Predicted occupancy probability and TSDF.
    voxel_index : (M,) np.ndarray
        Flat indices of the predicted-occupied voxels.
    centers : (M, 3) np.ndarray
        Their centres.
    normals, offsets : (M, 3) and (M,) np.ndarray
        Per-voxel plane ``n·x − d = 0`` in the world frame (camera-facing normal).
    plane_centers : (M, 3) np.ndarray
        Voxel centre + predicted centre vector.
    voxel_embeddings : np.ndarray
        (M, E).
    planes : PlaneSet or None
        the query model's planes over the M voxels (embeddings = the kept queries'
        decoder outputs), None without queries.
    track_source : np.ndarray or None
        (K,) index of the track query each plane came from, −1 for a new detection.
    """

    occupancy_prob: np.ndarray
    tsdf: np.ndarray
    voxel_index: np.ndarray
    centers: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    plane_centers: np.ndarray
    voxel_embeddings: np.ndarray
    planes: PlaneSet | None = None
    track_source: np.ndarray | None = None


def assign_voxels(plane_prob: np.ndarray, mask_prob: np.ndarray, class_threshold: float, mask_threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """MaskFormer-style semantic inference over the kept queries.

    Queries with p(plane) > ``class_threshold`` are kept; each voxel goes to the kept query
    maximising p(plane)·σ(mask) if that query's σ(mask) > ``mask_threshold``; kept queries
    left without voxels are dropped.

    Parameters
    ----------
    plane_prob : np.ndarray
        (Q,)
    mask_prob : np.ndarray
        (M, Q)

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        ``(queries (K,), labels (M,))``: the query index of each plane and voxel labels in 0..K.
    """
    kept = np.flatnonzero(plane_prob > class_threshold)
    labels = np.zeros(mask_prob.shape[0], np.int64)
    if len(kept) == 0 or mask_prob.shape[0] == 0:
        return kept[:0], labels
    best = np.argmax(plane_prob[kept] * mask_prob[:, kept], axis=1)
    ok = mask_prob[np.arange(len(best)), kept[best]] > mask_threshold
    used = np.unique(best[ok])
    remap = np.zeros(len(kept), np.int64)
    remap[used] = np.arange(1, len(used) + 1)
    labels[ok] = remap[best[ok]]
    return kept[used], labels


@torch.no_grad()
def predict_fragment(
    net: UniPlaneNet,
    fragment: Fragment,
    *,
    track_queries: np.ndarray | None = None,
    occupancy_threshold: float = 0.5,
    class_threshold: float = 0.5,
    mask_threshold: float = 0.5,
    plane_params: str = "query",
) -> FragmentPrediction:
    """Run the network on one fragment; voxels with σ(occupancy) > ``occupancy_threshold`` are occupied
    (voxels outside every view frustum have probability 0).

    ``track_queries`` (K, width) are prepended to the detection queries (§2.3.3). The
    network is put in eval mode; it runs on the device its parameters are on, and the
    prediction comes back as NumPy arrays. ``plane_params`` picks the parameters of each
    detected plane (see :func:`mask_plane_parameters`).
    """
    net.eval()
    voxels = net.voxels(fragment)
    prob = voxels.occupancy.sigmoid() * voxels.seen
    occupied = torch.nonzero(prob.reshape(-1) > occupancy_threshold)[:, 0]
    idx = occupied.cpu().numpy()
    centres = fragment.centers()[idx]
    normals = voxels.normal.reshape(3, -1)[:, occupied].T.cpu().numpy().astype(np.float64)
    offsets = voxels.offset.reshape(-1)[occupied].cpu().numpy() + normals @ grid_center(fragment)
    out = dict(
        occupancy_prob=prob.cpu().numpy(),
        tsdf=voxels.tsdf.cpu().numpy(),
        voxel_index=idx,
        centers=centres,
        normals=normals,
        offsets=offsets,
        plane_centers=centres + voxels.center.reshape(3, -1)[:, occupied].T.cpu().numpy(),
        voxel_embeddings=voxels.embedding.reshape(voxels.embedding.shape[0], -1)[:, occupied].T.cpu().numpy(),
    )
    if not net.config.use_queries:
        return FragmentPrediction(**out)
    device = next(net.parameters()).device
    tracks = None if track_queries is None or len(track_queries) == 0 else torch.as_tensor(track_queries, dtype=torch.float32, device=device)
    n_track = 0 if tracks is None else len(tracks)
    if len(idx) == 0:
        planes = PlaneSet.empty(fragment.voxel_size, net.config.width)
        return FragmentPrediction(**out, planes=planes, track_source=np.zeros(0, np.int64))
    q = net.detect(voxels, occupied, fragment, tracks)
    plane_prob = q.class_logits.softmax(dim=1)[:, 0].cpu().numpy()
    queries, labels = assign_voxels(plane_prob, q.mask_logits.sigmoid().cpu().numpy(), class_threshold, mask_threshold)
    if plane_params == "query":
        params = world_planes(q.planes[queries].cpu().numpy().astype(np.float64), fragment)
    else:
        params = mask_plane_parameters(labels, len(queries), centres, normals, offsets, plane_params)
    planes = PlaneSet(
        params,
        centres,
        labels,
        fragment.voxel_size,
        q.embeddings[queries].cpu().numpy(),
    )
    return FragmentPrediction(**out, planes=planes, track_source=np.where(queries < n_track, queries, -1))


def mask_plane_parameters(
    labels: np.ndarray, n_planes: int, centres: np.ndarray, normals: np.ndarray, offsets: np.ndarray, mode: str
) -> np.ndarray:
    """Plane parameters ``(K, 4)`` read out from each plane's mask instead of the per-plane MLP.

    ``mode="voxels"``: the mean of the per-voxel predictions (n_m, d_m) of PlanarRecon's
    heads over the mask (normals are camera-facing within a fragment, so they average
    without sign flips), the read-out PlanarRecon applies to its mean-shift clusters;
    ``mode="fit"``: the least-squares plane of the mask's voxel centres (smallest principal
    axis). Every label in 1..K must own at least one voxel.

    Parameters
    ----------
    labels : np.ndarray
        (M,) 0..K; centres (M, 3); normals (M, 3); offsets (M,).
    """
    if mode not in ("voxels", "fit"):
        raise ValueError(f"plane_params must be 'query', 'voxels' or 'fit', got {mode!r}")
    out = np.zeros((n_planes, 4))
    for k in range(1, n_planes + 1):
        own = labels == k
        if mode == "voxels":
            n = normals[own].mean(axis=0)
            n /= max(np.linalg.norm(n), 1e-9)
            out[k - 1] = [*n, offsets[own].mean()]
        else:
            c = centres[own].mean(axis=0)
            n = np.linalg.svd(centres[own] - c, full_matrices=False)[2][-1] if own.sum() >= 3 else normals[own].mean(axis=0)
            n /= max(np.linalg.norm(n), 1e-9)
            out[k - 1] = [*n, n @ c]
    return out


def merge_tracked(scene: PlaneSet, track_ids: np.ndarray, fragment: PlaneSet, track_source: np.ndarray) -> tuple[PlaneSet, np.ndarray]:
    """Fuse a fragment's planes into the scene (§2.3.3).

    A fragment plane from track query j (``track_source = j ≥ 0``) merges into scene plane
    ``track_ids[j]``: its points are appended and the plane parameters become the average
    weighted by point (voxel) counts, after flipping the fragment plane to the scene plane's
    side; its embedding replaces the scene plane's. Other planes (−1) become new scene planes.

    Parameters
    ----------
    scene : PlaneSet
        S scene planes so far
    track_ids : np.ndarray
        (T,) 0-based scene plane of each track query
    fragment : PlaneSet
        K fragment planes
    track_source : np.ndarray
        (K,) track query index or −1

    Returns
    -------
    tuple[PlaneSet, np.ndarray]
        the merged scene and the (K,) 0-based scene plane of each fragment plane, i.e. the
        ``track_ids`` of the next fragment, whose track queries are these K planes' embeddings.
    """
    S, K = len(scene.planes), len(fragment.planes)
    counts = np.bincount(scene.labels, minlength=S + 1)[1:].astype(np.float64)
    frag_counts = np.bincount(fragment.labels, minlength=K + 1)[1:].astype(np.float64)
    tracked = track_source >= 0
    scene_ids = np.empty(K, np.int64)
    scene_ids[tracked] = np.asarray(track_ids, np.int64)[track_source[tracked]]
    scene_ids[~tracked] = S + np.arange(np.count_nonzero(~tracked))
    planes = np.vstack([scene.planes, np.zeros((K - np.count_nonzero(tracked), 4))])
    weights = np.concatenate([counts, np.zeros(len(planes) - S)])
    for k in range(K):
        s, plane = scene_ids[k], fragment.planes[k]
        if np.dot(planes[s, :3], plane[:3]) < 0:
            plane = -plane
        total = weights[s] + frag_counts[k]
        mixed = (weights[s] * planes[s] + frag_counts[k] * plane) / total if total > 0 else plane
        planes[s] = np.r_[mixed[:3] / max(np.linalg.norm(mixed[:3]), 1e-12), mixed[3]]
        weights[s] = total
    embeddings = _merged_embeddings(scene, fragment, scene_ids, len(planes))
    labels = np.r_[0, scene_ids + 1][fragment.labels]
    merged = PlaneSet(
        planes, np.vstack([scene.points, fragment.points]), np.concatenate([scene.labels, labels]), scene.voxel_size, embeddings
    )
    return merged, scene_ids


def _merged_embeddings(scene: PlaneSet, fragment: PlaneSet, scene_ids: np.ndarray, n: int) -> np.ndarray | None:
    """(n, E) scene embeddings, each replaced by its latest fragment embedding."""
    if fragment.embeddings is None:
        return None if scene.embeddings is None else np.vstack([scene.embeddings, np.zeros((n - len(scene.planes), scene.embeddings.shape[1]), np.float32)])
    out = np.zeros((n, fragment.embeddings.shape[1]), np.float32)
    if scene.embeddings is not None:
        out[: len(scene.embeddings)] = scene.embeddings
    out[scene_ids] = fragment.embeddings
    return out


def query_track(
    net: UniPlaneNet,
    fragments: list[Fragment],
    *,
    occupancy_threshold: float = 0.5,
    class_threshold: float = 0.5,
    mask_threshold: float = 0.5,
    plane_params: str = "query",
) -> PlaneSet:
    """Query tracking over a room's fragments in walk order (§2.3.3).

    Fragment 0 detects with the N queries; the K_i planes of fragment i are the track
    queries of fragment i + 1 (K_i + N queries), and :func:`merge_tracked` fuses each
    fragment into the scene.
    """
    if not net.config.use_queries:
        raise ValueError("query_track needs a UniPlaneNet with use_queries=True")
    if not fragments:
        raise ValueError("query_track needs at least one fragment")
    scene = PlaneSet.empty(fragments[0].voxel_size, net.config.width)
    track_ids, track_queries = np.zeros(0, np.int64), None
    for fragment in fragments:
        pred = predict_fragment(
            net,
            fragment,
            track_queries=track_queries,
            occupancy_threshold=occupancy_threshold,
            class_threshold=class_threshold,
            mask_threshold=mask_threshold,
            plane_params=plane_params,
        )
        scene, track_ids = merge_tracked(scene, track_ids, pred.planes, pred.track_source)
        track_queries = pred.planes.embeddings
    return scene
