"""Figures 2.1 and 2.4: planes coloured by instance and normal-error heat maps, seen from above a room.

Every method's planes are drawn the same way: densely sampled (one square per voxel,
:func:`semstruct.geometry.plane_sets.dense_plane_points`), splatted with a z-buffer into an
overview camera above the room, ceiling left out. Predicted instances take the colour of the
GT plane they cover most (a GT plane is claimed by its largest predicted plane; other
predicted planes get colours of their own), so equal colours mean "the same plane".
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from scipy.ndimage import grey_dilation
from scipy.spatial import cKDTree

from semstruct.data.synth.trajectories import look_rotation
from semstruct.geometry.plane_sets import dense_plane_points
from semstruct.types.fragments import FragmentScene
from semstruct.types.plane_set import PlaneSet
from semstruct.viz.plane_recording import plane_palette

__all__ = ["overview_camera", "splat", "aligned_labels", "plane_image", "error_image", "plot_plane_panels"]


def overview_camera(room: FragmentScene, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """``(K (3, 3), cam_to_world (4, 4))`` looking down at 55° onto the room centre from outside one wall."""
    lo, hi = room.scene.mesh.bounds
    centre = (lo + hi) / 2
    extent = float(np.linalg.norm(hi[:2] - lo[:2]))
    eye = centre + np.array([0.0, -0.55 * extent, 0.85 * extent])
    pose = np.eye(4)
    forward = (centre - eye) / np.linalg.norm(centre - eye)
    pose[:3, :3] = look_rotation(forward[None])[0]
    pose[:3, 3] = eye
    f = 1.0 * width
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
    return K, pose


def splat(points: np.ndarray, values: np.ndarray, K: np.ndarray, pose: np.ndarray, width: int, height: int, *, radius: int = 1) -> np.ndarray:
    """Nearest-point image ``(H, W)`` of per-point ``values (P,)`` (−1 where empty), dilated by ``radius`` pixels."""
    cam = (points - pose[:3, 3]) @ pose[:3, :3]
    front = cam[:, 2] > 1e-3
    cam, values = cam[front], np.asarray(values)[front]
    u = np.round(K[0, 0] * cam[:, 0] / cam[:, 2] + K[0, 2]).astype(np.int64)
    v = np.round(K[1, 1] * cam[:, 1] / cam[:, 2] + K[1, 2]).astype(np.int64)
    inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
    u, v, z, values = u[inside], v[inside], cam[inside, 2], values[inside]
    order = np.argsort(-z)  # far first, so near points overwrite
    depth_rank = np.full((height, width), -1.0)
    image = np.full((height, width), -1.0)
    image[v[order], u[order]] = values[order]
    depth_rank[v[order], u[order]] = 1.0 / z[order]
    if radius > 0:
        size = 2 * radius + 1
        near = grey_dilation(depth_rank, size=(size, size))
        # fill each empty pixel from its nearest-in-depth neighbour in the window
        grown = np.full_like(image, -1.0)
        for dy in range(-radius, radius + 1):
            for dx in range(-radius, radius + 1):
                shifted_rank = np.roll(depth_rank, (dy, dx), axis=(0, 1))
                shifted = np.roll(image, (dy, dx), axis=(0, 1))
                take = (shifted_rank == near) & (shifted_rank > 0) & (grown < 0)
                grown[take] = shifted[take]
        image = np.where(image >= 0, image, grown)
    return image


def _without_ceiling(room: FragmentScene, points: np.ndarray) -> np.ndarray:
    return points[:, 2] < room.scene.height - 0.1 if room.scene.height > 0 else np.ones(len(points), bool)


def aligned_labels(plane_set: PlaneSet, room: FragmentScene, per_side: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Dense points ``(P, 3)`` of the prediction and a display id per point (GT id, or ids above the GT's)."""
    points, labels = dense_plane_points(plane_set, per_side)
    n_gt = len(room.scene.planes)
    if len(points) == 0:
        return points, labels
    gt_of_point = room.gt_labels[cKDTree(room.gt_points).query(points)[1]]
    k = len(plane_set.planes)
    counts = np.zeros((k + 1, n_gt + 1), np.int64)
    np.add.at(counts, (labels, gt_of_point), 1)
    colour = np.arange(k + 1) + n_gt  # own colours by default
    claimed = set()
    for pred in np.argsort(-counts.sum(1)):
        if pred == 0:
            continue
        best = int(np.argmax(counts[pred]))
        if best > 0 and best not in claimed:
            colour[pred] = best
            claimed.add(best)
    return points, colour[labels]


def plane_image(room: FragmentScene, points: np.ndarray, ids: np.ndarray, width: int = 320, height: int = 240) -> np.ndarray:
    """RGB ``(H, W, 3)`` uint8 of plane ``ids`` at ``points``, white background, ceiling removed."""
    keep = _without_ceiling(room, points)
    K, pose = overview_camera(room, width, height)
    img = splat(points[keep], ids[keep], K, pose, width, height).astype(np.int64)
    palette = plane_palette(max(int(img.max(initial=0)), 1) + 1)
    return np.where(img[..., None] >= 0, palette[np.maximum(img, 0)], 255).astype(np.uint8)


def error_image(room: FragmentScene, errors_deg: np.ndarray, width: int = 320, height: int = 240) -> np.ndarray:
    """Float image ``(H, W)`` of per-GT-point normal errors (NaN where empty)."""
    keep = _without_ceiling(room, room.gt_points)
    K, pose = overview_camera(room, width, height)
    img = splat(room.gt_points[keep], errors_deg[keep], K, pose, width, height)
    return np.where(img >= 0, img, np.nan)


def plot_plane_panels(
    panels: list[tuple[str, np.ndarray]], *, errors: list[tuple[str, np.ndarray]] = (), max_error: float = 30.0, error_label: str = "normal error (°)"
) -> plt.Figure:
    """One row of RGB panels (title, image) and, below, error heat maps (red high, blue low) labelled ``error_label``."""
    cols = max(len(panels), len(errors), 1)
    rows = 1 + (len(errors) > 0)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.8 * rows), layout="constrained", squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, (title, image) in zip(axes[0], panels):
        ax.imshow(image)
        ax.set_title(title, fontsize=9)
    mappable = None
    for ax, (title, image) in zip(axes[1] if rows > 1 else [], errors):
        mappable = ax.imshow(image, cmap="jet", vmin=0.0, vmax=max_error)
        ax.set_title(title, fontsize=9)
    if mappable is not None:
        fig.colorbar(mappable, ax=axes[1].tolist(), label=error_label, shrink=0.8)
    return fig
