"""The baselines of Table 2.1 (§2.4) as pipelines over a room's fragments.

Each pipeline maps the fragments of one :class:`~semstruct.types.fragments.FragmentScene`
to one scene :class:`~semstruct.types.plane_set.PlaneSet` (world frame), the form the
Chapter 2 evaluation takes:

* :func:`tsdf_ransac_planes` — "NeuralRecon + Seq-RANSAC" and "Atlas + Seq-RANSAC": the
  predicted TSDF of every fragment is meshed by marching cubes and the oriented vertices of
  the whole scene go through sequential RANSAC (PlanarRecon's
  ``tools/seq_ransac/run_seq_RANSAC_mesh.py``);
* :func:`depth_peac_planes` — "ESTDepth + PEAC": a depth map per keyframe (default:
  :func:`~semstruct.geometry.plane_sweep.plane_sweep_depth`, the ESTDepth stand-in), PEAC
  planes per keyframe, merged across keyframes by the heuristic tracker;
* :func:`planarrecon_planes` — "PlanarRecon": per-voxel plane attributes of each fragment
  grouped by mean-shift, fragments merged by PlanarRecon's tracking and fusion.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from skimage.measure import marching_cubes

from semstruct.geometry.camera import backproject
from semstruct.geometry.peac import peac_planes
from semstruct.geometry.plane_sweep import plane_sweep_depth
from semstruct.geometry.ransac import (
    PLANARRECON_MAX_ITERATIONS,
    PLANARRECON_MIN_INLIERS,
    PLANARRECON_NORMAL_THRESHOLD_DEG,
    PLANARRECON_THRESHOLD,
    sequential_ransac,
)
from semstruct.methods.planarrecon.clustering import mean_shift_planes
from semstruct.methods.planarrecon.tracking import heuristic_track
from semstruct.types.fragments import Fragment
from semstruct.types.plane_set import PlaneSet

__all__ = [
    "fragment_mesh",
    "scaled_min_inliers",
    "tsdf_ransac_planes",
    "plane_sweep_view_depth",
    "depth_peac_planes",
    "planarrecon_planes",
]

# PlanarRecon's Seq-RANSAC ran on meshes of 4 cm voxels.
_PLANARRECON_VOXEL = 0.04


def scaled_min_inliers(voxel_size: float, min_inliers: int = PLANARRECON_MIN_INLIERS) -> int:
    """PlanarRecon's 200-vertex proposal minimum at 4 cm voxels, scaled to ``voxel_size``.

    A marching-cubes mesh has about one vertex per voxel face crossed, so the vertex count
    of a surface patch scales with ``1 / voxel_size²``: the same patch area needs
    ``200 · (0.04 / voxel_size)²`` vertices (13 at 16 cm), and never fewer than 3.
    """
    return max(3, math.ceil(min_inliers * (_PLANARRECON_VOXEL / voxel_size) ** 2))


def fragment_mesh(
    tsdf: np.ndarray, origin: np.ndarray, voxel_size: float, *, level: float = 0.0, band: float = 0.999
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Marching-cubes mesh ``(vertices (V, 3) world, faces (F, 3), unit normals (V, 3))`` of one TSDF.

    ``skimage.measure.marching_cubes`` at ``level`` with the voxel spacing, shifted by the
    grid ``origin`` (centre of voxel (0, 0, 0)). Unobserved voxels keep tsdf 1, so the
    band's far side (negative behind the surface next to unobserved +1) would give a
    phantom back surface; vertices on a cube edge with an endpoint at ``|tsdf| ≥ band``
    are dropped with their faces, which keeps every crossing inside the truncation band
    (adjacent voxels differ by at most 1/trunc_voxels there). Normals are the TSDF
    gradients (pointing to free space).
    """

    vol = np.asarray(tsdf, np.float64)
    empty = (np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3)))
    if vol.ndim != 3 or min(vol.shape) < 2 or not (vol.min() < level < vol.max()):
        return empty
    verts, faces, normals, _ = marching_cubes(vol, level=level, allow_degenerate=False)
    lo = np.clip(np.floor(verts).astype(np.int64), 0, np.array(vol.shape) - 1)
    hi = np.clip(np.ceil(verts).astype(np.int64), 0, np.array(vol.shape) - 1)
    inside = (np.abs(vol[tuple(lo.T)]) < band) & (np.abs(vol[tuple(hi.T)]) < band)
    keep_face = inside[faces].all(1)
    used = np.zeros(len(verts), bool)
    used[faces[keep_face].ravel()] = True
    index = np.cumsum(used) - 1
    length = np.linalg.norm(normals[used], axis=1, keepdims=True)
    return (
        verts[used] * voxel_size + np.asarray(origin, np.float64),
        index[faces[keep_face]],
        normals[used] / np.maximum(length, 1e-12),
    )


def _thin(points: np.ndarray, cell: float, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """The first point of each ``cell`` grid cell, and the same rows of ``arrays``."""
    if len(points) == 0:
        return (points, *arrays)
    _, first = np.unique(np.floor(points / cell).astype(np.int64), axis=0, return_index=True)
    first = np.sort(first)
    return (points[first], *(a[first] for a in arrays))


def tsdf_ransac_planes(
    fragments: Sequence[Fragment],
    tsdfs: Sequence[np.ndarray] | None = None,
    *,
    threshold: float = PLANARRECON_THRESHOLD,
    min_inliers: int | None = None,
    normal_threshold_deg: float = PLANARRECON_NORMAL_THRESHOLD_DEG,
    max_iterations: int = PLANARRECON_MAX_ITERATIONS,
    max_planes: int | None = None,
    thin: float | None = 0.5,
    rng: np.random.Generator | int | None = 0,
) -> PlaneSet:
    """NeuralRecon/Atlas + Seq-RANSAC: planes of the scene mesh of the fragments' predicted TSDFs.

    Parameters
    ----------
    fragments : the room's fragments (their grids: ``origin``, ``voxel_size``).
    tsdfs : one predicted ``(X, Y, Z)`` TSDF per fragment on its grid, in [−1, 1] with 1 for
        unobserved; None = the fragments' fused ground-truth ``tsdf`` (an oracle upper bound).
    threshold : point-to-plane inlier distance. PlanarRecon's 0.25 m is kept in metres:
        it was chosen for room-sized ScanNet scenes, and the synthetic rooms are room-sized;
        the voxel size only changes how many vertices a surface has.
    min_inliers : minimum proposal size; None = :func:`scaled_min_inliers` (200 at 4 cm).
    normal_threshold_deg : vertex-normal tolerance (PlanarRecon 30°).
    max_iterations : RANSAC iterations per plane (PlanarRecon 1000).
    max_planes : upper bound on the planes; None = until no proposal is big enough.
    thin : the fragments' meshes overlap, so vertices are thinned to one per
        ``thin · voxel_size`` cell before RANSAC (None = keep all).
    rng : RANSAC randomness.

    Returns
    -------
    PlaneSet whose points are the (thinned) mesh vertices, labels from RANSAC (0 = none).

    Notes
    -----
    PlanarRecon meshes one fused scene TSDF; the fragments here live on grids with
    different origins, so each fragment is meshed on its own and the meshes are
    concatenated (overlaps removed by ``thin``). PlanarRecon's TSDF-occupancy connectivity
    check that splits a plane into connected instances is not reproduced.
    """
    frags = list(fragments)
    if not frags:
        raise ValueError("tsdf_ransac_planes needs at least one fragment")
    vols = [f.tsdf for f in frags] if tsdfs is None else list(tsdfs)
    if len(vols) != len(frags):
        raise ValueError(f"{len(frags)} fragments but {len(vols)} TSDFs")
    vs = float(frags[0].voxel_size)
    verts, norms = [], []
    for f, vol in zip(frags, vols):
        if np.shape(vol) != f.dims:
            raise ValueError(f"fragment {f.fragment_id}: TSDF shape {np.shape(vol)} does not match its grid {f.dims}")
        v, _, n = fragment_mesh(vol, f.origin, f.voxel_size)
        verts.append(v)
        norms.append(n)
    points, normals = np.vstack(verts), np.vstack(norms)
    if thin is not None:
        points, normals = _thin(points, thin * vs, normals)
    if min_inliers is None:
        min_inliers = scaled_min_inliers(vs)
    if len(points) < max(3, min_inliers):
        return PlaneSet(np.zeros((0, 4)), points, np.zeros(len(points), np.int64), vs)
    planes, labels = sequential_ransac(
        points,
        rng,
        threshold=threshold,
        min_inliers=min_inliers,
        max_planes=max_planes,
        max_iterations=max_iterations,
        normals=normals,
        normal_threshold_deg=normal_threshold_deg,
    )
    return PlaneSet(planes, points, labels, vs)


def plane_sweep_view_depth(fragment: Fragment, view: int, **kw: Any) -> np.ndarray:
    """Depth ``(H, W)`` of keyframe ``view`` by plane-sweep stereo against its fragment's keyframes."""
    depth, _ = plane_sweep_depth(view, fragment.colors, fragment.K, fragment.poses, **kw)
    return depth


def depth_peac_planes(
    fragments: Sequence[Fragment],
    depth_fn: Callable[[Fragment, int], np.ndarray] | None = None,
    *,
    peac: Mapping[str, Any] | None = None,
    track: Mapping[str, Any] | None = None,
    voxel_size: float | None = None,
) -> PlaneSet:
    """ESTDepth + PEAC: PEAC planes of every keyframe's depth, merged across keyframes.

    Parameters
    ----------
    fragments : the room's fragments, in walk order.
    depth_fn : ``depth_fn(fragment, view) -> (H, W)`` z-depth; None = plane-sweep stereo
        (:func:`plane_sweep_view_depth`). Pass ``lambda f, v: f.depths[v]`` for perfect depth.
    peac : keyword arguments of :func:`~semstruct.geometry.peac.peac_planes`.
    track : keyword arguments of :func:`~semstruct.methods.planarrecon.tracking.heuristic_track`.
    voxel_size : grid of the cross-view merge; None = the fragments' voxel size.

    Returns
    -------
    PlaneSet (world) with one point per labelled voxel of the merged planes.

    Notes
    -----
    The ESTDepth + PEAC baseline (from PlanarRecon's comparison) fuses per-view planes into
    a scene; its merging code is not released, so each keyframe's labelled pixels are
    back-projected into a PlaneSet and the keyframes are merged in walk order with the same
    voxel-IoU / normal tracker as PlanarRecon.
    """
    frags = list(fragments)
    if not frags:
        raise ValueError("depth_peac_planes needs at least one fragment")
    vs = float(frags[0].voxel_size if voxel_size is None else voxel_size)
    depth_fn = plane_sweep_view_depth if depth_fn is None else depth_fn
    views = []
    for f in frags:
        for v in range(len(f.poses)):
            depth = np.asarray(depth_fn(f, v), np.float64)
            planes, labels = peac_planes(depth, f.K, f.poses[v], **dict(peac or {}))
            masked = np.where(labels > 0, depth, 0.0)
            points, pix = backproject(masked, f.K, f.poses[v])
            views.append(PlaneSet(planes, points, labels.reshape(-1)[pix], vs))
    return heuristic_track(views, voxel_size=vs, **dict(track or {}))


def _attributes(pred: Mapping[str, np.ndarray] | Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
    if isinstance(pred, Mapping):
        out = [pred["centers"], pred["normals"], pred["offsets"], pred["plane_centers"]]
        return (*out, pred.get("weights"))
    if len(pred) not in (4, 5):
        raise ValueError(f"a fragment prediction is (centers, normals, offsets, plane_centers[, weights]); got {len(pred)} arrays")
    return (*pred[:4], pred[4] if len(pred) == 5 else None)


def planarrecon_planes(
    fragment_predictions: Sequence[Mapping[str, np.ndarray] | Sequence[np.ndarray]],
    *,
    voxel_size: float,
    mean_shift: Mapping[str, Any] | None = None,
    track: Mapping[str, Any] | None = None,
) -> PlaneSet:
    """PlanarRecon: mean-shift plane instances per fragment, then heuristic tracking and fusion.

    Parameters
    ----------
    fragment_predictions : per fragment (walk order) either a tuple
        ``(centers (M, 3), normals (M, 3), offsets (M,), plane_centers (M, 3)[, weights (M,)])``
        or a dict with those keys (``weights`` optional): the network's per-voxel outputs on
        its occupied voxels, world frame, ``n · x − d = 0``.
    voxel_size : voxel edge of the predictions (metres).
    mean_shift : keyword arguments of :func:`~semstruct.methods.planarrecon.clustering.mean_shift_planes`.
    track : keyword arguments of :func:`~semstruct.methods.planarrecon.tracking.heuristic_track`.

    Returns
    -------
    The tracked scene PlaneSet.
    """
    sets = []
    for pred in fragment_predictions:
        c, n, d, pc, w = _attributes(pred)
        sets.append(mean_shift_planes(c, n, d, pc, voxel_size=voxel_size, weights=w, **dict(mean_shift or {})))
    return heuristic_track(sets, voxel_size=voxel_size, **dict(track or {}))
