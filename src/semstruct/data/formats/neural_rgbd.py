"""The scene layout of Neural RGB-D Surface Reconstruction (Azinović et al. 2022), also read
by Co-SLAM for its "Synthetic" scenes.

A scene folder holds, for every frame index ``i`` (an integer without zero padding)::

    images/img<i>.png            8-bit RGB PNG
    depth_filtered/depth<i>.png  16-bit single-channel PNG, depth in millimetres, 0 = none
                                 (the loader's default; ``depth/`` holds raw or ground-truth
                                 depth, ``depth_with_noise/`` noisy synthetic depth)
    focal.txt                    one number: the focal length in pixels (fx = fy)
    poses.txt                    4N x 4 numbers: frame i's 4x4 camera-to-world matrix on
                                 lines 4i..4i+3 (ground truth)
    trainval_poses.txt           the same, the poses the method optimises from

Poses are camera-to-world in the OpenGL camera frame (x right, y up, z backward), "like
the NeRF paper"; frames whose pose is not valid are stored as ``nan``. This module
converts them to this package's convention, camera-to-world in the OpenCV camera frame
(x right, y down, z forward)::

    T_cv = T_gl @ diag(1, -1, -1, 1)        (and back the same way)

i.e. the camera's y and z axes (columns 1 and 2 of the rotation) are negated and the
camera centre is kept. The principal point is the image centre: the reference casts the
ray of pixel ``(u, v)`` through ``(u + 0.5 - W/2, v + 0.5 - H/2)``, which with pixel
centres at integer coordinates (OpenCV) is ``cx = (W - 1)/2``, ``cy = (H - 1)/2``.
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

NEURAL_RGBD_DEPTH_SCALE = 1000.0
"""Depth PNG units per metre (millimetres, ``depth_shift`` of the reference loader)."""

OPENGL_TO_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])
"""Right factor that turns an OpenGL camera-to-world matrix into an OpenCV one (its own inverse)."""

DEPTH_FOLDERS = ("depth_filtered", "depth", "depth_with_noise")
"""Depth folders of the layout; the reference loader reads ``depth_filtered``."""

POSE_FILES = ("poses.txt", "trainval_poses.txt")

_COLOR_NAME = re.compile(r"img([0-9]+)\.png")
_DEPTH_NAME = re.compile(r"depth([0-9]+)\.png")


class NeuralRGBDFormatError(ValueError):
    """A file of a Neural RGB-D scene folder that breaks its layout; the message names it."""


def opengl_to_opencv(poses: np.ndarray) -> np.ndarray:
    """Camera-to-world poses (..., 4, 4) from the OpenGL to the OpenCV camera frame, or back.

    Negates the camera's y and z axes (columns 1 and 2), i.e. right-multiplies by
    :data:`OPENGL_TO_OPENCV`; the map is exact and its own inverse.
    """
    flipped = np.array(poses, dtype=np.float64)
    flipped[..., :, 1:3] *= -1.0
    return flipped


def neural_rgbd_intrinsics(focal: float, width: int, height: int) -> np.ndarray:
    """Pinhole K (3, 3) of a Neural RGB-D scene: ``fx = fy = focal``, principal point at the image centre.

    The centre is ``((W - 1)/2, (H - 1)/2)`` with pixel centres at integer coordinates.
    """
    if not np.isfinite(focal) or focal <= 0:
        raise ValueError(f"focal must be positive, got {focal}")
    if width <= 0 or height <= 0:
        raise ValueError(f"width and height must be positive, got {width}x{height}")
    return np.array([[focal, 0.0, (width - 1) / 2.0], [0.0, focal, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class NeuralRGBDScene(RGBDFrames):
    """A Neural RGB-D scene folder with frames loaded lazily by frame id.

    Attributes
    ----------
    folder : Path
        the scene folder.
    frame_ids : list[int]
        sorted ids of the frames with a valid pose, length N.
    poses : np.ndarray
        (N, 4, 4) float64 camera-to-world matrices, OpenCV camera frame (converted
        from the stored OpenGL ones), in ``frame_ids`` order.
    K : np.ndarray
        (3, 3) float64 pinhole intrinsics at the depth resolution.
    image_size : tuple[int, int]
        (width, height) of the depth frames (the reference loader resizes
        colour to this size).
    depth_scale : float
        depth PNG units per metre (1000).
    pose_file : str
        the pose file read (``poses.txt`` or ``trainval_poses.txt``).
    depth_folder : str
        the depth folder read.
    skipped : list[int]
        sorted ids of the frames dropped because their pose is not finite.
    """

    folder: Path
    frame_ids: list[int]
    poses: np.ndarray
    K: np.ndarray
    image_size: tuple[int, int]
    depth_scale: float
    pose_file: str
    depth_folder: str
    skipped: list[int]
    _color_files: dict[int, Path] = field(repr=False)
    _depth_files: dict[int, Path] = field(repr=False)

    format_error: ClassVar[type[ValueError]] = NeuralRGBDFormatError

    @property
    def depth_units_per_metre(self) -> float:
        return self.depth_scale


def _read_text(path: Path, expected: str) -> str:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing file")
    try:
        return path.read_text()
    except UnicodeDecodeError:
        raise NeuralRGBDFormatError(f"{path}: expected {expected}, found binary data") from None


def _read_poses(path: Path) -> np.ndarray:
    """(L, 4, 4) matrices from a ``4L x 4`` pose file (``nan`` allowed), as stored (OpenGL)."""
    rows = []
    for number, line in enumerate(_read_text(path, "4N lines of 4 numbers").splitlines(), start=1):
        tokens = line.split()
        if not tokens:
            continue
        if len(tokens) != 4:
            raise NeuralRGBDFormatError(f"{path}: line {number}: expected 4 numbers, found {len(tokens)}")
        try:
            rows.append([float(token) for token in tokens])
        except ValueError as exc:
            raise NeuralRGBDFormatError(f"{path}: line {number}: expected 4 numbers ({exc})") from None
    if len(rows) % 4:
        raise NeuralRGBDFormatError(
            f"{path}: expected 4 rows per camera (4N x 4), found {len(rows)} rows; the file looks truncated"
        )
    return np.array(rows, dtype=np.float64).reshape(-1, 4, 4)


def _read_focal(path: Path) -> float:
    tokens = _read_text(path, "one number").split()
    try:
        focal = float(tokens[0]) if len(tokens) == 1 else None
    except ValueError:
        focal = None
    if focal is None or not np.isfinite(focal) or focal <= 0:
        raise NeuralRGBDFormatError(f"{path}: expected one positive number (the focal length in pixels)")
    return focal


def read_neural_rgbd_scene(
    folder: str | Path,
    *,
    pose_file: str = "poses.txt",
    depth_folder: str = "depth_filtered",
) -> NeuralRGBDScene:
    """Read a scene folder in the Neural RGB-D layout.

    Poses, focal length and the first depth frame's header (for the image size) are read
    at once; colour and depth frames are loaded on demand by :meth:`NeuralRGBDScene.color`
    and :meth:`NeuralRGBDScene.depth`. Camera ``i`` of the pose file is frame ``i``, so the
    frames must be numbered ``0..L-1`` for the ``L`` cameras. Poses are converted from
    OpenGL to OpenCV camera-to-world (:func:`opengl_to_opencv`); cameras with a non-finite
    entry (``nan`` marks invalid poses) are left out of ``frame_ids`` and ``poses`` and
    listed in ``skipped``, as the reference loader skips them.

    Parameters
    ----------
    folder : str or Path
        the scene folder with ``images/``, the depth folder, ``focal.txt`` and
        the pose file.
    pose_file : str, optional
        ``"poses.txt"`` (ground truth, Co-SLAM's choice) or
        ``"trainval_poses.txt"`` (what Neural RGB-D optimises from).
    depth_folder : str, optional
        one of :data:`DEPTH_FOLDERS`.

    Returns
    -------
    NeuralRGBDScene
        NeuralRGBDScene of the N valid frames.

    Raises
    ------
    FileNotFoundError
        naming the path, if the folder, a subfolder, ``focal.txt`` or
        the pose file is missing.
    NeuralRGBDFormatError
        naming the file, if the pose file is not 4N lines of 4
        numbers, ``focal.txt`` is not one positive number, the colour, depth and pose
        frames differ (with the ids missing where, or the counts), or there are no
        frames.
    ValueError
        on an unknown ``pose_file`` or ``depth_folder``.
    """
    if pose_file not in POSE_FILES:
        raise ValueError(f"pose_file must be one of {POSE_FILES}, got {pose_file!r}")
    if depth_folder not in DEPTH_FOLDERS:
        raise ValueError(f"depth_folder must be one of {DEPTH_FOLDERS}, got {depth_folder!r}")
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: Neural RGB-D scene folder not found")
    color_files = frame_files(folder / "images", _COLOR_NAME, NeuralRGBDFormatError, "Neural RGB-D")
    depth_files = frame_files(folder / depth_folder, _DEPTH_NAME, NeuralRGBDFormatError, "Neural RGB-D")
    focal = _read_focal(folder / "focal.txt")
    pose_path = folder / pose_file
    stored = _read_poses(pose_path)

    all_ids = set(color_files) | set(depth_files)
    if not all_ids:
        raise NeuralRGBDFormatError(f"{folder}: no frames in images/ or {depth_folder}/")
    gaps = [
        f"{name}/ lacks frame(s) {list_ids(all_ids - set(files))}"
        for name, files in (("images", color_files), (depth_folder, depth_files))
        if all_ids - set(files)
    ]
    if gaps:
        raise NeuralRGBDFormatError(f"{folder}: mismatched frames: " + "; ".join(gaps))
    if all_ids != set(range(len(stored))):
        extra = all_ids - set(range(len(stored)))
        detail = f"; frame(s) {list_ids(extra)} have no camera" if extra else ""
        raise NeuralRGBDFormatError(
            f"{pose_path}: mismatched frames: {len(stored)} cameras for {len(all_ids)} frames in images/ "
            f"(camera i is frame i, so frames must be numbered 0..{len(stored) - 1}){detail}"
        )

    width, height = image_header_size(depth_files[0], NeuralRGBDFormatError)
    ids = np.arange(len(stored))
    valid, skipped = valid_poses(stored, ids.tolist(), pose_path, NeuralRGBDFormatError)
    return NeuralRGBDScene(
        folder=folder,
        frame_ids=ids[valid].tolist(),
        poses=opengl_to_opencv(stored[valid]),
        K=neural_rgbd_intrinsics(focal, width, height),
        image_size=(width, height),
        depth_scale=NEURAL_RGBD_DEPTH_SCALE,
        pose_file=pose_file,
        depth_folder=depth_folder,
        skipped=skipped,
        _color_files=color_files,
        _depth_files=depth_files,
    )



def write_neural_rgbd_scene(
    folder: str | Path,
    colors: Sequence[np.ndarray],
    depths: Sequence[np.ndarray],
    poses: np.ndarray,
    K: np.ndarray,
    *,
    trainval_poses: np.ndarray | None = None,
    depth_folder: str = "depth_filtered",
) -> Path:
    """Write N frames as a scene folder in the Neural RGB-D layout.

    Colours become ``images/img<i>.png`` (lossless), depths ``<depth_folder>/depth<i>.png``
    (uint16 millimetres, ``round(depth_m * 1000)``), ``K``'s focal length ``focal.txt``,
    and the poses, converted from OpenCV to OpenGL camera-to-world
    (:func:`opengl_to_opencv`), ``poses.txt`` and ``trainval_poses.txt`` as 4N x 4
    numbers with 17 significant digits (so they read back exactly). Non-finite poses are
    written as ``nan`` rows, the layout's mark of an invalid pose. Every input is checked
    before any file is written.

    Parameters
    ----------
    folder : str or Path
        the scene folder; created if needed. Its ``images/`` and depth folder
        must not hold files and the pose files must not exist yet.
    colors : Sequence[np.ndarray]
        N (H, W, 3) uint8 RGB images, all of one size.
    depths : Sequence[np.ndarray]
        N (H, W) depth maps in metres at the colour size, 0 = invalid, each at
        most 65.535 m.
    poses : np.ndarray
        (N, 4, 4) camera-to-world matrices, OpenCV camera frame (ground truth,
        written to ``poses.txt``).
    K : np.ndarray
        (3, 3) intrinsics; the layout stores one focal length, so ``K`` must have
        ``fx == fy``, no skew and the principal point ``((W - 1)/2, (H - 1)/2)``.
    trainval_poses : np.ndarray, optional
        (N, 4, 4) OpenCV camera-to-world poses for
        ``trainval_poses.txt``; defaults to ``poses``.
    depth_folder : str, optional
        one of :data:`DEPTH_FOLDERS`.

    Returns
    -------
    Path
        The scene folder.

    Raises
    ------
    ValueError
        on wrong shapes or dtypes, unequal counts, a ``K`` the layout cannot
        store, or depths that are negative, non-finite or beyond 65.535 m.
    FileExistsError
        if the image folders already hold files or a pose file exists.
    """
    folder = Path(folder)
    if depth_folder not in DEPTH_FOLDERS:
        raise ValueError(f"depth_folder must be one of {DEPTH_FOLDERS}, got {depth_folder!r}")
    n = len(colors)
    poses = np.asarray(poses, dtype=np.float64)
    trainval = poses if trainval_poses is None else np.asarray(trainval_poses, dtype=np.float64)
    if n == 0:
        raise ValueError("need at least one frame")
    if len(depths) != n or poses.shape != (n, 4, 4) or trainval.shape != (n, 4, 4):
        raise ValueError(
            f"need as many depths and (4, 4) poses as colours: {n} colours, {len(depths)} depths, "
            f"poses {poses.shape}, trainval_poses {trainval.shape}"
        )
    for index, color in enumerate(colors):
        color = np.asarray(color)
        if color.dtype != np.uint8 or color.ndim != 3 or color.shape[2] != 3:
            raise ValueError(f"colors[{index}] must be (H, W, 3) uint8, got {color.shape} {color.dtype}")
    height, width = np.asarray(colors[0]).shape[:2]
    for index, color in enumerate(colors):
        if np.asarray(color).shape[:2] != (height, width):
            raise ValueError(f"colors[{index}] is {np.asarray(color).shape[:2]}, colors[0] is {(height, width)}")
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0:
        raise ValueError(f"K must be a finite (3, 3) pinhole matrix with a positive focal length, got {K.tolist()}")
    if not np.allclose(K, neural_rgbd_intrinsics(K[0, 0], width, height), rtol=0, atol=1e-9):
        raise ValueError(
            f"K {K.tolist()} cannot be stored: the layout keeps one focal length, so K needs fx == fy, "
            f"no skew and the principal point ({(width - 1) / 2}, {(height - 1) / 2}) of a {width}x{height} image"
        )
    depth_pngs = [depth_to_png(depth, index, NEURAL_RGBD_DEPTH_SCALE, (height, width)) for index, depth in enumerate(depths)]

    for name in ("images", depth_folder):
        subfolder = folder / name
        if subfolder.is_dir() and any(subfolder.iterdir()):
            raise FileExistsError(f"{subfolder}: already holds files; remove it before writing a new scene")
    for name in POSE_FILES:
        if (folder / name).exists():
            raise FileExistsError(f"{folder / name}: already exists; remove it before writing a new scene")
    for name in ("images", depth_folder):
        (folder / name).mkdir(parents=True, exist_ok=True)

    for index, (color, depth_png) in enumerate(zip(colors, depth_pngs)):
        Image.fromarray(np.asarray(color)).save(folder / "images" / f"img{index}.png")
        Image.fromarray(depth_png).save(folder / depth_folder / f"depth{index}.png")
    (folder / "focal.txt").write_text(f"{K[0, 0]:.17g}\n")
    for name, matrices in (("poses.txt", poses), ("trainval_poses.txt", trainval)):
        stored = opengl_to_opencv(matrices)
        # One invalid entry invalidates the camera; write it as the all-nan block the layout uses.
        stored[~np.isfinite(stored).all(axis=(1, 2))] = np.nan
        np.savetxt(folder / name, stored.reshape(4 * n, 4), fmt="%.17g")
    return folder
