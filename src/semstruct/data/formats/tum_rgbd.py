"""The TUM RGB-D benchmark layout (Sturm et al. 2012) and its timestamp association.

A sequence folder holds::

    rgb.txt           lines ``timestamp filename`` (``rgb/<t>.png``, 8-bit RGB); ``#`` starts a comment
    depth.txt         lines ``timestamp filename`` (``depth/<t>.png``, 16-bit PNG, depth = value / 5000 m, 0 = none)
    groundtruth.txt   optional: lines ``timestamp tx ty tz qx qy qz qw``, the colour camera's optical
                      centre and orientation (unit quaternion, scalar last) in the world frame

Colour and depth run at 30 Hz without synchronisation, so frames are pairs found by the
benchmark's ``associate.py``: every pair ``(a, b)`` with ``|a − b| < max_difference`` is a
candidate, candidates are taken greedily in order of increasing difference, each timestamp
at most once, and the pairs are sorted by time (:func:`associate`). Ground-truth poses are
matched to the colour timestamps in the same way; a frame without a ground-truth pose within
``max_difference`` is skipped when the file exists. The poses are camera-to-world in the
OpenCV optical frame (x right, y down, z forward), this package's convention.

The folder stores no intrinsics; the benchmark recommends the ROS default camera for the
registered depth images (``fx = fy = 525``, ``cx = 319.5``, ``cy = 239.5``,
:data:`TUM_DEFAULT_K`), the reader's default.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
from scipy.spatial.transform import Rotation

from semstruct.data.formats.rgbd_frames import RGBDFrames, image_header_size

__all__ = [
    "TUM_DEPTH_SCALE", "TUM_DEFAULT_K", "TUM_MAX_DIFFERENCE", "TUMFormatError", "TUMScene", "associate",
    "read_tum_list", "read_tum_trajectory", "read_tum_scene",
]

TUM_DEPTH_SCALE = 5000.0
"""Depth PNG units per metre in the TUM RGB-D benchmark."""

TUM_DEFAULT_K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
"""The ROS default pinhole K (3, 3) the benchmark recommends for its registered depth."""

TUM_MAX_DIFFERENCE = 0.02
"""``associate.py``'s default largest timestamp difference of a pair (seconds)."""


class TUMFormatError(ValueError):
    """A file of a TUM RGB-D sequence that breaks the layout; the message names it and the line."""


@dataclass(frozen=True)
class TUMScene(RGBDFrames):
    """A TUM RGB-D sequence: associated colour/depth pairs, loaded lazily by frame id.

    Attributes
    ----------
    folder : Path
        the sequence folder.
    frame_ids : list[int]
        ids (indices into the time-sorted associated pairs) of the usable frames, length N.
    poses : np.ndarray or None
        (N, 4, 4) float64 camera-to-world ground truth in ``frame_ids`` order, or None
        without ``groundtruth.txt``.
    timestamps : np.ndarray
        (N, 2) float64 colour and depth timestamps of the frames (seconds).
    K : np.ndarray
        (3, 3) float64 pinhole intrinsics.
    image_size : tuple[int, int]
        (width, height) of the depth frames.
    skipped : list[int]
        ids of pairs without a ground-truth pose within the association window.
    """

    folder: Path
    frame_ids: list[int]
    poses: np.ndarray | None
    timestamps: np.ndarray
    K: np.ndarray
    image_size: tuple[int, int]
    skipped: list[int]
    _color_files: dict[int, Path] = field(repr=False)
    _depth_files: dict[int, Path] = field(repr=False)

    format_error: ClassVar[type[ValueError]] = TUMFormatError
    depth_units_per_metre: ClassVar[float] = TUM_DEPTH_SCALE


def associate(first: np.ndarray, second: np.ndarray, max_difference: float = TUM_MAX_DIFFERENCE) -> np.ndarray:
    """Pairs of timestamps as the benchmark's ``associate.py`` finds them (offset 0).

    Every ``(a, b)`` with ``|a − b| < max_difference`` is a candidate; candidates are taken in
    order of increasing ``|a − b|`` (ties by ``a``, then ``b``) while neither timestamp is used.

    Parameters
    ----------
    first, second : np.ndarray
        (N,) and (M,) timestamps in seconds.
    max_difference : float
        strict upper bound on the difference of a pair (seconds), > 0.

    Returns
    -------
    np.ndarray
        (P, 2) int64 indices ``(i, j)`` into ``first`` and ``second``, sorted by ``first[i]``.
    """
    if not (np.isfinite(max_difference) and max_difference > 0):
        raise ValueError(f"max_difference must be a positive number of seconds, got {max_difference}")
    a = np.asarray(first, dtype=np.float64).ravel()
    b = np.asarray(second, dtype=np.float64).ravel()
    order_b = np.argsort(b, kind="stable")
    sorted_b = b[order_b]
    lo = np.searchsorted(sorted_b, a - max_difference, side="left")
    hi = np.searchsorted(sorted_b, a + max_difference, side="right")
    rows = np.repeat(np.arange(len(a)), hi - lo)
    cols = order_b[np.concatenate([np.arange(s, e) for s, e in zip(lo, hi)]).astype(np.int64)] if len(rows) else np.zeros(0, np.int64)
    diff = np.abs(a[rows] - b[cols])
    keep = diff < max_difference
    rows, cols, diff = rows[keep], cols[keep], diff[keep]
    used_a = np.zeros(len(a), bool)
    used_b = np.zeros(len(b), bool)
    pairs = []
    for k in np.lexsort((b[cols], a[rows], diff)):
        i, j = rows[k], cols[k]
        if not used_a[i] and not used_b[j]:
            used_a[i] = used_b[j] = True
            pairs.append((i, j))
    pairs.sort(key=lambda p: (a[p[0]], p[0]))
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def _lines(path: Path) -> list[tuple[int, list[str]]]:
    """``(line number, tokens)`` of the non-comment, non-empty lines of a text file."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise TUMFormatError(f"{path}: expected text lines, found binary data") from None
    return [(n, line.split()) for n, line in enumerate(text.splitlines(), start=1) if line.strip() and not line.lstrip().startswith("#")]


def _timestamp(token: str, path: Path, number: int) -> float:
    try:
        value = float(token)
    except ValueError:
        raise TUMFormatError(f"{path}: line {number}: timestamp {token!r} is not a number") from None
    if not np.isfinite(value):
        raise TUMFormatError(f"{path}: line {number}: timestamp {token!r} is not finite")
    return value


def read_tum_list(path: str | Path) -> tuple[np.ndarray, list[Path]]:
    """Timestamps and files of an ``rgb.txt`` / ``depth.txt`` list.

    Parameters
    ----------
    path : str or Path
        the list file; file names are relative to its folder and must stay inside it.

    Returns
    -------
    tuple[np.ndarray, list[Path]]
        ``(timestamps (L,) float64, files)`` in file order.

    Raises
    ------
    TUMFormatError
        naming the file and line, for a line that is not ``timestamp filename``, a
        timestamp that is not a finite number, a name leaving the folder, or a file
        that does not exist.
    """
    path = Path(path)
    root = path.parent.resolve()
    stamps, files = [], []
    for number, tokens in _lines(path):
        if len(tokens) != 2:
            raise TUMFormatError(f"{path}: line {number}: expected 'timestamp filename', found {len(tokens)} fields")
        stamps.append(_timestamp(tokens[0], path, number))
        name = Path(tokens[1])
        target = (root / name).resolve()
        if name.is_absolute() or not target.is_relative_to(root):
            raise TUMFormatError(f"{path}: line {number}: file {tokens[1]!r} is outside the sequence folder")
        if not target.is_file():
            raise TUMFormatError(f"{path}: line {number}: file {tokens[1]!r} not found")
        files.append(target)
    return np.array(stamps, dtype=np.float64), files


def read_tum_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Timestamps and camera-to-world poses of a TUM trajectory (``groundtruth.txt`` format).

    Parameters
    ----------
    path : str or Path
        lines ``timestamp tx ty tz qx qy qz qw``.

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        ``(timestamps (L,), poses (L, 4, 4))`` float64; the quaternion is normalised.

    Raises
    ------
    TUMFormatError
        naming the file and line, for a line that is not 8 finite numbers or a
        quaternion of (near) zero length.
    """
    path = Path(path)
    stamps, poses = [], []
    for number, tokens in _lines(path):
        if len(tokens) != 8:
            raise TUMFormatError(f"{path}: line {number}: expected 'timestamp tx ty tz qx qy qz qw', found {len(tokens)} fields")
        try:
            values = np.array([float(t) for t in tokens])
        except ValueError as exc:
            raise TUMFormatError(f"{path}: line {number}: expected 8 numbers ({exc})") from None
        if not np.isfinite(values).all():
            raise TUMFormatError(f"{path}: line {number}: values must be finite")
        q = values[4:]
        if np.linalg.norm(q) < 1e-6:
            raise TUMFormatError(f"{path}: line {number}: quaternion (qx qy qz qw) has zero length")
        pose = np.eye(4)
        pose[:3, :3] = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
        pose[:3, 3] = values[1:4]
        stamps.append(values[0])
        poses.append(pose)
    return np.array(stamps, dtype=np.float64), np.array(poses, dtype=np.float64).reshape(-1, 4, 4)


def read_tum_scene(
    folder: str | Path, *, K: np.ndarray | None = None, max_difference: float = TUM_MAX_DIFFERENCE
) -> TUMScene:
    """Read a TUM RGB-D sequence folder: associate colour with depth, and both with the ground truth.

    Parameters
    ----------
    folder : str or Path
        the sequence folder with ``rgb.txt``, ``depth.txt`` and optionally ``groundtruth.txt``.
    K : np.ndarray, optional
        (3, 3) intrinsics; default :data:`TUM_DEFAULT_K`.
    max_difference : float
        association window in seconds (``associate.py``'s ``--max_difference``, 0.02).

    Returns
    -------
    TUMScene
        the associated frames (those with a ground-truth pose when the file exists).

    Raises
    ------
    FileNotFoundError
        naming the path, if the folder, ``rgb.txt`` or ``depth.txt`` is missing.
    TUMFormatError
        naming the file and line of a malformed entry, or the folder when no colour
        frame has a depth frame (or a pose) within ``max_difference``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: TUM RGB-D sequence folder not found")
    K = TUM_DEFAULT_K.copy() if K is None else np.array(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"K must be a finite (3, 3) pinhole matrix with positive focal lengths, got {K.tolist()}")
    rgb_t, rgb_files = read_tum_list(folder / "rgb.txt")
    depth_t, depth_files = read_tum_list(folder / "depth.txt")
    pairs = associate(rgb_t, depth_t, max_difference)
    if len(pairs) == 0:
        raise TUMFormatError(f"{folder}: no colour frame of rgb.txt has a depth frame of depth.txt within {max_difference} s")
    stamps = np.stack([rgb_t[pairs[:, 0]], depth_t[pairs[:, 1]]], axis=1)
    ids = list(range(len(pairs)))
    poses, valid = None, np.ones(len(ids), bool)
    gt_path = folder / "groundtruth.txt"
    if gt_path.exists():
        gt_t, gt_poses = read_tum_trajectory(gt_path)
        matched = associate(stamps[:, 0], gt_t, max_difference)
        if len(matched) == 0:
            raise TUMFormatError(f"{gt_path}: no pose within {max_difference} s of any associated frame")
        valid = np.zeros(len(ids), bool)
        valid[matched[:, 0]] = True
        poses = np.zeros((len(ids), 4, 4))
        poses[matched[:, 0]] = gt_poses[matched[:, 1]]
        poses = poses[valid]
    image_size = image_header_size(depth_files[pairs[0, 1]], TUMFormatError)
    return TUMScene(
        folder=folder,
        frame_ids=[i for i in ids if valid[i]],
        poses=poses,
        timestamps=stamps[valid],
        K=K,
        image_size=image_size,
        skipped=[i for i in ids if not valid[i]],
        _color_files={i: rgb_files[p] for i, p in zip(ids, pairs[:, 0])},
        _depth_files={i: depth_files[p] for i, p in zip(ids, pairs[:, 1])},
    )
