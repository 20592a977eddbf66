"""Any RGB-D scene folder: layout detection, one reader call, and its frames as a walkthrough.

:func:`detect_format` names the layout of a folder from the files that mark it
(:data:`FORMATS`); :func:`read_rgbd_scene` reads it with that layout's reader;
:func:`scene_views` loads chosen frames at a working resolution as the
:class:`~semstruct.types.room_views.RoomViews` the plane methods take (depth-camera K,
colour resized to the depth frames, z-depth cut at ``max_depth``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from semstruct.data.formats.rgbd_frames import RGBDFrames
from semstruct.types.rgbd_frame import RGBDFrame
from semstruct.types.room_views import RoomViews

__all__ = ["FORMATS", "detect_format", "read_rgbd_scene", "scene_intrinsics", "scene_views", "resize_views"]

FORMATS = ("scannet", "replica", "neural_rgbd", "tum", "7scenes")
"""Layouts :func:`read_rgbd_scene` reads."""

_MARKS = {
    "scannet": "color/, depth/, pose/ and intrinsic/",
    "replica": "results/ and traj.txt",
    "neural_rgbd": "images/, focal.txt and poses.txt",
    "tum": "rgb.txt and depth.txt",
    "7scenes": "frame-XXXXXX.depth.png files",
}


def _looks_like(folder: Path, layout: str) -> bool:
    if layout == "scannet":
        return all((folder / name).is_dir() for name in ("color", "depth", "pose", "intrinsic"))
    if layout == "replica":
        return (folder / "results").is_dir() and (folder / "traj.txt").is_file()
    if layout == "neural_rgbd":
        return (folder / "images").is_dir() and (folder / "focal.txt").is_file() and (folder / "poses.txt").is_file()
    if layout == "tum":
        return (folder / "rgb.txt").is_file() and (folder / "depth.txt").is_file()
    return next(folder.glob("frame-*.depth.png"), None) is not None


def detect_format(folder: str | Path) -> str:
    """The layout of an RGB-D scene folder, one of :data:`FORMATS`, from the files that mark it.

    Parameters
    ----------
    folder : str or Path
        the scene folder.

    Returns
    -------
    str
        the one layout whose marks are present.

    Raises
    ------
    FileNotFoundError
        if the folder does not exist.
    ValueError
        naming the folder and every layout's marks, when none or several match.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: scene folder not found")
    found = [layout for layout in FORMATS if _looks_like(folder, layout)]
    if len(found) == 1:
        return found[0]
    marks = "; ".join(f"{layout}: {_MARKS[layout]}" for layout in FORMATS)
    if not found:
        raise ValueError(f"{folder}: not an RGB-D scene folder of a known layout (looked for {marks})")
    raise ValueError(f"{folder}: matches several layouts ({', '.join(found)}); name one with the format")


def read_rgbd_scene(folder: str | Path, format: str = "auto", **options) -> RGBDFrames:
    """Read an RGB-D scene folder with the reader of its layout.

    Parameters
    ----------
    folder : str or Path
        the scene folder.
    format : str
        one of :data:`FORMATS`, or ``"auto"`` (:func:`detect_format`).
    **options
        keyword arguments of the layout's reader (``K``, ``max_difference`` for TUM, ...).

    Returns
    -------
    RGBDFrames
        the layout's scene object (``frame_ids``, ``poses``, ``color()``, ``depth()``).

    Raises
    ------
    ValueError
        for an unknown ``format``, or the layout's format error naming the bad file.
    FileNotFoundError
        naming a missing folder or file.
    """
    if format == "auto":
        format = detect_format(folder)
    if format == "scannet":
        from semstruct.data.formats.scannet import read_scannet_scene

        return read_scannet_scene(folder, **options)
    if format == "replica":
        from semstruct.data.formats.replica import read_replica_scene

        return read_replica_scene(folder, **options)
    if format == "neural_rgbd":
        from semstruct.data.formats.neural_rgbd import read_neural_rgbd_scene

        return read_neural_rgbd_scene(folder, **options)
    if format == "tum":
        from semstruct.data.formats.tum_rgbd import read_tum_scene

        return read_tum_scene(folder, **options)
    if format == "7scenes":
        from semstruct.data.formats.seven_scenes import read_seven_scenes

        return read_seven_scenes(folder, **options)
    raise ValueError(f"format must be 'auto' or one of {', '.join(FORMATS)}, got {format!r}")


def scene_intrinsics(scene: RGBDFrames) -> np.ndarray:
    """(3, 3) K of a scene's depth frames (ScanNet's ``intrinsic_depth``, the others' ``K``)."""
    if hasattr(scene, "intrinsic_depth"):
        return np.asarray(scene.intrinsic_depth, dtype=np.float64)[:3, :3]
    return np.asarray(scene.K, dtype=np.float64)


def _resize(image: np.ndarray, size: tuple[int, int], nearest: bool) -> np.ndarray:
    if image.shape[1::-1] == size:
        return image
    mode = Image.Resampling.NEAREST if nearest else Image.Resampling.BILINEAR
    if nearest:
        return np.array(Image.fromarray(image.astype(np.float32), mode="F").resize(size, mode)).astype(image.dtype)
    return np.array(Image.fromarray(image).resize(size, mode))


def scene_views(
    scene: RGBDFrames, frame_ids: Sequence[int] | None = None, *, width: int | None = None, max_depth: float | None = None
) -> RoomViews:
    """Frames of a scene read from disk as a walkthrough at a working resolution.

    Depth is resized by nearest neighbour (no mixed depths at edges), colour bilinearly to
    the depth size; ``K`` is scaled with the image (pixel centres at integers:
    ``f' = f s``, ``c' = (c + 0.5) s − 0.5``). Plane ids are unknown (zeros) and face ids −1.

    Parameters
    ----------
    scene : RGBDFrames
        a scene of :func:`read_rgbd_scene` with poses.
    frame_ids : Sequence[int], optional
        the frames, in order; default all of ``scene.frame_ids``.
    width : int, optional
        working width in pixels (height keeps the aspect); default the depth width.
    max_depth : float, optional
        depth beyond this (metres) counts as no reading.

    Returns
    -------
    RoomViews
        ``scene`` None, ``K (3, 3)``, ``poses (F, 4, 4)``, F frames, every frame a keyframe.
    """
    if getattr(scene, "poses", None) is None:
        raise ValueError(f"{scene.folder}: the scene has no camera poses (TUM without groundtruth.txt)")
    ids = list(scene.frame_ids if frame_ids is None else frame_ids)
    index = {fid: k for k, fid in enumerate(scene.frame_ids)}
    K = scene_intrinsics(scene).copy()
    frames, poses = [], []
    original = None
    for fid in ids:
        depth = scene.depth(fid)
        original = original or depth.shape
        if depth.shape != original:
            raise ValueError(f"{scene.folder}: frame {fid} has depth {depth.shape[::-1]}, the first frame {original[::-1]} (W, H)")
        h, w = depth.shape
        out_w = w if width is None else int(width)
        out_h = max(1, int(round(h * out_w / w)))
        color = _resize(scene.color(fid), (out_w, out_h), nearest=False)
        depth = _resize(depth, (out_w, out_h), nearest=True)
        if max_depth is not None:
            depth = np.where(depth <= max_depth, depth, 0.0).astype(np.float32)
        frames.append(RGBDFrame(color, depth, np.zeros(depth.shape, np.int32), np.full(depth.shape, -1, np.int64)))
        poses.append(scene.poses[index[fid]])
    if frames:
        sx, sy = frames[0].depth.shape[1] / original[1], frames[0].depth.shape[0] / original[0]
        K[0, 0] *= sx
        K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return RoomViews(None, K, np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4), frames, np.arange(len(frames)))


def resize_views(views: RoomViews, width: int) -> RoomViews:
    """A walkthrough's frames at another width (height keeps the aspect), ``K`` scaled as in :func:`scene_views`.

    Parameters
    ----------
    views : RoomViews
        F frames of one size.
    width : int
        new width in pixels.

    Returns
    -------
    RoomViews
        the same poses; colour bilinear, depth and plane ids nearest neighbour.
    """
    h, w = views.frames[0].depth.shape
    out_w, out_h = int(width), max(1, int(round(h * int(width) / w)))
    frames = [
        RGBDFrame(
            _resize(f.color, (out_w, out_h), nearest=False), _resize(f.depth, (out_w, out_h), nearest=True),
            _resize(f.plane_ids, (out_w, out_h), nearest=True), np.full((out_h, out_w), -1, np.int64),
        )
        for f in views.frames
    ]
    K = np.array(views.K, dtype=np.float64)
    sx, sy = out_w / w, out_h / h
    K[0, 0] *= sx
    K[1, 1] *= sy
    K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return RoomViews(views.scene, K, views.poses, frames, views.keyframes)
