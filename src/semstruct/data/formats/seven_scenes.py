"""The 7-Scenes / KinectFusion frame layout (Shotton et al. 2013; the TSDF-fusion demos read it).

A scene folder (one ``seq-XX`` folder of 7-Scenes, or any KinectFusion export) holds, for
every frame index ``i`` (zero-padded to six digits)::

    frame-<i:06d>.color.jpg   8-bit RGB (``.png`` also accepted)
    frame-<i:06d>.depth.png   16-bit single-channel PNG, depth in millimetres,
                              0 or 65535 = no reading
    frame-<i:06d>.pose.txt    4x4 camera-to-world matrix (metres), 4 lines of 4 numbers
    camera-intrinsics.txt     optional: the 3x3 pinhole K, 3 lines of 3 numbers

The poses are KinectFusion's camera-to-world matrices in the OpenCV camera frame (x right,
y down, z forward), this package's convention, so they are returned as stored. 7-Scenes
itself ships no intrinsics file; its documented camera is ``fx = fy = 585``,
``cx = 320``, ``cy = 240`` at 640x480 (:data:`SEVEN_SCENES_K`), used when neither a ``K``
is given nor ``camera-intrinsics.txt`` exists. Depth is not registered to colour in
7-Scenes; the reader returns both at their stored size, and the pipeline uses the depth
camera's K for both, as the reference TSDF-fusion demo does.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from semstruct.data.formats.rgbd_frames import RGBDFrames, frame_files, image_header_size, list_ids, valid_poses

__all__ = ["SEVEN_SCENES_K", "SEVEN_SCENES_DEPTH_SCALE", "SevenScenesFormatError", "SevenScenesScene", "read_seven_scenes"]

SEVEN_SCENES_DEPTH_SCALE = 1000.0
"""Depth PNG units per metre (millimetres)."""

SEVEN_SCENES_INVALID = 65535
"""Stored depth value of a pixel without a reading (besides 0)."""

SEVEN_SCENES_K = np.array([[585.0, 0.0, 320.0], [0.0, 585.0, 240.0], [0.0, 0.0, 1.0]])
"""Pinhole K (3, 3) of the 7-Scenes Kinect at 640x480, as the dataset page documents it."""

INTRINSICS_FILE = "camera-intrinsics.txt"

_COLOR_NAME = re.compile(r"frame-([0-9]+)\.color\.(?:jpg|png)", re.IGNORECASE)
_DEPTH_NAME = re.compile(r"frame-([0-9]+)\.depth\.png", re.IGNORECASE)
_POSE_NAME = re.compile(r"frame-([0-9]+)\.pose\.txt", re.IGNORECASE)


class SevenScenesFormatError(ValueError):
    """A file of a 7-Scenes / KinectFusion folder that breaks the layout; the message names it (and the line)."""


@dataclass(frozen=True)
class SevenScenesScene(RGBDFrames):
    """A 7-Scenes / KinectFusion scene folder with frames loaded lazily by frame id.

    Attributes
    ----------
    folder : Path
        the scene folder.
    frame_ids : list[int]
        sorted ids of the frames with a finite pose, length N.
    poses : np.ndarray
        (N, 4, 4) float64 camera-to-world matrices, OpenCV camera frame, in ``frame_ids`` order.
    K : np.ndarray
        (3, 3) float64 pinhole intrinsics of the depth frames.
    image_size : tuple[int, int]
        (width, height) of the depth frames.
    intrinsics_source : str
        where ``K`` came from: ``"argument"``, the intrinsics file, or ``"7-Scenes default"``.
    skipped : list[int]
        sorted ids of the frames dropped because their pose is not finite.
    """

    folder: Path
    frame_ids: list[int]
    poses: np.ndarray
    K: np.ndarray
    image_size: tuple[int, int]
    intrinsics_source: str
    skipped: list[int]
    _color_files: dict[int, Path] = field(repr=False)
    _depth_files: dict[int, Path] = field(repr=False)

    format_error: ClassVar[type[ValueError]] = SevenScenesFormatError
    depth_units_per_metre: ClassVar[float] = SEVEN_SCENES_DEPTH_SCALE

    def depth(self, frame_id: int) -> np.ndarray:
        """Depth of frame ``frame_id`` as an (H, W) float32 array in metres; 0 where the stored value is 0 or 65535.

        Raises
        ------
        KeyError
            if the frame does not exist or was skipped.
        SevenScenesFormatError
            naming the file, if it is unreadable or not a 16-bit single-channel image.
        """
        depth = super().depth(frame_id)
        depth[depth >= np.float32(SEVEN_SCENES_INVALID / SEVEN_SCENES_DEPTH_SCALE)] = 0.0
        return depth


def read_matrix(path: Path, rows: int, error: type[ValueError]) -> np.ndarray:
    """A ``rows x rows`` matrix of whitespace-separated numbers from ``path`` (``inf``/``nan`` allowed).

    Parameters
    ----------
    path : Path
        the text file.
    rows : int
        3 or 4.
    error : type[ValueError]
        raised naming the file and the line of the first bad entry.

    Returns
    -------
    np.ndarray
        (rows, rows) float64.
    """
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise error(f"{path}: expected a {rows}x{rows} matrix of numbers, found binary data") from None
    values = []
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens:
            continue
        if len(tokens) != rows:
            raise error(f"{path}: line {number}: expected {rows} numbers, found {len(tokens)}")
        try:
            values.append([float(token) for token in tokens])
        except ValueError as exc:
            raise error(f"{path}: line {number}: expected {rows} numbers ({exc})") from None
    if len(values) != rows:
        raise error(f"{path}: expected a {rows}x{rows} matrix, found {len(values)} rows")
    return np.array(values, dtype=np.float64)


def _intrinsics(folder: Path, K: np.ndarray | None) -> tuple[np.ndarray, str]:
    if K is not None:
        K = np.array(K, dtype=np.float64)
        source = "argument"
    elif (folder / INTRINSICS_FILE).exists():
        K = read_matrix(folder / INTRINSICS_FILE, 3, SevenScenesFormatError)
        source = INTRINSICS_FILE
    else:
        return SEVEN_SCENES_K.copy(), "7-Scenes default"
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        where = "K" if source == "argument" else str(folder / INTRINSICS_FILE)
        raise SevenScenesFormatError(f"{where}: intrinsics must be a finite 3x3 pinhole matrix with positive focal lengths, got {K.tolist()}")
    return K, source


def read_seven_scenes(folder: str | Path, K: np.ndarray | None = None) -> SevenScenesScene:
    """Read a scene folder in the 7-Scenes / KinectFusion layout.

    Poses and intrinsics are read at once (and the first depth frame's header, for the
    image size); colour and depth are loaded on demand by :meth:`SevenScenesScene.color`
    and :meth:`SevenScenesScene.depth`. Frames whose pose holds a non-finite value are
    left out of ``frame_ids`` and ``poses`` and listed in ``skipped``.

    Parameters
    ----------
    folder : str or Path
        the folder with the ``frame-XXXXXX.*`` files.
    K : np.ndarray, optional
        (3, 3) intrinsics; default: ``camera-intrinsics.txt`` when present, else
        :data:`SEVEN_SCENES_K`.

    Returns
    -------
    SevenScenesScene
        the N valid frames.

    Raises
    ------
    FileNotFoundError
        naming the folder, if it is missing.
    SevenScenesFormatError
        naming the file (and line), if a pose or the intrinsics file is not a matrix of
        numbers of the right size, the colour, depth and pose frames differ (with the ids
        missing where), a finite pose is not rigid, or the folder has no frames.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: 7-Scenes scene folder not found")
    files = {name: frame_files(folder, pattern, SevenScenesFormatError, "7-Scenes")
             for name, pattern in (("color", _COLOR_NAME), ("depth", _DEPTH_NAME), ("pose", _POSE_NAME))}
    K, source = _intrinsics(folder, K)
    all_ids = set().union(*(set(f) for f in files.values()))
    if not all_ids:
        raise SevenScenesFormatError(f"{folder}: no frame-XXXXXX.color.jpg / .depth.png / .pose.txt files")
    gaps = [f"{name} files lack frame(s) {list_ids(all_ids - set(f))}" for name, f in files.items() if all_ids - set(f)]
    if gaps:
        raise SevenScenesFormatError(f"{folder}: mismatched frames: " + "; ".join(gaps))
    ids = sorted(all_ids)
    poses = np.array([read_matrix(files["pose"][i], 4, SevenScenesFormatError) for i in ids])
    valid, skipped = valid_poses(poses, ids, folder, SevenScenesFormatError)
    image_size = image_header_size(files["depth"][ids[0]], SevenScenesFormatError)
    return SevenScenesScene(
        folder=folder,
        frame_ids=[i for i, ok in zip(ids, valid) if ok],
        poses=poses[valid],
        K=K,
        image_size=image_size,
        intrinsics_source=source,
        skipped=skipped,
        _color_files=files["color"],
        _depth_files=files["depth"],
    )

