"""Rerun views of plane reconstructions: clouds coloured by plane, GT meshes, plane polygons, cameras."""

from __future__ import annotations

import numpy as np
import rerun as rr
from scipy.spatial import ConvexHull, QhullError

PALETTE_SEED = 7


def plane_palette(n: int) -> np.ndarray:
    """(n + 1, 3) uint8 colours: grey for id 0 (non-planar), distinct saturated colours for 1..n."""
    rng = np.random.default_rng(PALETTE_SEED)
    hues = (np.arange(n) * 0.61803398875 + rng.random()) % 1.0
    import matplotlib.colors as mcolors

    colours = mcolors.hsv_to_rgb(np.stack([hues, np.full(n, 0.75), np.full(n, 0.95)], axis=1))
    return np.concatenate([[[128, 128, 128]], (colours * 255).astype(np.uint8)]).astype(np.uint8)


def log_plane_annotations(rec: rr.RecordingStream, entity: str, n: int) -> None:
    """One ``AnnotationContext`` for plane ids 0..n under ``entity`` (id 0 = non-planar)."""
    colours = plane_palette(n)
    infos = [rr.AnnotationInfo(id=0, label="non-planar", color=tuple(colours[0]))]
    infos += [rr.AnnotationInfo(id=k, label=f"plane {k}", color=tuple(colours[k])) for k in range(1, n + 1)]
    rec.log(entity, rr.AnnotationContext(infos), static=True)


def log_labelled_points(
    rec: rr.RecordingStream, entity: str, points: np.ndarray, labels: np.ndarray, *, radius: float = 0.01, static: bool = False
) -> None:
    """A cloud whose points carry plane ids as ``class_ids`` (coloured by the annotation context).

    Parameters
    ----------
    rec : rerun.RecordingStream
        the recording.
    entity : str
        the entity path.
    points : np.ndarray
        (N, 3) metres.
    labels : np.ndarray
        (N,) plane ids (0 = non-planar).
    radius : float, optional
        point radius (m).
    static : bool, optional
        log it for every time of every timeline (a result that does not change over a run;
        without it, a cloud logged outside the ``frame`` timeline is hidden on that timeline).
    """
    rec.log(entity, rr.Points3D(points, class_ids=np.asarray(labels, dtype=np.uint16), radii=radius), static=static)


def log_face_labelled_mesh(rec: rr.RecordingStream, entity: str, vertices: np.ndarray, faces: np.ndarray, face_ids: np.ndarray) -> None:
    """A mesh coloured per face by plane id (vertices unshared so each face keeps its colour)."""
    colours = plane_palette(int(face_ids.max(initial=0)))
    corners = vertices[faces].reshape(-1, 3)
    rec.log(
        entity,
        rr.Mesh3D(
            vertex_positions=corners,
            triangle_indices=np.arange(len(corners)).reshape(-1, 3),
            vertex_colors=np.repeat(colours[face_ids], 3, axis=0),
            class_ids=np.repeat(np.asarray(face_ids, dtype=np.uint16), 3),  # hover names the plane (annotation context)
        ),
        static=True,
    )


def log_labelled_mesh(
    rec: rr.RecordingStream, entity: str, vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, *, static: bool = False
) -> None:
    """A mesh whose vertices carry plane ids: coloured by :func:`plane_palette`, ids as ``class_ids`` for hover.

    rerun 0.41 does not colour a ``Mesh3D`` from its ``class_ids`` (a mesh with ids only is
    drawn white on the viewer's white background), so the colours are explicit.

    Parameters
    ----------
    rec : rerun.RecordingStream
        the recording.
    entity : str
        the entity path.
    vertices : np.ndarray
        (V, 3) metres.
    faces : np.ndarray
        (F, 3) vertex indices.
    labels : np.ndarray
        (V,) plane ids (0 = non-planar; negative ids are drawn as 0).
    static : bool, optional
        log it for every time of every timeline.
    """
    ids = np.clip(np.asarray(labels, dtype=np.int64), 0, None)
    colours = plane_palette(int(ids.max(initial=0)))[ids]
    rec.log(
        entity,
        rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces, vertex_colors=colours, class_ids=ids.astype(np.uint16)),
        static=static,
    )


def plane_polygons(points: np.ndarray, labels: np.ndarray, planes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each plane as the convex polygon of its points projected onto it, fan-triangulated.

    Returns
    -------
    tuple[np.ndarray, np.ndarray, np.ndarray]
        ``(vertices (V, 3), triangles (T, 3), triangle_plane_ids (T,))``; planes with fewer than
        three non-collinear points are skipped.
    """
    vertices, triangles, ids = [], [], []
    offset = 0
    for k, plane in enumerate(planes, start=1):
        p = points[labels == k]
        if len(p) < 3:
            continue
        n = plane[:3]
        p = p - (p @ n - plane[3])[:, None] * n
        u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        uv = np.stack([p @ u, p @ v], axis=1)
        try:
            hull = ConvexHull(uv).vertices
        except QhullError:
            continue
        ring = p[hull]
        vertices.append(ring)
        triangles.append(offset + np.stack([np.zeros(len(ring) - 2, int), np.arange(1, len(ring) - 1), np.arange(2, len(ring))], axis=1))
        ids.append(np.full(len(ring) - 2, k))
        offset += len(ring)
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), int), np.zeros(0, int)
    return np.concatenate(vertices), np.concatenate(triangles), np.concatenate(ids)


def log_plane_polygons(rec: rr.RecordingStream, entity: str, points: np.ndarray, labels: np.ndarray, planes: np.ndarray) -> None:
    """The predicted planes as polygon meshes (see :func:`plane_polygons`)."""
    vertices, triangles, ids = plane_polygons(points, labels, planes)
    if len(triangles):
        log_face_labelled_mesh(rec, entity, vertices, triangles, ids)


def log_camera(
    rec: rr.RecordingStream, entity: str, K: np.ndarray, cam_to_world: np.ndarray, image: np.ndarray, *, static: bool = False
) -> None:
    """A camera as ``Transform3D`` (camera-to-world) + ``Pinhole`` (OpenCV frame) with its image under it."""
    h, w = image.shape[:2]
    rec.log(entity, rr.Transform3D(translation=cam_to_world[:3, 3], mat3x3=cam_to_world[:3, :3]), static=static)
    rec.log(entity, rr.Pinhole(image_from_camera=K, resolution=[w, h], camera_xyz=rr.ViewCoordinates.RDF), static=static)
    rec.log(f"{entity}/image", rr.Image(image), static=static)
