"""Chapter 2 data: 9-keyframe fragments of walkthroughs with PlanarRecon-style voxel ground truth.

A room is walked through (:func:`semstruct.data.synth.trajectories.walkthrough`), keyframes are
selected with the NeuralRecon rule (15°, 0.1 m) and grouped into fragments of 9
(:func:`~semstruct.data.synth.trajectories.fragments`). Each fragment gets

* its keyframes rendered (colour, z-depth, plane ids),
* a voxel grid over the union of its frustums (``max_depth``, PlanarRecon's 3 m), clipped to
  the room's bounding box so that no voxel lies outside the walls,
* TSDF and occupancy targets fused from the perfect depth maps, and
* per-voxel plane labels: each occupied voxel takes the plane of its nearest plane sample
  point within ``label_cutoff`` (PlanarRecon's ``save_label_full``), else 0.

Plane ids are the scene's (``k`` ↔ ``scene.planes[k − 1]``), so they agree across fragments:
that is what the tracking ground truth needs. The evaluation reference of a room
(:attr:`FragmentScene.gt_points`) is the planar surface seen by any keyframe within
``max_depth`` (the part the fragment volumes cover), back-projected from perfect depth and
thinned to one point per ``voxel_size / 2`` cell.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from semstruct.core.progress import tqdm

from semstruct.data.formats.planarrecon_gt import write_fragments, write_planarrecon_annotation, write_voxel_indices
from semstruct.data.formats.scannet import write_scannet_scene
from semstruct.data.synth.rooms import random_room
from semstruct.data.synth.trajectories import fragments as group_fragments
from semstruct.data.synth.trajectories import select_keyframes, walkthrough
from semstruct.geometry.camera import backproject
from semstruct.geometry.plane_voxels import frustum_volume, fuse_tsdf, occupancy, voxel_plane_labels
from semstruct.render.raycast import default_intrinsics, render_rgbd
from semstruct.types.fragments import Fragment, FragmentScene, FragmentSettings, voxel_centers
from semstruct.types.plane_scene import PlaneScene
from semstruct.types.rgbd_frame import RGBDFrame
from semstruct.types.room_views import RoomViews

__all__ = [
    "plane_sample_points",
    "make_fragment_scene",
    "make_fragment_set",
    "fragment_settings",
    "validation_sets",
    "write_fragment_scene",
    "fragment_views",
]


def plane_sample_points(scene: PlaneScene, spacing: float, rng: np.random.Generator) -> list[np.ndarray]:
    """Points ``(N_k, 3)`` on each of the scene's K planes, about one per ``spacing²`` of area (at least the vertices)."""
    mesh = scene.mesh
    tri = mesh.vertices[mesh.faces]
    area = mesh.area_faces
    out = []
    for k in range(1, len(scene.planes) + 1):
        faces = np.flatnonzero(scene.face_plane_ids == k)
        count = int(np.ceil(area[faces].sum() / spacing**2))
        pick = rng.choice(faces, size=count, p=area[faces] / area[faces].sum()) if count else faces[:0]
        a, b = rng.random((2, len(pick), 1))
        flip = a + b > 1
        a, b = np.where(flip, 1 - a, a), np.where(flip, 1 - b, b)
        t = tri[pick]
        samples = t[:, 0] + a * (t[:, 1] - t[:, 0]) + b * (t[:, 2] - t[:, 0])
        out.append(np.vstack([samples, tri[faces].reshape(-1, 3)]))
    return out


def _clip_to_room(scene: PlaneScene, origin: np.ndarray, dims: np.ndarray, voxel_size: float) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = scene.mesh.bounds[0] - voxel_size, scene.mesh.bounds[1] + voxel_size
    first = np.maximum(0, np.floor((lo - origin) / voxel_size)).astype(np.int64)
    last = np.minimum(dims - 1, np.ceil((hi - origin) / voxel_size)).astype(np.int64)
    return origin + first * voxel_size, np.maximum(last - first + 1, 1)


def _fragment(scene: PlaneScene, index: int, fid: int, frame_ids, poses, samples, settings: FragmentSettings) -> Fragment:
    s = settings
    K = default_intrinsics(s.width, s.height)
    frames = [render_rgbd(scene, K, pose, s.width, s.height) for pose in poses]
    origin, dims = frustum_volume(K, poses, s.width, s.height, voxel_size=s.voxel_size, max_depth=s.max_depth)
    origin, dims = _clip_to_room(scene, origin, dims, s.voxel_size)
    # NeuralRecon's loader zeroes depth beyond 3 m; the volume ends there too.
    depths = np.stack([np.where(f.depth <= s.max_depth, f.depth, 0.0).astype(np.float32) for f in frames])
    tsdf, weight = fuse_tsdf(list(depths), K, poses, origin, dims, s.voxel_size, trunc_voxels=s.trunc_voxels)
    occ = occupancy(tsdf, weight)
    labels = np.zeros(occ.size, np.int64)
    flat = np.flatnonzero(occ.reshape(-1))
    labels[flat] = voxel_plane_labels(voxel_centers(origin, dims, s.voxel_size)[flat], samples, cutoff=s.label_cutoff) + 1
    return Fragment(
        scene=index,
        fragment_id=fid,
        frame_ids=np.asarray(frame_ids, np.int64),
        K=K,
        poses=np.asarray(poses, np.float64),
        colors=np.stack([f.color for f in frames]),
        depths=depths,
        plane_ids=np.stack([f.plane_ids for f in frames]),
        origin=origin,
        voxel_size=s.voxel_size,
        tsdf=tsdf,
        weight=weight,
        occupancy=occ,
        labels=labels.reshape(dims),
    )


def make_fragment_scene(index: int, rng: np.random.Generator, settings: FragmentSettings, *, attempts: int = 20) -> FragmentScene:
    """One random room, walked through, cut into at most ``max_fragments`` fragments.

    A room too cluttered to walk through, or whose walk yields no full fragment, is redrawn.

    Raises
    ------
    ValueError
        if ``attempts`` rooms in a row give no fragment.
    """
    s = settings
    for _ in range(attempts):
        scene = random_room(rng, shape=s.shape, n_furniture=s.n_furniture, clutter=s.clutter)
        try:
            poses = walkthrough(scene, rng, s.walk_frames)
        except ValueError as err:
            if "too cluttered" not in str(err):
                raise
            continue
        groups = group_fragments(select_keyframes(poses), s.keyframes_per_fragment)[: s.max_fragments]
        if groups:
            break
    else:
        raise ValueError(f"no room with a full {s.keyframes_per_fragment}-keyframe fragment in {attempts} attempts")
    samples = plane_sample_points(scene, s.voxel_size / 2, rng)
    frags = [_fragment(scene, index, fid, ids, poses[ids], samples, s) for fid, ids in enumerate(groups)]
    points, labels = [], []
    for frag in frags:
        for depth, ids, pose in zip(frag.depths, frag.plane_ids, frag.poses):
            p, pix = backproject(depth, frag.K, pose)
            lab = ids.reshape(-1)[pix]
            points.append(p[lab > 0])
            labels.append(lab[lab > 0])
    gt_points, gt_labels = _thin(np.vstack(points), np.concatenate(labels), s.voxel_size / 2)
    return FragmentScene(index, scene, frags, gt_points, gt_labels, s)


def _thin(points: np.ndarray, labels: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """One point per (cell, label): the first in each occupied cell of each plane."""
    key = np.c_[np.floor(points / cell).astype(np.int64), labels]
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    return points[first], labels[first].astype(np.int64)


def make_fragment_set(seed: int, n_rooms: int, settings: FragmentSettings, *, desc: str = "rooms") -> list[FragmentScene]:
    """``n_rooms`` rooms from the generator seeded ``seed`` (room ``i`` from ``(seed, i)``)."""
    if n_rooms < 1:
        raise ValueError(f"n_rooms must be >= 1, got {n_rooms}")
    return [make_fragment_scene(i, np.random.default_rng((seed, i)), settings) for i in tqdm(range(n_rooms), desc=desc)]


def fragment_settings(
    *, width: int, height: int, voxel_size: float, label_cutoff: float, max_fragments: int, val_b_shape: str | None, val_b_furniture: int | None
) -> tuple[FragmentSettings, FragmentSettings]:
    """Chapter 2's two generator settings: training rooms and set A, and set B (its own shape and furniture)."""
    base = FragmentSettings(width=width, height=height, voxel_size=voxel_size, label_cutoff=label_cutoff, max_fragments=max_fragments)
    return base, replace(base, shape=val_b_shape, n_furniture=val_b_furniture)


def validation_sets(seed: int, n_rooms: int, base: FragmentSettings, set_b: FragmentSettings) -> dict[str, list[FragmentScene]]:
    """Chapter 2's validation sets: ``"A"`` from ``seed + 1`` with ``base``, ``"B"`` from ``seed + 2`` with ``set_b``.

    Room ``i`` depends only on ``(seed, i)``, so the first rooms of a smaller set are the rooms of a larger one.
    """
    return {
        "A": make_fragment_set(seed + 1, n_rooms, base, desc="validation set A"),
        "B": make_fragment_set(seed + 2, n_rooms, set_b, desc="validation set B"),
    }


def write_fragment_scene(room: FragmentScene, folder: str | Path, name: str) -> Path:
    """Write a room's keyframes in the ScanNet raw-export layout and its GT in PlanarRecon's layout.

    ``folder/<name>/{color,depth,pose,intrinsic}`` holds every keyframe (frame ids are the
    walkthrough indices), ``folder/planes_9/<name>/`` the annotation, ``fragments.pkl`` and
    the first fragment's ``indices.npz`` (voxel plane index, −1 for none).

    The floor of a generated room is ``z = 0``, a plane through the origin, which
    PlanarRecon's ``p = n / d`` cannot hold; like a ScanNet scan, the exported world frame
    therefore has its origin outside the room: every pose, point and volume origin is
    translated by ``offset = 1 m − room minimum`` (written to ``planes_9/<name>/world_offset.txt``).
    """
    folder = Path(folder)
    frags = room.fragments
    offset = 1.0 - room.scene.mesh.bounds[0]
    poses = np.concatenate([f.poses for f in frags]).copy()
    poses[:, :3, 3] += offset
    write_scannet_scene(
        folder / name,
        [c for f in frags for c in f.colors],
        [d for f in frags for d in f.depths],
        poses,
        frags[0].K,
        frame_ids=np.concatenate([f.frame_ids for f in frags]),
    )
    gt_dir = folder / "planes_9" / name
    normals, offsets = room.scene.planes[:, :3], room.scene.planes[:, 3] + room.scene.planes[:, :3] @ offset
    sign = np.where(offsets < 0, -1.0, 1.0)
    points = [p + offset for p in plane_sample_points(room.scene, room.settings.voxel_size, np.random.default_rng(room.index))]
    write_planarrecon_annotation(gt_dir, normals * sign[:, None], offsets * sign, points)
    write_fragments(
        gt_dir,
        [
            {
                "scene": name,
                "fragment_id": f.fragment_id,
                "image_ids": [int(i) for i in f.frame_ids],
                "vol_origin": f.origin + offset,
                "vol_dim": list(f.dims),
                "voxel_size": f.voxel_size,
            }
            for f in frags
        ],
    )
    write_voxel_indices(gt_dir, frags[0].labels - 1)
    np.savetxt(gt_dir / "world_offset.txt", offset[None])
    return folder / name


def fragment_views(room: FragmentScene) -> RoomViews:
    """The room's keyframes, fragment after fragment, as one walkthrough (Chapter 3 runs PlanarNeRF on it).

    Frames keep the fragments' depth cut at ``max_depth``; ``face_ids`` are not stored in a
    fragment and are −1. Every frame is a keyframe of the walk (``keyframes`` = all).
    """
    frames = [
        RGBDFrame(color, depth.astype(np.float32), ids.astype(np.int32), np.full(depth.shape, -1, dtype=np.int64))
        for f in room.fragments
        for color, depth, ids in zip(f.colors, f.depths, f.plane_ids)
    ]
    poses = np.concatenate([f.poses for f in room.fragments])
    return RoomViews(room.scene, room.fragments[0].K, poses, frames, np.arange(len(frames)))
