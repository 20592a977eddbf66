"""PlanarNeRF meshes: marching cubes over the field's SDF with plane labels, culled to the views (§3.4.1).

A neural field is only constrained where the cameras looked; outside the frustums its SDF
is whatever the initialisation left, and marching cubes meshes that too. Evaluations of
online neural RGB-D reconstruction (Neural RGB-D, Co-SLAM) therefore cull the mesh to the
observed space before scoring it: :func:`cull_to_views` keeps the faces whose vertices some
frame sees in front of (or within ``margin`` behind) its observed depth.
"""

from __future__ import annotations

import numpy as np
import torch
from skimage.measure import marching_cubes

from semstruct.nn.devices import module_device

__all__ = ["extract_mesh", "cull_to_views"]


@torch.no_grad()
def extract_mesh(
    field: torch.nn.Module,
    bounds: np.ndarray,
    resolution: int = 128,
    *,
    chunk: int = 65536,
    min_confidence: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Marching cubes on the field's SDF and a plane label per vertex (§3.4.1 evaluation).

    Parameters
    ----------
    field : module with ``sdf(x (..., 3)) -> (...)`` and ``forward(x)["plane_logits"] (..., C)``
        (evaluated on the device of its parameters)
    bounds : (2, 3) array_like
        Box to mesh.
    resolution : int
        Grid samples along the longest box side (spacing ``max extent / (resolution − 1)``,
        the same in all axes).
    chunk : int
        Points per field evaluation.
    min_confidence : float
        Vertices whose largest plane probability is below this get label 0.

    Returns
    -------
    vertices : (V, 3) float64 world
    faces : (F, 3) int64
    vertex_labels : (V,) int64
        ``argmax`` of the plane MLP at the vertex + 1 (0 = below ``min_confidence``).
    All empty when the SDF has no zero crossing in the box.
    """
    box = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
    step = float((box[1] - box[0]).max()) / (int(resolution) - 1)
    axes = [np.arange(lo, hi + 0.5 * step, step) for lo, hi in zip(box[0], box[1])]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    device = module_device(field)
    pts = torch.as_tensor(grid, dtype=torch.float32)
    sdf = torch.cat([field.sdf(pts[s : s + chunk].to(device)).cpu() for s in range(0, len(pts), chunk)]).numpy()
    volume = sdf.reshape(*(len(a) for a in axes))
    empty = (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64))
    if not (volume.min() < 0.0 < volume.max()):
        return empty
    verts, faces, _, _ = marching_cubes(volume, level=0.0, spacing=(step, step, step))
    verts = verts + box[0]
    vt = torch.as_tensor(verts, dtype=torch.float32)
    probs = torch.cat([torch.softmax(field(vt[s : s + chunk].to(device))["plane_logits"], dim=-1).cpu() for s in range(0, len(vt), chunk)])
    conf, cls = probs.max(dim=-1)
    labels = torch.where(conf >= min_confidence, cls + 1, 0).numpy().astype(np.int64)
    return verts.astype(np.float64), faces.astype(np.int64), labels


def cull_to_views(
    vertices: np.ndarray,
    faces: np.ndarray,
    vertex_labels: np.ndarray,
    K: np.ndarray,
    poses: np.ndarray,
    depths: np.ndarray,
    *,
    margin: float = 0.1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The part of a mesh that the frames observed.

    A vertex is observed when, in at least one frame, it projects inside the image onto a
    pixel with a valid depth ``D`` and its camera depth ``z`` satisfies ``0 < z ≤ D + margin``
    (in front of the observed surface or on it). Faces with three observed vertices are
    kept; vertices no kept face uses are dropped.

    Parameters
    ----------
    vertices : (V, 3) world, faces : (F, 3) int, vertex_labels : (V,) int
    K : (3, 3) OpenCV intrinsics
    poses : (N, 4, 4) camera-to-world
    depths : (N, H, W) z-depth, 0 = invalid
    margin : float
        Metres behind the observed depth that still count as seen (the truncation band).

    Returns
    -------
    vertices (V', 3), faces (F', 3) re-indexed, vertex_labels (V',)
    """
    verts = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    depths = np.asarray(depths)
    if depths.ndim != 3 or len(depths) != len(poses):
        raise ValueError(f"depths must be (N, H, W) with N = {len(poses)} poses, got shape {depths.shape}")
    h, w = depths.shape[1:]
    seen = np.zeros(len(verts), dtype=bool)
    homog = np.concatenate([verts, np.ones((len(verts), 1))], axis=1)
    for pose, depth in zip(np.asarray(poses, dtype=np.float64), depths):
        cam = homog @ np.linalg.inv(pose).T
        z = cam[:, 2]
        front = z > 1e-6
        u = np.full(len(verts), -1)
        v = np.full(len(verts), -1)
        u[front] = np.floor(K[0, 0] * cam[front, 0] / z[front] + K[0, 2]).astype(np.int64)
        v[front] = np.floor(K[1, 1] * cam[front, 1] / z[front] + K[1, 2]).astype(np.int64)
        inside = front & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        observed = np.zeros(len(verts))
        observed[inside] = depth[v[inside], u[inside]]
        seen |= inside & (observed > 0) & (z <= observed + margin)
    keep_faces = faces[seen[faces].all(axis=1)]
    used = np.unique(keep_faces)
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return verts[used], remap[keep_faces], np.asarray(vertex_labels, dtype=np.int64)[used]
