"""The ScanNet raw export layout, as written by ScanNet's SensReader and read by NeuralRecon
and PlanarRecon.

A scene folder holds, for every frame index ``i`` (an integer without zero padding)::

    color/<i>.jpg      8-bit RGB JPEG
    depth/<i>.png      16-bit single-channel PNG, depth in millimetres ("depth shift 1000"),
                       0 = no measurement
    pose/<i>.txt       4x4 camera-to-world matrix, 4 whitespace-separated lines
    intrinsic/intrinsic_color.txt, intrinsic/intrinsic_depth.txt
                       4x4 matrices with the pinhole K in the top-left 3x3

Frames whose pose is not finite (ScanNet marks lost tracking with ``-inf``) are skipped
on reading, as NeuralRecon's data preparation does. Colour and depth may have different
resolutions (1296x968 and 640x480 in real ScanNet), hence the two intrinsics.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
from PIL import Image

from semstruct.data.formats.rgbd_frames import RGBDFrames, depth_to_png, frame_files, list_ids, valid_poses

DEPTH_SHIFT = 1000.0
"""Depth PNG units per metre in the ScanNet raw export (millimetres)."""

_FRAME_FOLDERS = {"color": ".jpg", "depth": ".png", "pose": ".txt"}


class ScanNetFormatError(ValueError):
    """A file of a ScanNet scene folder that breaks the raw-export format; the message names it."""


@dataclass
class ScanNetScene(RGBDFrames):
    """A ScanNet raw-export scene folder with frames loaded lazily by frame id.

    Attributes
    ----------
    folder : Path
        the scene folder.
    frame_ids : list[int]
        sorted ids of the frames with a finite pose, length N.
    poses : np.ndarray
        (N, 4, 4) float64 camera-to-world matrices, in ``frame_ids`` order.
    intrinsic_color : np.ndarray
        (4, 4) float64, K of the colour camera in the top-left 3x3.
    intrinsic_depth : np.ndarray
        (4, 4) float64, K of the depth camera in the top-left 3x3.
    skipped : list[int]
        sorted ids of the frames dropped because their pose is not finite.
    """

    folder: Path
    frame_ids: list[int]
    poses: np.ndarray
    intrinsic_color: np.ndarray
    intrinsic_depth: np.ndarray
    skipped: list[int]
    _color_files: dict[int, Path] = field(repr=False)
    _depth_files: dict[int, Path] = field(repr=False)

    format_error: ClassVar[type[ValueError]] = ScanNetFormatError
    depth_units_per_metre: ClassVar[float] = DEPTH_SHIFT


def _read_matrix4(path: Path) -> np.ndarray:
    """Read a 4x4 matrix of whitespace-separated numbers (``inf``/``nan`` allowed)."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ScanNetFormatError(f"{path}: expected a 4x4 matrix of numbers, found binary data") from None
    rows = [line.split() for line in text.splitlines() if line.strip()]
    try:
        matrix = [[float(token) for token in row] for row in rows]
    except ValueError as exc:
        raise ScanNetFormatError(f"{path}: expected a 4x4 matrix of numbers ({exc})") from None
    lengths = [len(row) for row in rows]
    if lengths != [4, 4, 4, 4]:
        if len(set(lengths)) == 1:
            found = f"shape {len(rows)}x{lengths[0]}"
        elif rows:
            found = f"{len(rows)} rows of lengths {lengths}"
        else:
            found = "an empty file"
        raise ScanNetFormatError(f"{path}: expected a 4x4 matrix, found {found}")
    return np.array(matrix, dtype=np.float64)


def read_scannet_scene(folder: str | Path) -> ScanNetScene:
    """Read a scene folder in the ScanNet raw export layout (SensReader, NeuralRecon).

    Poses and intrinsics are read at once; colour and depth frames are loaded on demand
    by :meth:`ScanNetScene.color` and :meth:`ScanNetScene.depth`. Frames whose pose holds
    a non-finite value (``-inf`` in ScanNet for lost tracking, or ``nan``) are left out of
    ``frame_ids`` and ``poses`` and listed in ``skipped``, as in NeuralRecon.

    Parameters
    ----------
    folder : str or Path
        the scene folder with ``color/``, ``depth/``, ``pose/`` and ``intrinsic/``.

    Returns
    -------
    ScanNetScene
        ScanNetScene of the N valid frames.

    Raises
    ------
    FileNotFoundError
        naming the path, if the folder, a subfolder or an intrinsic
        file is missing.
    ScanNetFormatError
        naming the file, if a pose or intrinsic is not 4x4 numbers
        (with the shape found), an intrinsic is not finite, the frame ids of
        ``color/``, ``depth/`` and ``pose/`` differ (with the ids missing where), a
        finite pose is not a rigid transform (naming its frame), or the scene has no
        frames or no frame with a finite pose.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: ScanNet scene folder not found")
    files = {
        name: frame_files(folder / name, re.compile(r"([0-9]+)" + re.escape(suffix), re.IGNORECASE), ScanNetFormatError, "ScanNet")
        for name, suffix in _FRAME_FOLDERS.items()
    }
    intrinsics = {}
    for name in ("intrinsic_color", "intrinsic_depth"):
        path = folder / "intrinsic" / f"{name}.txt"
        intrinsics[name] = _read_matrix4(path)
        if not np.isfinite(intrinsics[name]).all():
            raise ScanNetFormatError(f"{path}: intrinsic matrix has non-finite entries")

    all_ids = set().union(*(set(f) for f in files.values()))
    if not all_ids:
        raise ScanNetFormatError(f"{folder}: no frames in color/, depth/ or pose/")
    gaps = [
        f"{name}/ lacks frame(s) {list_ids(all_ids - set(f))}" for name, f in files.items() if all_ids - set(f)
    ]
    if gaps:
        raise ScanNetFormatError(f"{folder}: mismatched frames: " + "; ".join(gaps))

    ids = sorted(all_ids)
    poses = np.array([_read_matrix4(files["pose"][frame_id]) for frame_id in ids], dtype=np.float64)
    valid, skipped = valid_poses(poses, ids, folder / "pose", ScanNetFormatError)
    return ScanNetScene(
        folder=folder,
        frame_ids=[frame_id for frame_id, ok in zip(ids, valid) if ok],
        poses=poses[valid],
        intrinsic_color=intrinsics["intrinsic_color"],
        intrinsic_depth=intrinsics["intrinsic_depth"],
        skipped=skipped,
        _color_files=files["color"],
        _depth_files=files["depth"],
    )


def _as_intrinsic4(matrix: np.ndarray, name: str) -> np.ndarray:
    """A (3, 3) K or (4, 4) intrinsic as the (4, 4) matrix ScanNet stores."""
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape == (3, 3):
        full = np.eye(4)
        full[:3, :3] = matrix
        return full
    if matrix.shape == (4, 4):
        return matrix
    raise ValueError(f"{name} must have shape (3, 3) or (4, 4), got {matrix.shape}")



def write_scannet_scene(
    folder: str | Path,
    colors: Sequence[np.ndarray],
    depths: Sequence[np.ndarray],
    poses: np.ndarray,
    intrinsic_color: np.ndarray,
    intrinsic_depth: np.ndarray | None = None,
    *,
    frame_ids: Sequence[int] | None = None,
    jpeg_quality: int = 95,
) -> Path:
    """Write N frames as a scene folder in the ScanNet raw export layout (SensReader).

    Colours become ``color/<i>.jpg`` (JPEG without chroma subsampling, so plane
    boundaries keep their colours), depths ``depth/<i>.png`` (uint16 millimetres,
    ``round(depth_m * 1000)``), poses ``pose/<i>.txt`` (17 significant digits, so they
    read back exactly; ``-inf`` rows of lost-tracking frames are written as given).
    ``intrinsic/`` receives both intrinsics as 4x4 matrices and identity
    ``extrinsic_color.txt``/``extrinsic_depth.txt`` as SensReader writes them. Every
    input is checked before any file is written.

    Parameters
    ----------
    folder : str or Path
        the scene folder; created if needed. Its ``color/``, ``depth/`` and
        ``pose/`` must not hold files yet, so frames of two scenes never mix.
    colors : Sequence[np.ndarray]
        N (H, W, 3) uint8 RGB images.
    depths : Sequence[np.ndarray]
        N (H', W') depth maps in metres, 0 = invalid, each at most 65.535 m.
    poses : np.ndarray
        (N, 4, 4) camera-to-world matrices.
    intrinsic_color : np.ndarray
        (3, 3) K or (4, 4) intrinsic of the colour camera.
    intrinsic_depth : np.ndarray, optional
        the same for the depth camera; defaults to ``intrinsic_color``.
    frame_ids : Sequence[int], optional
        N distinct non-negative frame indices; defaults to 0..N-1.
    jpeg_quality : int, optional
        Pillow JPEG quality (1-100).

    Returns
    -------
    Path
        The scene folder.

    Raises
    ------
    ValueError
        on wrong shapes or dtypes, unequal counts, bad frame ids, or depths
        that are negative, non-finite or beyond 65.535 m.
    FileExistsError
        if ``color/``, ``depth/`` or ``pose/`` already hold files.
    """
    folder = Path(folder)
    n = len(colors)
    poses = np.asarray(poses, dtype=np.float64)
    if len(depths) != n or poses.shape != (n, 4, 4):
        raise ValueError(
            f"need as many depths and (4, 4) poses as colours: {n} colours, {len(depths)} depths, poses {poses.shape}"
        )
    ids = list(range(n)) if frame_ids is None else [int(i) for i in frame_ids]
    if len(ids) != n or len(set(ids)) != n or any(i < 0 for i in ids):
        raise ValueError(f"frame_ids must be {n} distinct non-negative integers, got {ids}")
    k_color = _as_intrinsic4(intrinsic_color, "intrinsic_color")
    k_depth = k_color if intrinsic_depth is None else _as_intrinsic4(intrinsic_depth, "intrinsic_depth")
    for index, color in enumerate(colors):
        color = np.asarray(color)
        if color.dtype != np.uint8 or color.ndim != 3 or color.shape[2] != 3:
            raise ValueError(f"colors[{index}] must be (H, W, 3) uint8, got {color.shape} {color.dtype}")
    depth_pngs = [depth_to_png(depth, index, DEPTH_SHIFT) for index, depth in enumerate(depths)]

    for name in _FRAME_FOLDERS:
        subfolder = folder / name
        if subfolder.is_dir() and any(subfolder.iterdir()):
            raise FileExistsError(f"{subfolder}: already holds files; remove it before writing a new scene")
    for name in (*_FRAME_FOLDERS, "intrinsic"):
        (folder / name).mkdir(parents=True, exist_ok=True)

    for name, matrix in (
        ("intrinsic_color", k_color),
        ("intrinsic_depth", k_depth),
        ("extrinsic_color", np.eye(4)),
        ("extrinsic_depth", np.eye(4)),
    ):
        np.savetxt(folder / "intrinsic" / f"{name}.txt", matrix, fmt="%.17g")
    for frame_id, color, depth_png, pose in zip(ids, colors, depth_pngs, poses):
        Image.fromarray(np.asarray(color)).save(
            folder / "color" / f"{frame_id}.jpg", quality=jpeg_quality, subsampling=0
        )
        Image.fromarray(depth_png).save(folder / "depth" / f"{frame_id}.png")
        np.savetxt(folder / "pose" / f"{frame_id}.txt", pose, fmt="%.17g")
    return folder
