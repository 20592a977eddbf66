"""Replica RGB-D sequences in the layout NICE-SLAM exports (and Co-SLAM, PlanarNeRF read).

A scene folder holds, for every frame index ``i`` (zero-padded to six digits)::

    results/frame<i:06d>.jpg   8-bit RGB JPEG
    results/depth<i:06d>.png   16-bit single-channel PNG, depth = value / 6553.5 metres
                               (so 0-10 m in steps of ~0.15 mm), 0 = no measurement
    traj.txt                   line i: the 16 entries of frame i's 4x4 camera-to-world
                               matrix, row-major, whitespace-separated

The camera-to-world matrices in ``traj.txt`` are in the OpenCV camera frame (x right,
y down, z forward), the convention of this package, so they are returned unchanged.
NICE-SLAM and Co-SLAM negate the y and z columns after reading them
(``c2w[:3, 1] *= -1; c2w[:3, 2] *= -1``) because they cast rays in the OpenGL camera
frame (``dirs = ((u - cx)/fx, -(v - cy)/fy, -1)``); this module keeps OpenCV.

The folder carries no intrinsics: NICE-SLAM's ``configs/Replica/replica.yaml`` gives
a 1200x680 pinhole camera with ``fx = fy = 600``, ``cx = 599.5``, ``cy = 339.5`` (pixel
centres at integer coordinates) for every Replica scene. They are the defaults of
:func:`read_replica_scene` and can be overridden.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
from PIL import Image

from semstruct.data.formats.rgbd_frames import RGBDFrames, depth_to_png, frame_files, image_header_size, list_ids, valid_poses

REPLICA_DEPTH_SCALE = 6553.5
"""Depth PNG units per metre in NICE-SLAM's Replica export (``png_depth_scale``)."""

REPLICA_IMAGE_SIZE = (1200, 680)
"""(width, height) of NICE-SLAM's Replica frames."""

REPLICA_K = np.array([[600.0, 0.0, 599.5], [0.0, 600.0, 339.5], [0.0, 0.0, 1.0]])
"""Pinhole intrinsics (3, 3) of NICE-SLAM's Replica frames, pixels, OpenCV pixel centres."""

_COLOR_NAME = re.compile(r"frame([0-9]+)\.jpg")
_DEPTH_NAME = re.compile(r"depth([0-9]+)\.png")


class ReplicaFormatError(ValueError):
    """A file of a Replica scene folder that breaks NICE-SLAM's layout; the message names it."""


@dataclass(frozen=True)
class ReplicaScene(RGBDFrames):
    """A Replica scene folder (NICE-SLAM layout) with frames loaded lazily by frame id.

    Attributes
    ----------
    folder : Path
        the scene folder.
    frame_ids : list[int]
        sorted ids of the frames with a finite pose, length N.
    poses : np.ndarray
        (N, 4, 4) float64 camera-to-world matrices, OpenCV camera frame, in
        ``frame_ids`` order.
    K : np.ndarray
        (3, 3) float64 pinhole intrinsics (given to the reader; not stored in the folder).
    image_size : tuple[int, int]
        (width, height) of the frames.
    depth_scale : float
        depth PNG units per metre.
    skipped : list[int]
        sorted ids of the frames dropped because their pose is not finite.
    """

    folder: Path
    frame_ids: list[int]
    poses: np.ndarray
    K: np.ndarray
    image_size: tuple[int, int]
    depth_scale: float
    skipped: list[int]
    _color_files: dict[int, Path] = field(repr=False)
    _depth_files: dict[int, Path] = field(repr=False)

    format_error: ClassVar[type[ValueError]] = ReplicaFormatError

    @property
    def depth_units_per_metre(self) -> float:
        return self.depth_scale


def _read_trajectory(path: Path) -> np.ndarray:
    """(L, 4, 4) matrices from a NICE-SLAM ``traj.txt``: one row-major 4x4 per non-empty line."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ReplicaFormatError(f"{path}: expected lines of 16 numbers, found binary data") from None
    poses = []
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens:
            continue
        if len(tokens) != 16:
            raise ReplicaFormatError(
                f"{path}: line {number}: expected 16 numbers (a flattened 4x4 matrix), found {len(tokens)}"
            )
        try:
            poses.append([float(token) for token in tokens])
        except ValueError as exc:
            raise ReplicaFormatError(f"{path}: line {number}: expected 16 numbers ({exc})") from None
    return np.array(poses, dtype=np.float64).reshape(-1, 4, 4)


def _check_intrinsics(K: np.ndarray, image_size: tuple[int, int]) -> tuple[np.ndarray, tuple[int, int]]:
    K = np.array(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"K must be a finite (3, 3) pinhole matrix with positive focal lengths, got {K.tolist()}")
    width, height = (int(v) for v in image_size)
    if width <= 0 or height <= 0:
        raise ValueError(f"image_size must be a positive (width, height), got {image_size}")
    return K, (width, height)


def read_replica_scene(
    folder: str | Path,
    K: np.ndarray = REPLICA_K,
    image_size: tuple[int, int] = REPLICA_IMAGE_SIZE,
    *,
    depth_scale: float = REPLICA_DEPTH_SCALE,
) -> ReplicaScene:
    """Read a Replica scene folder in NICE-SLAM's layout.

    Poses are read at once; colour and depth frames are loaded on demand by
    :meth:`ReplicaScene.color` and :meth:`ReplicaScene.depth`. Line ``i`` of
    ``traj.txt`` is the pose of frame ``i``, so the frames must be numbered
    ``0..L-1`` for the ``L`` lines. Poses are already OpenCV camera-to-world and are
    returned as stored; frames whose pose holds a non-finite value are left out of
    ``frame_ids`` and ``poses`` and listed in ``skipped``. Only the first depth PNG's
    header is read, to check the image size against ``image_size``.

    Parameters
    ----------
    folder : str or Path
        the scene folder with ``results/`` and ``traj.txt``.
    K : np.ndarray, optional
        (3, 3) intrinsics; defaults to NICE-SLAM's Replica camera.
    image_size : tuple[int, int], optional
        (width, height) the frames must have.
    depth_scale : float, optional
        depth PNG units per metre (NICE-SLAM's ``png_depth_scale``).

    Returns
    -------
    ReplicaScene
        ReplicaScene of the N valid frames.

    Raises
    ------
    FileNotFoundError
        naming the path, if the folder, ``results/`` or ``traj.txt``
        is missing.
    ReplicaFormatError
        naming the file, if a ``traj.txt`` line is not 16 numbers,
        the colour, depth and pose frames differ (with the ids missing where, or the
        counts), the scene has no frames, or the first depth frame is not
        ``image_size``.
    ValueError
        on bad ``K``, ``image_size`` or ``depth_scale``.
    """
    K, image_size = _check_intrinsics(K, image_size)
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise ValueError(f"depth_scale must be positive, got {depth_scale}")
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: Replica scene folder not found")
    results = folder / "results"
    if not results.is_dir():
        raise FileNotFoundError(f"{results}: missing subfolder of the Replica scene")
    traj_path = folder / "traj.txt"
    trajectory = _read_trajectory(traj_path)
    color_files = frame_files(results, _COLOR_NAME, ReplicaFormatError, "Replica")
    depth_files = frame_files(results, _DEPTH_NAME, ReplicaFormatError, "Replica")

    all_ids = set(color_files) | set(depth_files)
    if not all_ids:
        raise ReplicaFormatError(f"{results}: no frame*.jpg or depth*.png frames")
    gaps = [
        f"results/{kind} lacks frame(s) {list_ids(all_ids - set(files))}"
        for kind, files in (("frame*.jpg", color_files), ("depth*.png", depth_files))
        if all_ids - set(files)
    ]
    if gaps:
        raise ReplicaFormatError(f"{folder}: mismatched frames: " + "; ".join(gaps))
    if all_ids != set(range(len(trajectory))):
        extra = all_ids - set(range(len(trajectory)))
        detail = f"; frame(s) {list_ids(extra)} have no line" if extra else ""
        raise ReplicaFormatError(
            f"{traj_path}: mismatched frames: {len(trajectory)} poses for {len(all_ids)} frames in results/ "
            f"(line i is the pose of frame i, so frames must be numbered 0..{len(trajectory) - 1}){detail}"
        )

    first = depth_files[min(all_ids)]
    found = image_header_size(first, ReplicaFormatError)
    if found != image_size:
        raise ReplicaFormatError(
            f"{first}: frame is {found[0]}x{found[1]}, "
            f"but image_size is {image_size[0]}x{image_size[1]}; pass the scene's image_size and K"
        )

    ids = np.arange(len(trajectory))
    valid, skipped = valid_poses(trajectory, ids.tolist(), traj_path, ReplicaFormatError)
    return ReplicaScene(
        folder=folder,
        frame_ids=ids[valid].tolist(),
        poses=trajectory[valid],
        K=K,
        image_size=image_size,
        depth_scale=float(depth_scale),
        skipped=skipped,
        _color_files=color_files,
        _depth_files=depth_files,
    )



def write_replica_scene(
    folder: str | Path,
    colors: Sequence[np.ndarray],
    depths: Sequence[np.ndarray],
    poses: np.ndarray,
    K: np.ndarray = REPLICA_K,
    *,
    depth_scale: float = REPLICA_DEPTH_SCALE,
    jpeg_quality: int = 95,
) -> Path:
    """Write N frames as a Replica scene folder in NICE-SLAM's layout.

    Colours become ``results/frame%06d.jpg`` (JPEG without chroma subsampling), depths
    ``results/depth%06d.png`` (uint16, ``round(depth_m * depth_scale)``), poses one line
    each of ``traj.txt`` (the 16 entries row-major, 17 significant digits, so they read
    back exactly). Poses are OpenCV camera-to-world, which is what ``traj.txt`` stores,
    so no axis flip is applied. ``K`` is not written, because the format keeps the
    intrinsics in NICE-SLAM's config rather than in the folder; it is only checked, and
    must be passed again to :func:`read_replica_scene` if it is not the default. Every
    input is checked before any file is written.

    Parameters
    ----------
    folder : str or Path
        the scene folder; created if needed. Its ``results/`` must not hold
        files and ``traj.txt`` must not exist, so frames of two scenes never mix.
    colors : Sequence[np.ndarray]
        N (H, W, 3) uint8 RGB images, all of one size.
    depths : Sequence[np.ndarray]
        N (H, W) depth maps in metres, 0 = invalid, each at most
        ``65535 / depth_scale`` (10 m at the default scale).
    poses : np.ndarray
        (N, 4, 4) camera-to-world matrices, OpenCV camera frame.
    K : np.ndarray, optional
        (3, 3) intrinsics of the frames (checked, not stored).
    depth_scale : float, optional
        depth PNG units per metre.
    jpeg_quality : int, optional
        Pillow JPEG quality (1-100).

    Returns
    -------
    Path
        The scene folder.

    Raises
    ------
    ValueError
        on wrong shapes, sizes or dtypes, unequal counts, or depths that
        are negative, non-finite or beyond the 16-bit range.
    FileExistsError
        if ``results/`` already holds files or ``traj.txt`` exists.
    """
    folder = Path(folder)
    n = len(colors)
    poses = np.asarray(poses, dtype=np.float64)
    if n == 0:
        raise ValueError("need at least one frame")
    if len(depths) != n or poses.shape != (n, 4, 4):
        raise ValueError(
            f"need as many depths and (4, 4) poses as colours: {n} colours, {len(depths)} depths, poses {poses.shape}"
        )
    if not np.isfinite(depth_scale) or depth_scale <= 0:
        raise ValueError(f"depth_scale must be positive, got {depth_scale}")
    for index, color in enumerate(colors):
        color = np.asarray(color)
        if color.dtype != np.uint8 or color.ndim != 3 or color.shape[2] != 3:
            raise ValueError(f"colors[{index}] must be (H, W, 3) uint8, got {color.shape} {color.dtype}")
    size = (np.asarray(colors[0]).shape[1], np.asarray(colors[0]).shape[0])
    for index, color in enumerate(colors):
        if np.asarray(color).shape[:2] != (size[1], size[0]):
            raise ValueError(f"colors[{index}] is {np.asarray(color).shape[:2]}, colors[0] is {(size[1], size[0])}")
    _check_intrinsics(K, size)
    depth_pngs = [depth_to_png(depth, index, depth_scale, (size[1], size[0])) for index, depth in enumerate(depths)]

    results = folder / "results"
    if results.is_dir() and any(results.iterdir()):
        raise FileExistsError(f"{results}: already holds files; remove it before writing a new scene")
    if (folder / "traj.txt").exists():
        raise FileExistsError(f"{folder / 'traj.txt'}: already exists; remove it before writing a new scene")
    results.mkdir(parents=True, exist_ok=True)

    for index, (color, depth_png) in enumerate(zip(colors, depth_pngs)):
        Image.fromarray(np.asarray(color)).save(results / f"frame{index:06d}.jpg", quality=jpeg_quality, subsampling=0)
        Image.fromarray(depth_png).save(results / f"depth{index:06d}.png")
    np.savetxt(folder / "traj.txt", poses.reshape(n, 16), fmt="%.17g")
    return folder
