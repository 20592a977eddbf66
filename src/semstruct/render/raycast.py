"""RGB-D rendering of a :class:`~semstruct.types.plane_scene.PlaneScene` by CPU ray casting.

Produces ScanNet-style frames (colour, z-depth in metres, plane instance ids) for the
synthetic stand-ins of Ch. 2, Ch. 3 and §7.1. Embree (through trimesh + embreex) finds the
first triangle hit by each pixel ray; the hit point is then recomputed exactly in float64
as the intersection of the ray with that triangle's plane. That is ~7× faster than asking
embree for hit locations and makes depth exact: a pixel on a GT plane back-projects onto
that plane to float precision.

Camera conventions (as ScanNet stores them): pinhole intrinsics ``K`` in pixels with pixel
centres at integer coordinates (OpenCV), poses 4×4 camera-to-world in the OpenCV camera
frame (x right, y down, z forward). Depth is z-depth along the forward axis, 0 on a miss.
"""

from __future__ import annotations

import weakref

import numpy as np
import trimesh
from semstruct.core.progress import tqdm

from semstruct.render.textures import procedural_color
from semstruct.types.plane_scene import PlaneScene
from semstruct.types.rgbd_frame import RGBDFrame

#: ScanNet's depth-camera focal length at 640×480, pixels.
SCANNET_FOCAL = 577.87

_GRAZING_COS = 0.2  # |cos| of the incidence angle below which depth may drop out
_GRAZING_DROP = 0.5  # dropout probability of such pixels


def default_intrinsics(width: int = 640, height: int = 480) -> np.ndarray:
    """ScanNet-like pinhole intrinsics (3, 3): ``fx = fy = 577.87·width/640``, principal point at the centre.

    With pixel centres at integer coordinates the centre is ``((W − 1)/2, (H − 1)/2)``,
    which is ScanNet's ``(319.5, 239.5)`` at 640×480.
    """
    if width <= 0 or height <= 0:
        raise ValueError(f"width and height must be positive, got {width}×{height}")
    f = SCANNET_FOCAL * width / 640.0
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def scale_intrinsics(K: np.ndarray, scale: float) -> np.ndarray:
    """Intrinsics (3, 3) of the same camera with an image ``scale`` times as large.

    Focal lengths scale by ``scale``; the principal point scales about the image corner
    ``(−0.5, −0.5)`` because pixel centres sit at integer coordinates, so
    ``scale_intrinsics(default_intrinsics(640, 480), 0.5) == default_intrinsics(320, 240)``.
    """
    if scale <= 0:
        raise ValueError(f"scale must be positive, got {scale}")
    out = np.array(K, dtype=np.float64)
    out[0, 0] *= scale
    out[1, 1] *= scale
    out[0, 1] *= scale
    out[:2, 2] = (out[:2, 2] + 0.5) * scale - 0.5
    return out


_CACHE: "weakref.WeakKeyDictionary[object, tuple]" = weakref.WeakKeyDictionary()


def _prepared(owner) -> tuple:
    """Embree BVH and face planes (unit normals (F, 3), offsets (F,)) of ``owner.mesh``, built once per owner.

    ``owner`` is anything holding a ``mesh`` (a :class:`PlaneScene`, a procedural object)
    and hashing by identity.
    """
    if owner not in _CACHE:
        if not trimesh.ray.has_embree:
            raise ImportError("ray casting needs embreex (pip install embreex)")
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        tri = np.asarray(owner.mesh.triangles, dtype=np.float64)
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        offsets = np.einsum("fi,fi->f", normals, tri[:, 0])
        _CACHE[owner] = (RayMeshIntersector(owner.mesh), normals, offsets)
    return _CACHE[owner]


def cast_pixels(owner, K: np.ndarray, pose: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One ray per pixel (row-major) into ``owner.mesh``.

    Returns ``(face (H·W,) int64 first-hit face, −1 on a miss; dirs (H·W, 3) ray directions
    with camera-frame z = 1; depth (H·W,) float64 z-depth, 0 on a miss; normals (F, 3) unit
    face normals)``. Depths are recomputed in float64 from the hit face's plane; hits that
    embree (float32) reports at grazing incidence without a reliable depth count as misses.
    """
    K = np.asarray(K, dtype=np.float64)
    pose = np.asarray(pose, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must have shape (3, 3), got {K.shape}")
    if pose.shape != (4, 4):
        raise ValueError(f"cam_to_world must have shape (4, 4), got {pose.shape}")
    if width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive, got {width}×{height}")
    intersector, normals, offsets = _prepared(owner)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    pixels = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1)
    # Rays with camera-frame z = 1, so the ray parameter of a hit *is* its z-depth.
    dirs = pixels @ np.linalg.inv(K).T @ pose[:3, :3].T
    origin = pose[:3, 3]
    face = intersector.intersects_first(np.broadcast_to(origin, dirs.shape), dirs).astype(np.int64)
    hit = np.flatnonzero(face >= 0)
    n = normals[face[hit]]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (offsets[face[hit]] - n @ origin) / np.einsum("pi,pi->p", n, dirs[hit])
    ok = np.isfinite(t) & (t > 0)
    face[hit[~ok]] = -1
    depth = np.zeros(u.size)
    depth[hit[ok]] = t[ok]
    return face, dirs, depth, normals


def render_rgbd(
    scene: PlaneScene,
    K: np.ndarray,
    cam_to_world: np.ndarray,
    width: int,
    height: int,
    *,
    depth_noise: float = 0.0,
    rng: np.random.Generator | None = None,
    scale: float = 1.0,
) -> RGBDFrame:
    """Ray-cast one RGB-D frame of ``scene``.

    Parameters
    ----------
    scene : PlaneScene
    K : (3, 3) array
        Intrinsics for a ``width × height`` image.
    cam_to_world : (4, 4) array
        Camera-to-world pose, OpenCV camera frame.
    width, height : int
        Image size before ``scale``.
    depth_noise : float
        Noise model of a structured-light sensor (off at 0). Each valid depth ``z`` becomes
        ``z·(1 + ε)``, ``ε ~ N(0, (depth_noise·z)²)``, i.e. σ = ``depth_noise``·z² metres;
        pixels whose ray meets the surface at grazing incidence (|cos θ| < 0.2) read 0 with
        probability 0.5. Colours and labels are not affected.
    rng : numpy.random.Generator, optional
        Required when ``depth_noise > 0``.
    scale : float
        Multiplies image size and intrinsics (see :func:`scale_intrinsics`); 0.5 renders
        a 640×480 camera at 320×240.

    Returns
    -------
    RGBDFrame
    """
    if depth_noise < 0:
        raise ValueError(f"depth_noise must be >= 0, got {depth_noise}")
    if depth_noise > 0 and rng is None:
        raise ValueError("depth_noise > 0 needs an rng")
    if scale != 1.0:
        K = scale_intrinsics(np.asarray(K, dtype=np.float64), scale)
        width, height = int(round(width * scale)), int(round(height * scale))
    face, dirs, depth, normals = cast_pixels(scene, K, cam_to_world, width, height)
    origin = np.asarray(cam_to_world, dtype=np.float64)[:3, 3]
    hit = np.flatnonzero(face >= 0)
    t = depth[hit]
    color = np.zeros((face.size, 3), dtype=np.uint8)
    color[hit] = procedural_color(origin + t[:, None] * dirs[hit], scene.face_material[face[hit]])
    plane_ids = np.zeros(face.size, dtype=np.int32)
    plane_ids[hit] = scene.face_plane_ids[face[hit]]

    if depth_noise > 0:
        depth[hit] *= 1.0 + rng.normal(0.0, 1.0, len(hit)) * depth_noise * t
        cos = np.abs(np.einsum("pi,pi->p", normals[face[hit]], dirs[hit])) / np.linalg.norm(dirs[hit], axis=1)
        drop = (cos < _GRAZING_COS) & (rng.random(len(hit)) < _GRAZING_DROP)
        depth[hit[drop]] = 0.0
        depth = np.maximum(depth, 0.0)

    return RGBDFrame(
        color=color.reshape(height, width, 3),
        depth=depth.reshape(height, width).astype(np.float32),
        plane_ids=plane_ids.reshape(height, width),
        face_ids=face.reshape(height, width),
    )


def render_sequence(
    scene: PlaneScene,
    K: np.ndarray,
    poses: np.ndarray,
    width: int,
    height: int,
    *,
    progress: bool = True,
    **kw,
) -> list[RGBDFrame]:
    """Render every pose (N, 4, 4) with :func:`render_rgbd` (same ``**kw``), with a tqdm bar.

    The scene's BVH is built once and reused for all frames.
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses must have shape (N, 4, 4), got {poses.shape}")
    return [
        render_rgbd(scene, K, pose, width, height, **kw)
        for pose in tqdm(poses, desc="render", unit="frame", disable=not progress)
    ]
