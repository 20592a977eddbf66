"""Observations of a room for the three setups of §7.1.2: single view, sparse views, video.

A room is rendered along a hand-held walkthrough, keyframes are selected with the
NeuralRecon rule, and each setup takes its frames from the keyframes: one for single view,
``k`` spread over the walk for sparse view, a run of consecutive keyframes for monocular
video. Every frame goes through the geometric prior (its depth errors, normals estimated
from that depth) before becoming vertex features.
"""

from __future__ import annotations

import numpy as np

from semstruct.data.synth.geometric_prior import DepthErrorModel, observe
from semstruct.data.synth.rooms import random_room
from semstruct.data.synth.trajectories import select_keyframes, walkthrough
from semstruct.render.raycast import default_intrinsics, render_sequence
from semstruct.types.plane_scene import PlaneScene
from semstruct.types.point_cloud import PointCloud, aggregate
from semstruct.types.room_views import RoomViews


def render_room_views(
    scene: PlaneScene, rng: np.random.Generator, n_frames: int, width: int, height: int, *, depth_noise: float = 0.0, progress: bool = False
) -> RoomViews:
    """Render a walkthrough of ``scene`` and select its keyframes."""
    K = default_intrinsics(width, height)
    poses = walkthrough(scene, rng, n_frames)
    frames = render_sequence(scene, K, poses, width, height, depth_noise=depth_noise, rng=rng, progress=progress)
    return RoomViews(scene, K, poses, frames, select_keyframes(poses))


def random_room_views(
    rng: np.random.Generator, n_frames: int, width: int, height: int, *, depth_noise: float = 0.0, attempts: int = 20
) -> RoomViews:
    """A random room and its rendered walkthrough; a room too cluttered to walk through is redrawn.

    Raises
    ------
    ValueError
        if ``attempts`` rooms in a row admit no free walkthrough.
    """
    for _ in range(attempts):
        scene = random_room(rng)
        try:
            return render_room_views(scene, rng, n_frames, width, height, depth_noise=depth_noise)
        except ValueError as err:
            if "too cluttered" not in str(err):
                raise
    raise ValueError(f"no walkable room in {attempts} attempts")


def frame_cloud(
    views: RoomViews, index: int, errors: DepthErrorModel, rng: np.random.Generator, stride: int
) -> PointCloud:
    """Vertex features of frame ``index`` through the prior (semantic labels: the synthesizer's materials)."""
    frame = views.frames[index]
    depth = errors.apply(frame.depth, rng)
    faces = frame.face_ids
    semantics = np.where(faces >= 0, views.scene.face_material[np.maximum(faces, 0)] + 1, 0)
    return observe(depth, views.K, views.poses[index], semantics, frame.plane_ids, frame_index=index, stride=stride)


def setup_frames(keyframes: np.ndarray, setup: str, rng: np.random.Generator, *, n_views: int = 1, video_keyframes: int = 20) -> np.ndarray:
    """Frame indices a setup observes: ``single`` (one keyframe), ``sparse`` (``n_views`` spread keyframes), ``video``.

    Sparse views are drawn from equal parts of the walk, so they see different parts of the
    room with little overlap; video takes ``video_keyframes`` consecutive keyframes from a
    random start.
    """
    if setup == "single":
        return keyframes[[int(rng.integers(len(keyframes)))]]
    if setup == "sparse":
        if n_views > len(keyframes):
            raise ValueError(f"sparse setup: {n_views} views asked, the walk has {len(keyframes)} keyframes")
        parts = np.array_split(keyframes, n_views)
        return np.array([part[int(rng.integers(len(part)))] for part in parts])
    if setup == "video":
        count = min(video_keyframes, len(keyframes))
        start = int(rng.integers(len(keyframes) - count + 1))
        return keyframes[start : start + count]
    raise ValueError(f"setup must be 'single', 'sparse' or 'video', got {setup!r}")


def setup_cloud(
    views: RoomViews, frames: np.ndarray, errors: DepthErrorModel, rng: np.random.Generator, *, stride: int, max_points: int
) -> PointCloud:
    """Eq. (7.2): the aggregated cloud of the given frames, thinned to ``max_points``."""
    return aggregate([frame_cloud(views, int(i), errors, rng, stride) for i in frames], max_points, rng)


def observe_setups(
    views_list: list[RoomViews],
    setups: list[tuple[str, str, int]],
    errors: DepthErrorModel,
    rng: np.random.Generator,
    *,
    stride: int,
    max_points: int,
    video_keyframes: int,
) -> list[dict]:
    """Every room in every setup: the prior's cloud and the same frames with perfect depth.

    Parameters
    ----------
    setups : list[tuple[str, str, int]]
        ``(name, kind, n_views)`` with ``kind`` as in :func:`setup_frames`.

    Returns
    -------
    list[dict]
        Dicts with ``scene`` (index into ``views_list``), ``setup`` (name), ``frames``,
        ``cloud`` (through ``errors``) and ``truth`` (perfect depth, the reference surface).
    """
    perfect = DepthErrorModel(strength=0.0)
    items = []
    for scene, views in enumerate(views_list):
        for name, kind, n_views in setups:
            frames = setup_frames(views.keyframes, kind, rng, n_views=max(n_views, 1), video_keyframes=video_keyframes)
            cloud = setup_cloud(views, frames, errors, rng, stride=stride, max_points=max_points)
            truth = setup_cloud(views, frames, perfect, rng, stride=stride, max_points=max_points)
            items.append({"scene": scene, "setup": name, "frames": frames, "cloud": cloud, "truth": truth})
    return items
