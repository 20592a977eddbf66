"""Orbit cameras around a :class:`~semstruct.types.procedural_object.ProceduralObject` and its ray-cast views.

The multi-view object data of Ch. 4 (§4.3.1's orientation-conditioned training views, the
MVImgNet stand-in): cameras on a sphere around the origin looking at the object, azimuth
all round and elevation −10°…60° by default.

Orbit convention: azimuth 0 puts the camera on the +y axis, in front of the object
(objects face +y, :mod:`semstruct.data.synth.objects`); azimuth grows counter-clockwise seen
from above (+z), so azimuth 90 is the object's left side (−x) and 180 its back; elevation
is the angle above the ``z = 0`` plane. Poses are 4×4 camera-to-world in the OpenCV camera
frame (x right, y down, z forward) with the world +z up in the image, as in
:mod:`semstruct.render.raycast`; depth is z-depth.

Shading is Lambertian with one light at the camera (a head light) plus ambient, so the
shape reads in every view and the shading is the same at every azimuth.
"""

from __future__ import annotations

import numpy as np

from semstruct.render.raycast import cast_pixels
from semstruct.types.procedural_object import ProceduralObject

DEFAULT_DISTANCE = 2.5
"""Camera distance from the origin: the unit sphere fills ~80 % of the view of
:func:`~semstruct.render.raycast.default_intrinsics` (58° field of view)."""

AMBIENT = 0.35
"""Shade of a surface seen edge-on; a surface facing the camera gets 1."""


def orbit_pose(azimuth_deg: float, elevation_deg: float, distance: float = DEFAULT_DISTANCE) -> np.ndarray:
    """Camera-to-world pose (4, 4), OpenCV frame, of a camera on the orbit looking at the origin.

    The camera centre is ``distance · (−sin a · cos e, cos a · cos e, sin e)`` for azimuth
    ``a`` and elevation ``e``; its image is upright (world +z projects upwards).
    """
    if distance <= 0:
        raise ValueError(f"distance must be positive, got {distance}")
    if not -90 < elevation_deg < 90:
        raise ValueError(f"elevation must lie strictly between -90 and 90 degrees, got {elevation_deg}")
    a, e = np.radians(azimuth_deg), np.radians(elevation_deg)
    centre = distance * np.array([-np.sin(a) * np.cos(e), np.cos(a) * np.cos(e), np.sin(e)])
    forward = -centre / distance
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, centre
    return pose


def sample_orbit(
    rng: np.random.Generator,
    n: int,
    elevation_range: tuple[float, float] = (-10.0, 60.0),
    distance: float = DEFAULT_DISTANCE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` random orbit cameras: poses (n, 4, 4), azimuths (n,) in [0, 360) and elevations (n,), degrees.

    Azimuth is uniform all round, elevation uniform (in degrees) in ``elevation_range``.
    """
    lo, hi = elevation_range
    if not -90 < lo <= hi < 90:
        raise ValueError(f"elevation_range must satisfy -90 < lo <= hi < 90, got {elevation_range}")
    azimuths = rng.uniform(0.0, 360.0, n)
    elevations = rng.uniform(lo, hi, n)
    poses = np.stack([orbit_pose(a, e, distance) for a, e in zip(azimuths, elevations)]) if n else np.zeros((0, 4, 4))
    return poses, azimuths, elevations


def render_object(
    obj: ProceduralObject,
    K: np.ndarray,
    pose: np.ndarray,
    width: int = 32,
    height: int = 32,
    background: int = 255,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ray-cast one shaded view of ``obj``.

    Parameters
    ----------
    obj : ProceduralObject
    K : (3, 3) array
        Intrinsics for a ``width × height`` image (e.g. ``default_intrinsics(width, height)``).
    pose : (4, 4) array
        Camera-to-world, OpenCV camera frame (e.g. from :func:`orbit_pose`).
    width, height : int
    background : int
        Grey level of pixels that miss the object (255 = white, as Blender NeRF renders
        composite onto).

    Returns
    -------
    color : (H, W, 3) uint8
        Face colour × (``AMBIENT`` + (1 − ``AMBIENT``)·|cos θ|), θ the angle between the
        face normal and the view ray (head light; |·| because a ray may see a face of one
        primitive from inside another where parts interpenetrate).
    alpha : (H, W) bool
        True where the object is hit.
    depth : (H, W) float32
        z-depth along the camera's forward axis, 0 on a miss.
    """
    face, dirs, depth, normals = cast_pixels(obj, K, pose, width, height)
    hit = np.flatnonzero(face >= 0)
    d = dirs[hit] / np.linalg.norm(dirs[hit], axis=1, keepdims=True)
    cos = np.abs(np.einsum("pi,pi->p", normals[face[hit]], d))
    shade = AMBIENT + (1.0 - AMBIENT) * cos
    color = np.full((face.size, 3), background, dtype=np.uint8)
    color[hit] = np.clip(np.round(obj.face_colors[face[hit]] * shade[:, None]), 0, 255).astype(np.uint8)
    return (
        color.reshape(height, width, 3),
        (face >= 0).reshape(height, width),
        depth.reshape(height, width).astype(np.float32),
    )
