"""One PlanarNeRF experiment end to end: online run, mesh, culling, scores, time and memory (Chapter 3).

Every row of Tables 3.1–3.5 and every point of Figs. 3.6 and 3.8 is one
:func:`run_and_score` call: :func:`~semstruct.methods.planarnerf.online.run_online` on a
walkthrough, marching cubes over the field (:func:`~semstruct.methods.planarnerf.mesh.extract_mesh`),
the mesh culled to what the frames observed (:func:`~semstruct.methods.planarnerf.mesh.cull_to_views`)
and scored on a Chapter 2 room (:func:`~semstruct.methods.planarnerf.evaluation.evaluate_on_room`)
or, for scenes read from disk, against their frames' depth
(:func:`~semstruct.methods.planarnerf.evaluation.evaluate_mesh`). Peak memory is the resident
set above the start during training (the footnote ∤ of Table 3.1 reports training memory).

:func:`rgbd_scene_views` turns a scene read by the Replica or Neural RGB-D reader into the
walkthrough the online loop takes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from semstruct.core.resource_usage import measure
from semstruct.data.formats.rgbd_frames import RGBDFrames
from semstruct.geometry.camera import backproject
from semstruct.methods.planarnerf.evaluation import evaluate_mesh, evaluate_on_room
from semstruct.methods.planarnerf.mesh import cull_to_views, extract_mesh
from semstruct.methods.planarnerf.online import OnlineResult, OnlineSettings, run_online
from semstruct.types.fragments import FragmentScene
from semstruct.types.rgbd_frame import RGBDFrame
from semstruct.types.room_views import RoomViews

__all__ = ["RunOutcome", "run_and_score", "rgbd_scene_views", "depth_bounds"]


@dataclass
class RunOutcome:
    """A scored PlanarNeRF run.

    ``vertices (V, 3)``, ``faces (F, 3)``, ``labels (V,)`` are the culled mesh and its
    per-vertex plane labels (class + 1); ``metrics`` the scores; ``seconds`` the wall time
    of the online run, ``peak_mb`` its peak resident memory above the start, and the
    per-iteration means ``ms_per_iteration``, ``ms_geometry``, ``ms_plane`` (Table 3.1's
    time split) and ``fps`` (frames per second of the online run, Fig. 3.6).
    """

    result: OnlineResult
    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray
    metrics: dict[str, float]
    seconds: float
    peak_mb: float

    def row(self) -> dict[str, float]:
        """The metrics and costs as one flat table row."""
        h = self.result.history
        return {
            **self.metrics,
            "ms_per_iteration": float((h.time_geometry_ms + h.time_plane_ms).mean()),
            "ms_geometry": float(h.time_geometry_ms.mean()),
            "ms_plane": float(h.time_plane_ms.mean()),
            "fps": self.result.n_frames / self.seconds,
            "peak_mb": self.peak_mb,
            "seconds": self.seconds,
            "bank_size": float(h.bank_size.iloc[-1]),
        }


def run_and_score(
    views: RoomViews,
    settings: OnlineSettings,
    *,
    room: FragmentScene | None = None,
    threshold: float,
    mesh_resolution: int,
    bounds: np.ndarray | None = None,
    frame_limit: int | None = None,
    progress: bool = False,
    on_frame: Callable[..., None] | None = None,
) -> RunOutcome:
    """Run PlanarNeRF on ``views`` and score its culled mesh.

    ``room`` (the Chapter 2 room the views come from) scores against its planar
    reference; without it the reference is the depth of the frames used. ``threshold``
    is the Prec/Recall distance (m); ``mesh_resolution`` the marching-cubes samples along
    the longest side of the field's box.
    """
    with measure() as usage:
        result = run_online(views, settings, bounds=bounds, progress=progress, frame_limit=frame_limit, on_frame=on_frame)
    used = np.arange(result.n_frames)
    vertices, faces, labels = extract_mesh(result.field, result.bounds, mesh_resolution)
    trunc = settings.field_config.trunc
    vertices, faces, labels = cull_to_views(
        vertices, faces, labels, views.K, views.poses[used], np.stack([views.frames[i].depth for i in used]), margin=trunc
    )
    if room is not None:
        metrics = evaluate_on_room(vertices, labels, room, threshold=threshold)
    else:
        metrics = evaluate_mesh(vertices, labels, views, frames=used, threshold=threshold, down_sample=None)
    return RunOutcome(result, vertices, faces, labels, metrics, usage.seconds, usage.peak_bytes / 2**20)


def rgbd_scene_views(scene: RGBDFrames, plane_ids: list[np.ndarray] | None = None) -> RoomViews:
    """The frames of a scene read from disk (``K``, ``poses``, ``frame_ids``, ``color()``, ``depth()``) as a walkthrough.

    ``scene`` of the result is ``None`` (no mesh is known); ``plane_ids`` are per-frame
    ``(H, W)`` plane-id images when known (a scene we rendered), else zeros — only
    PlanarNeRF-SS can run then, as in Fig. 3.7.
    """
    frames = []
    for k, fid in enumerate(scene.frame_ids):
        depth = scene.depth(fid)
        ids = np.zeros(depth.shape, np.int32) if plane_ids is None else np.asarray(plane_ids[k], dtype=np.int32)
        frames.append(RGBDFrame(scene.color(fid), depth, ids, np.full(depth.shape, -1, dtype=np.int64)))
    return RoomViews(None, np.asarray(scene.K, dtype=np.float64), np.asarray(scene.poses, dtype=np.float64), frames, np.arange(len(frames)))


def depth_bounds(views: RoomViews, margin: float = 0.1) -> np.ndarray:
    """``(2, 3)`` box of every back-projected depth pixel of ``views``, grown by ``margin`` (m)."""
    points = np.concatenate([backproject(f.depth.astype(np.float64), views.K, p)[0] for f, p in zip(views.frames, views.poses)])
    if len(points) == 0:
        raise ValueError("the frames hold no valid depth, so the scene has no bounds")
    return np.stack([points.min(axis=0) - margin, points.max(axis=0) + margin])
