"""Ground-truth plane meshes as PLY with PlanarRecon's vertex-colour encoding of plane ids.

PlanarRecon (``generate_gt`` and its evaluation) stores a plane index ``id >= 0`` in a
vertex colour through ``v = (id + 1) * 100``, ``R = v // 65536``, ``G = (v // 256) % 256``,
``B = v % 256``, and decodes ``id = (R * 65536 + G * 256 + B) // 100 - 1``; white
(255, 255, 255) marks non-planar vertices. This project numbers planes 1..K and uses 0 for
non-planar, so project id ``p >= 1`` is PlanarRecon id ``p - 1`` (``v = 100 p``) and
project id 0 is white.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

WHITE = (255, 255, 255)
"""Vertex colour of non-planar vertices (project plane id 0)."""

MAX_PLANE_ID = (2**24 - 1) // 100
"""Largest project plane id whose code ``100 * id`` fits the 24 bits of an RGB colour."""

_WHITE_CODE = 2**24 - 1


class PlaneMeshFormatError(ValueError):
    """A PLY file that is not a plane mesh in the PlanarRecon encoding; the message names it."""


def encode_plane_colors(ids: np.ndarray) -> np.ndarray:
    """Vertex colours of project plane ids in the PlanarRecon encoding.

    Parameters
    ----------
    ids : np.ndarray
        (V,) integer plane ids, 0 = non-planar, 1..``MAX_PLANE_ID`` = planes.

    Returns
    -------
    np.ndarray
        (V, 3) uint8 RGB: white for id 0, else the 24-bit code ``100 * id`` split into
        R = code // 65536, G = (code // 256) % 256, B = code % 256.

    Raises
    ------
    ValueError
        if an id is not an integer, negative or above ``MAX_PLANE_ID``.
    """
    ids = np.asarray(ids)
    if ids.ndim != 1 or not (np.issubdtype(ids.dtype, np.integer) or ids.size == 0):
        raise ValueError(f"plane ids must be a (V,) integer array, got shape {ids.shape} dtype {ids.dtype}")
    ids = ids.astype(np.int64)
    if ids.size and (ids.min() < 0 or ids.max() > MAX_PLANE_ID):
        raise ValueError(
            f"plane ids must lie in 0..{MAX_PLANE_ID} (24-bit colour codes), got {ids.min()}..{ids.max()}"
        )
    code = np.where(ids == 0, _WHITE_CODE, ids * 100)
    return np.stack([code // 65536, (code // 256) % 256, code % 256], axis=1).astype(np.uint8)


def decode_plane_colors(rgb: np.ndarray) -> np.ndarray:
    """Project plane ids of vertex colours in the PlanarRecon encoding.

    White and black decode to 0 (non-planar; PlanarRecon's formula gives black id -1),
    any other colour to ``(R * 65536 + G * 256 + B) // 100``, i.e. PlanarRecon's id + 1.

    Parameters
    ----------
    rgb : np.ndarray
        (V, 3) integer colours in 0..255.

    Returns
    -------
    np.ndarray
        (V,) int64 plane ids.

    Raises
    ------
    ValueError
        if a colour is neither white nor a multiple of 100 as a 24-bit code:
        it cannot come from the encoding (an ordinary RGB-coloured mesh, e.g. a
        ScanNet ``_vh_clean_2.ply``, would otherwise decode to arbitrary ids).
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 2 or rgb.shape[1] != 3:
        raise ValueError(f"colours must have shape (V, 3), got {rgb.shape}")
    rgb = rgb.astype(np.int64)
    if rgb.size and (rgb.min() < 0 or rgb.max() > 255):
        raise ValueError(f"colour channels must lie in 0..255, got {rgb.min()}..{rgb.max()}")
    code = rgb[:, 0] * 65536 + rgb[:, 1] * 256 + rgb[:, 2]
    stray = (code != _WHITE_CODE) & (code % 100 != 0)
    if stray.any():
        first = tuple(int(c) for c in rgb[np.argmax(stray)])
        raise ValueError(
            f"{int(stray.sum())} vertex colour(s) are not PlanarRecon plane codes (white or a multiple of 100), "
            f"e.g. RGB {first}"
        )
    return np.where(code == _WHITE_CODE, 0, code // 100)


def write_plane_mesh_ply(
    path: str | Path, vertices: np.ndarray, faces: np.ndarray, vertex_plane_ids: np.ndarray
) -> Path:
    """Write a triangle mesh with plane ids as vertex colours (PlanarRecon encoding) to PLY.

    The file is binary little-endian with ``float`` x, y, z (float32), ``uchar`` red,
    green, blue, and faces as ``list uchar int vertex_indices``, written directly with
    numpy (not trimesh's exporter, which adds an alpha channel).

    Parameters
    ----------
    path : str or Path
        the ``.ply`` file to write; its folder must exist.
    vertices : np.ndarray
        (V, 3) float vertex positions.
    faces : np.ndarray
        (F, 3) integer vertex indices into ``vertices``.
    vertex_plane_ids : np.ndarray
        (V,) project plane ids, 0 = non-planar.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        on wrong shapes, face indices out of range, or ids that
        :func:`encode_plane_colors` rejects.
    """
    path = Path(path)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must have shape (V, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or not (np.issubdtype(faces.dtype, np.integer) or faces.size == 0):
        raise ValueError(f"faces must be an (F, 3) integer array, got shape {faces.shape} dtype {faces.dtype}")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"face indices must lie in 0..{len(vertices) - 1}, got {faces.min()}..{faces.max()}")
    if np.shape(vertex_plane_ids) != (len(vertices),):
        raise ValueError(f"vertex_plane_ids must have shape ({len(vertices)},), got {np.shape(vertex_plane_ids)}")
    colors = encode_plane_colors(vertex_plane_ids)

    vertex_rows = np.empty(
        len(vertices), dtype=[("xyz", "<f4", (3,)), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
    )
    vertex_rows["xyz"] = vertices
    vertex_rows["red"], vertex_rows["green"], vertex_rows["blue"] = colors.T
    face_rows = np.empty(len(faces), dtype=[("count", "u1"), ("indices", "<i4", (3,))])
    face_rows["count"] = 3
    face_rows["indices"] = faces
    header = (
        "ply\n"
        "format binary_little_endian 1.0\n"
        "comment plane ids as vertex colours, PlanarRecon encoding (semstruct)\n"
        f"element vertex {len(vertices)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        f"element face {len(faces)}\n"
        "property list uchar int vertex_indices\n"
        "end_header\n"
    )
    with path.open("wb") as stream:
        stream.write(header.encode("ascii"))
        stream.write(vertex_rows.tobytes())
        stream.write(face_rows.tobytes())
    return path


_MAX_HEADER = 1 << 16  # bytes a PLY header may take


def _check_complete(path: Path) -> dict[str, int]:
    """The element counts the header declares; an ASCII body with fewer data lines is truncated.

    Binary bodies are checked against the header by trimesh ("unexpected length"), so only
    an ASCII body is read here.
    """
    with path.open("rb") as stream:
        head = stream.read(_MAX_HEADER)
        end = head.find(b"end_header")
        if not head.startswith(b"ply") or end < 0:
            raise PlaneMeshFormatError(f"{path}: not a PLY file (no 'ply' ... 'end_header' in its first {_MAX_HEADER} bytes)")
        header = head[:end].decode("ascii", errors="replace").splitlines()
        ascii_body = any(line.split()[:2] == ["format", "ascii"] for line in header)
        body = head[end:] + stream.read() if ascii_body else b""
    counts = {}
    for line in header:
        words = line.split()
        if len(words) == 3 and words[0] == "element" and words[1].isidentifier() and words[2].isdigit():
            counts[words[1]] = int(words[2])
    if ascii_body:
        body_lines = sum(1 for line in body.splitlines()[1:] if line.strip())
        if body_lines < sum(counts.values()):
            declared = ", ".join(f"{n} {name}" for name, n in counts.items())
            raise PlaneMeshFormatError(f"{path}: truncated: the header declares {declared} ({sum(counts.values())} lines), the file holds {body_lines}")
    return counts


def read_plane_mesh_ply(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a plane mesh PLY with plane ids as vertex colours (PlanarRecon encoding).

    Parsed by ``trimesh.load(..., process=False)``, so any PLY flavour (ASCII or binary,
    with or without alpha) is accepted and vertices are neither merged nor reordered;
    polygons with more than three corners come back fan-triangulated by trimesh.

    Parameters
    ----------
    path : str or Path
        the ``.ply`` file.

    Returns
    -------
    vertices : np.ndarray
        (V, 3) float64 positions, in file order.
    faces : np.ndarray
        (F, 3) int64 vertex indices.
    vertex_plane_ids : np.ndarray
        (V,) int64 project plane ids, 0 = non-planar.

    Raises
    ------
    FileNotFoundError
        if ``path`` does not exist.
    PlaneMeshFormatError
        naming the file, if it is not a readable PLY mesh with
        faces, is truncated, has a face index outside the vertices or a non-finite
        vertex (naming the entry), has no vertex colours, or has colours outside the
        encoding.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing file")
    declared = _check_complete(path)
    try:
        mesh = trimesh.load(path, file_type="ply", process=False)
    except Exception as exc:  # trimesh raises many types for malformed files; all mean "not a PLY mesh"
        raise PlaneMeshFormatError(f"{path}: unreadable PLY ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh):
        raise PlaneMeshFormatError(f"{path}: expected a PLY mesh with faces, got a {type(mesh).__name__}")
    vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    if len(vertices) != declared.get("vertex", len(vertices)):
        raise PlaneMeshFormatError(f"{path}: the header declares {declared['vertex']} vertices, the file holds {len(vertices)}")
    if len(faces) == 0:
        raise PlaneMeshFormatError(f"{path}: expected a PLY mesh with faces, found none")
    outside = (faces < 0) | (faces >= len(vertices))
    if outside.any():
        face = int(np.argmax(outside.any(axis=1)))
        raise PlaneMeshFormatError(
            f"{path}: face {face} has vertex indices {faces[face].tolist()}, outside 0..{len(vertices) - 1}"
        )
    if not np.isfinite(vertices).all():
        raise PlaneMeshFormatError(f"{path}: vertex {int(np.argmax(~np.isfinite(vertices).all(axis=1)))} has a non-finite coordinate")
    # Without per-vertex colours trimesh reports kind None (or "face"), and vertex_colors
    # would be an invented default grey.
    if mesh.visual.kind != "vertex":
        raise PlaneMeshFormatError(f"{path}: PLY has no vertex colours (red, green, blue), so no plane ids")
    try:
        ids = decode_plane_colors(mesh.visual.vertex_colors[:, :3])
    except ValueError as exc:
        raise PlaneMeshFormatError(f"{path}: {exc}") from exc
    return vertices, faces, ids.astype(np.int64)
