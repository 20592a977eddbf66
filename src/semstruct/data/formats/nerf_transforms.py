"""The NeRF ``transforms.json`` layout (Blender synthetic set; read by instant-ngp, nerfstudio, threestudio).

A folder holds::

    transforms.json
    images/r_000.png, images/r_001.png, …     8-bit RGB or RGBA PNGs

and ``transforms.json`` is::

    {"camera_angle_x": …, "camera_angle_y": …,        horizontal / vertical field of view, radians
     "fl_x": …, "fl_y": …, "cx": …, "cy": …, "w": …, "h": …,   pinhole intrinsics, pixels
     "frames": [{"file_path": "images/r_000.png",
                 "transform_matrix": [[…4…], […], […], [0, 0, 0, 1]],
                 …per-frame extra keys…}, …],
     …extra keys…}

Decisions, where the format leaves a choice:

* ``file_path`` is relative to the folder and written **with** its ``.png`` extension
  (nerfstudio needs it, instant-ngp accepts it). On reading, a path without an extension
  is also accepted and tried with ``.png`` appended, as the Blender synthetic set stores
  ``./train/r_0``.
* ``transform_matrix`` is camera-to-world in the OpenGL/Blender camera frame (x right,
  y up, z backward). This package's poses are OpenCV (x right, y down, z forward):
  ``T_gl = T_cv @ diag(1, −1, −1, 1)`` and back the same way
  (:func:`semstruct.data.formats.neural_rgbd.opengl_to_opencv`).
* ``cx, cy`` follow instant-ngp and nerfstudio, whose pixel ``(i, j)`` covers
  ``[i, i + 1) × [j, j + 1)`` (ray through ``i + 0.5``): the written value is
  ``K[0, 2] + 0.5`` for this package's OpenCV ``K`` with pixel centres at integers, and
  reading subtracts it again. When a file has no ``fl_x``, the focal length comes from
  ``camera_angle_x`` and the image width, ``fx = w / (2 tan(camera_angle_x / 2))``, with
  ``fy = fx`` and the principal point at the image centre.
* Extra keys (``category``, ``caption`` at the top level, ``azimuth``/``elevation`` per
  frame) are allowed by the format and ignored by the readers above.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from semstruct.data.formats.neural_rgbd import opengl_to_opencv
from semstruct.data.formats.rgbd_frames import open_image, valid_poses

TRANSFORMS_FILE = "transforms.json"
IMAGE_DIR = "images"
_RESERVED = ("camera_angle_x", "camera_angle_y", "fl_x", "fl_y", "cx", "cy", "w", "h", "frames")
_FRAME_RESERVED = ("file_path", "transform_matrix")


class NerfTransformsError(ValueError):
    """A ``transforms.json`` folder that breaks the layout; the message names the file and key."""


def write_transforms(
    folder: str | Path,
    images: np.ndarray | Sequence[np.ndarray],
    poses_opencv: np.ndarray,
    K: np.ndarray,
    *,
    extra: Mapping | None = None,
    frame_extra: Sequence[Mapping] | None = None,
) -> Path:
    """Write ``images/r_%03d.png`` and ``transforms.json`` into ``folder``; return the JSON's path.

    Parameters
    ----------
    images : (N, H, W, 3|4) uint8
        RGB or RGBA views, one per pose.
    poses_opencv : (N, 4, 4)
        Camera-to-world in the OpenCV camera frame; written in the OpenGL frame.
    K : (3, 3)
        OpenCV intrinsics of the ``W × H`` images (no skew).
    extra : mapping, optional
        JSON-serialisable top-level keys (e.g. ``category``, ``caption``).
    frame_extra : sequence of N mappings, optional
        JSON-serialisable keys added to each frame (e.g. ``azimuth``, ``elevation``).
    """
    images = np.asarray(images)
    poses = np.asarray(poses_opencv, dtype=np.float64)
    K = np.asarray(K, dtype=np.float64)
    if images.ndim != 4 or images.shape[-1] not in (3, 4) or images.dtype != np.uint8:
        raise ValueError(f"images must be uint8 with shape (N, H, W, 3|4), got {images.dtype} {images.shape}")
    if poses.shape != (len(images), 4, 4):
        raise ValueError(f"poses_opencv must have shape ({len(images)}, 4, 4), got {poses.shape}")
    if K.shape != (3, 3) or K[0, 1] != 0:
        raise ValueError(f"K must be a (3, 3) pinhole matrix without skew, got {K.tolist()}")
    extra = dict(extra or {})
    if clash := sorted(set(extra) & set(_RESERVED)):
        raise ValueError(f"extra keys {clash} would overwrite keys of the format")
    frame_extra = [dict(f) for f in frame_extra] if frame_extra is not None else [{} for _ in images]
    if len(frame_extra) != len(images):
        raise ValueError(f"frame_extra must have {len(images)} entries, got {len(frame_extra)}")
    if clash := sorted({k for f in frame_extra for k in f} & set(_FRAME_RESERVED)):
        raise ValueError(f"frame_extra keys {clash} would overwrite keys of the format")

    folder = Path(folder)
    (folder / IMAGE_DIR).mkdir(parents=True, exist_ok=True)
    h, w = images.shape[1:3]
    fx, fy = K[0, 0], K[1, 1]
    frames = []
    for i, (image, pose_gl, more) in enumerate(zip(images, opengl_to_opencv(poses), frame_extra)):
        name = f"{IMAGE_DIR}/r_{i:03d}.png"
        Image.fromarray(image).save(folder / name)
        frames.append({"file_path": name, "transform_matrix": pose_gl.tolist(), **more})
    meta = {
        "camera_angle_x": 2.0 * np.arctan(w / (2.0 * fx)),
        "camera_angle_y": 2.0 * np.arctan(h / (2.0 * fy)),
        "fl_x": fx,
        "fl_y": fy,
        "cx": K[0, 2] + 0.5,
        "cy": K[1, 2] + 0.5,
        "w": int(w),
        "h": int(h),
        **extra,
        "frames": frames,
    }
    path = folder / TRANSFORMS_FILE
    path.write_text(json.dumps(meta, indent=1))
    return path


def _load(folder: Path) -> dict:
    path = folder / TRANSFORMS_FILE
    if not path.is_file():
        raise NerfTransformsError(f"{path}: file not found")
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise NerfTransformsError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(meta, dict):
        raise NerfTransformsError(f"{path}: top level must be an object, got {type(meta).__name__}")
    frames = meta.get("frames")
    if not isinstance(frames, list) or not frames:
        raise NerfTransformsError(f"{path}: key 'frames' must be a non-empty list, got {frames!r:.80}")
    for i, frame in enumerate(frames):
        if not isinstance(frame, dict):
            raise NerfTransformsError(f"{path}: frames[{i}] must be an object")
        for key in _FRAME_RESERVED:
            if key not in frame:
                raise NerfTransformsError(f"{path}: frames[{i}] has no key '{key}'")
    return meta


def _number(meta: dict, key: str, json_path: Path, default: float | None = None) -> float:
    """``meta[key]`` as a finite float (``default`` when absent), or an error naming the key and file."""
    value = meta.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise NerfTransformsError(f"{json_path}: key '{key}' must be a finite number, got {value!r:.80}")
    return float(value)


def _image_path(folder: Path, file_path: str) -> Path:
    path = folder / file_path
    if not path.suffix and not path.is_file():
        path = path.with_name(path.name + ".png")
    return path


def read_transforms(folder: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a ``transforms.json`` folder.

    Returns
    -------
    images : (N, H, W, 3|4) uint8
        RGB, or RGBA if the PNGs have an alpha channel (all frames alike).
    poses_opencv : (N, 4, 4) float64
        Camera-to-world in the OpenCV camera frame.
    K : (3, 3) float64
        OpenCV intrinsics (pixel centres at integer coordinates).

    Raises
    ------
    NerfTransformsError
        Naming the file and the key or frame: a missing key, an intrinsic that is not a
        finite number, a pose that is not a finite rigid 4x4 transform, a missing or
        unreadable image, or images of different sizes.
    """
    folder = Path(folder)
    meta = _load(folder)
    json_path = folder / TRANSFORMS_FILE
    images, poses = [], []
    for i, frame in enumerate(meta["frames"]):
        try:
            matrix = np.asarray(frame["transform_matrix"], dtype=np.float64)
        except (TypeError, ValueError):
            matrix = np.zeros(0)
        if matrix.shape != (4, 4) or not np.isfinite(matrix).all():
            raise NerfTransformsError(f"{json_path}: frames[{i}].transform_matrix must be a finite 4x4 matrix")
        poses.append(matrix)
        if not isinstance(frame["file_path"], str):
            raise NerfTransformsError(f"{json_path}: frames[{i}].file_path must be a string, got {frame['file_path']!r:.80}")
        path = _image_path(folder, frame["file_path"])
        if not path.is_file():
            raise NerfTransformsError(f"{json_path}: frames[{i}].file_path: image {path} not found")
        with open_image(path, NerfTransformsError) as im:
            images.append(np.asarray(im.convert("RGBA" if "A" in im.getbands() else "RGB")))
        if images[-1].shape != images[0].shape:
            first = images[0].shape
            raise NerfTransformsError(f"{path}: shape {images[-1].shape} differs from the first frame's {first}")
    valid_poses(np.stack(poses), list(range(len(poses))), json_path, NerfTransformsError)
    h, w = images[0].shape[:2]
    for key, size in (("w", w), ("h", h)):
        if key in meta and _number(meta, key, json_path) != size:
            raise NerfTransformsError(f"{json_path}: key '{key}' is {meta[key]} but the images are {w}x{h}")
    if "fl_x" in meta:
        fx = _number(meta, "fl_x", json_path)
        fy = _number(meta, "fl_y", json_path, fx)
    elif "camera_angle_x" in meta:
        fx = fy = w / (2.0 * np.tan(_number(meta, "camera_angle_x", json_path) / 2.0))
    else:
        raise NerfTransformsError(f"{json_path}: needs key 'fl_x' or 'camera_angle_x'")
    if not (np.isfinite([fx, fy]).all() and fx > 0 and fy > 0):
        raise NerfTransformsError(f"{json_path}: focal length must be positive, got fl_x={fx}, fl_y={fy}")
    cx = _number(meta, "cx", json_path, w / 2.0) - 0.5
    cy = _number(meta, "cy", json_path, h / 2.0) - 0.5
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return np.stack(images), opengl_to_opencv(np.stack(poses)), K


def read_transforms_extra(folder: str | Path) -> tuple[dict, list[dict]]:
    """The extra keys of a ``transforms.json`` folder: top-level (dict) and per frame (list of dicts)."""
    meta = _load(Path(folder))
    top = {k: v for k, v in meta.items() if k not in _RESERVED}
    frames = [{k: v for k, v in f.items() if k not in _FRAME_RESERVED} for f in meta["frames"]]
    return top, frames
