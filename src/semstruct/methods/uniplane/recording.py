"""Rerun view of Chapter 2: per validation room, its fragments on a ``frame`` timeline and every method's planes.

Under ``uniplane/<set>/room<i>/``: ``gt/mesh`` (the room mesh coloured by plane id),
``gt/points`` (the evaluation reference), per fragment (time ``frame`` = the walk index of
its first keyframe) the keyframe cameras with their images and the predicted occupancy as a
voxel-centre cloud, and ``<method>/planes`` as a mesh of voxel squares coloured by the
method's own instance ids.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from semstruct.geometry.plane_sets import patch_mesh
from semstruct.types.fragments import FragmentScene
from semstruct.types.plane_set import PlaneSet
from semstruct.viz.blueprint import scene_tabs
from semstruct.viz.plane_recording import log_camera, log_face_labelled_mesh, log_labelled_points, log_plane_annotations

__all__ = ["log_room", "log_fragment_occupancy", "log_method_planes", "room_layout"]


def log_room(rec: rr.RecordingStream, base: str, room: FragmentScene) -> None:
    """GT mesh, GT points and the keyframe cameras of every fragment (``frame`` timeline)."""
    log_plane_annotations(rec, base, max(len(room.scene.planes), 1))
    mesh = room.scene.mesh
    log_face_labelled_mesh(rec, f"{base}/gt/mesh", mesh.vertices, mesh.faces, room.scene.face_plane_ids)
    log_labelled_points(rec, f"{base}/gt/points", room.gt_points, room.gt_labels, radius=0.02, static=True)
    for frag in room.fragments:
        for frame_id, pose, color in zip(frag.frame_ids, frag.poses, frag.colors):
            rec.set_time("frame", sequence=int(frame_id))
            log_camera(rec, f"{base}/camera", frag.K, pose, color)
    rec.reset_time()


def log_fragment_occupancy(rec: rr.RecordingStream, base: str, room: FragmentScene, occupancy_probs: list[np.ndarray], threshold: float = 0.5) -> None:
    """Each fragment's predicted occupied voxels (prob ≥ ``threshold``) from its first keyframe on."""
    for frag, prob in zip(room.fragments, occupancy_probs):
        rec.set_time("frame", sequence=int(frag.frame_ids[0]))
        occupied = prob.reshape(-1) >= threshold
        rec.log(f"{base}/occupancy", rr.Points3D(frag.centers()[occupied], radii=frag.voxel_size * 0.3, colors=[90, 90, 200]))
    rec.reset_time()


def log_method_planes(rec: rr.RecordingStream, base: str, method: str, plane_set: PlaneSet) -> bool:
    """A method's scene planes as a voxel-square mesh coloured by its instance ids (static).

    Parameters
    ----------
    rec : rerun.RecordingStream
        the chapter recording.
    base : str
        the room's entity path.
    method : str
        the method's entity name (logged as ``<base>/<method>/planes``).
    plane_set : PlaneSet
        its planes.

    Returns
    -------
    bool
        whether anything was logged (a method that found no plane logs nothing).
    """
    vertices, triangles, labels = patch_mesh(plane_set)
    if len(triangles):
        log_face_labelled_mesh(rec, f"{base}/{method}/planes", vertices, triangles, labels)
    return bool(len(triangles))


def room_layout(rooms: Mapping[str, Mapping[str, str]], *, textured: Sequence[str] = ()) -> rrb.Tabs:
    """Tabs per validation room: GT planes beside each method's planes, the keyframe below.

    Parameters
    ----------
    rooms : Mapping[str, Mapping[str, str]]
        room entity path → (method label → the entity name :func:`log_method_planes`
        logged it under).
    textured : Sequence[str], optional
        the rooms that also hold ``uniplane_textured`` (the §2.4 texture refinement).

    Returns
    -------
    rerun.blueprint.Tabs
        for :func:`semstruct.viz.blueprint.send_layout` on the ``frame`` timeline.
    """
    scenes = {}
    for base, methods in rooms.items():
        parts = {"GT planes (evaluation points)": ["gt/points"], **{label: [entity] for label, entity in methods.items()}}
        if base in textured:
            parts["UniPlane, textured"] = ["uniplane_textured"]
        parts["occupancy of the current fragment, keyframe camera"] = ["occupancy", "camera"]
        scenes[base] = parts
    return scene_tabs(scenes, images={base: {"input keyframe": "camera"} for base in rooms}, names={b: b.split("/", 1)[-1] for b in rooms})
