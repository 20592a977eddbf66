"""``semstruct synth room``: one generated room written as a ScanNet raw export plus its GT plane mesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from semstruct.data.formats.plane_ply import write_plane_mesh_ply
from semstruct.data.formats.scannet import write_scannet_scene
from semstruct.data.synth.rooms import random_room
from semstruct.data.synth.trajectories import walkthrough
from semstruct.render.raycast import default_intrinsics, render_sequence
from semstruct.types.plane_scene import PlaneScene


def plane_mesh_arrays(scene: PlaneScene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scene mesh with unshared vertices, so every vertex carries its face's plane id.

    Returns
    -------
    tuple[np.ndarray, np.ndarray, np.ndarray]
        ``(vertices (3F, 3), faces (F, 3), vertex_plane_ids (3F,))``.
    """
    mesh = scene.mesh
    vertices = mesh.vertices[mesh.faces].reshape(-1, 3)
    faces = np.arange(len(vertices)).reshape(-1, 3)
    return vertices, faces, np.repeat(scene.face_plane_ids, 3)


def export_room(out: str | Path, *, seed: int = 0, n_frames: int = 100, width: int = 640, height: int = 480, progress: bool = True) -> Path:
    """Generate a room and a walkthrough, render it and write ``out`` in the ScanNet raw-export layout.

    Writes ``color/``, ``depth/``, ``pose/``, ``intrinsic/`` and ``gt_mesh.ply`` (every surface,
    plane ids in the PlanarRecon vertex-colour encoding, non-planar surfaces white, in the
    world frame of the poses).
    """
    rng = np.random.default_rng(seed)
    scene = random_room(rng)
    K = default_intrinsics(width, height)
    poses = walkthrough(scene, rng, n_frames)
    frames = render_sequence(scene, K, poses, width, height, progress=progress)
    out = write_scannet_scene(out, [f.color for f in frames], [f.depth for f in frames], poses, K)
    write_plane_mesh_ply(Path(out) / "gt_mesh.ply", *plane_mesh_arrays(scene))
    return Path(out)
