"""Frame files shared by the RGB-D folder layouts (ScanNet, Replica, Neural RGB-D).

Each layout names its frames differently; all of them store 8-bit RGB colour images and
16-bit single-channel depth PNGs, and all report a damaged file by naming it. ``error`` is
the layout's own ``ValueError`` subclass.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import ClassVar

import numpy as np
from PIL import Image

__all__ = [
    "RGBDFrames", "DEPTH_MODES", "open_image", "image_header_size", "read_rgb", "read_depth", "depth_to_png",
    "frame_files", "frame_path", "list_ids", "valid_poses",
]

DEPTH_MODES = ("I;16", "I;16L", "I;16B")
_MAX_LISTED = 10
_RIGID_TOLERANCE = 1e-3


def open_image(path: Path, error: type[ValueError]) -> Image.Image:
    """Open and fully decode an image, so a truncated file fails here and names itself."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing file")
    try:
        image = Image.open(path)
    except (OSError, SyntaxError, ValueError) as exc:
        raise error(f"{path}: unreadable image ({exc})") from exc
    try:
        image.load()
    except (OSError, SyntaxError, ValueError) as exc:
        # Pillow reports damaged files as OSError ("truncated"), SyntaxError ("broken PNG") or ValueError.
        image.close()
        raise error(f"{path}: unreadable image ({exc})") from exc
    return image


def image_header_size(path: Path, error: type[ValueError]) -> tuple[int, int]:
    """(width, height) from an image header, without decoding the pixels."""
    try:
        with Image.open(path) as image:
            return image.size
    except (OSError, SyntaxError, ValueError) as exc:
        raise error(f"{path}: unreadable image ({exc})") from exc


def read_rgb(path: Path, error: type[ValueError]) -> np.ndarray:
    """(H, W, 3) uint8 colour image; ``error`` names the file unless it is 8-bit RGB."""
    with open_image(path, error) as image:
        if image.mode != "RGB":
            raise error(f"{path}: colour image must be 8-bit RGB, found mode {image.mode!r}")
        return np.array(image)


def read_depth(path: Path, error: type[ValueError], units_per_metre: float) -> np.ndarray:
    """(H, W) float32 depth in metres (stored value / ``units_per_metre``, 0 = invalid) from a 16-bit PNG."""
    with open_image(path, error) as image:
        if image.mode not in DEPTH_MODES:
            raise error(f"{path}: depth must be a 16-bit single-channel PNG (mode 'I;16'), found mode {image.mode!r}")
        return (np.array(image).astype(np.float64) / units_per_metre).astype(np.float32)


def depth_to_png(depth: np.ndarray, index: int, units_per_metre: float, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Metres ``(H, W)`` → uint16 depth PNG units; refuses what would not round-trip.

    ``shape`` (H, W), when given, is the size every depth of the scene must have; ``index``
    names the frame in the errors.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2 or (shape is not None and depth.shape != tuple(shape)):
        raise ValueError(f"depths[{index}] must have shape {tuple(shape) if shape else '(H, W)'} (H, W), got {depth.shape}")
    if not np.isfinite(depth).all() or (depth < 0).any():
        raise ValueError(f"depths[{index}] has negative or non-finite values; use 0 for invalid pixels")
    units = np.rint(depth.astype(np.float64) * units_per_metre)
    limit = np.iinfo(np.uint16).max
    if units.size and units.max() > limit:
        raise ValueError(
            f"depths[{index}] reaches {depth.max():.3f} m, beyond the {limit / units_per_metre:.3f} m "
            f"a 16-bit PNG at {units_per_metre:g} units per metre can store"
        )
    return units.astype(np.uint16)


def frame_files(folder: Path, pattern: re.Pattern, error: type[ValueError], layout: str) -> dict[int, Path]:
    """Map frame id → file for the names in ``folder`` that ``pattern`` matches (group 1 is the id).

    Raises ``FileNotFoundError`` naming ``folder`` (a subfolder of a ``layout`` scene) when it
    is missing, and ``error`` when one frame is stored under two names (e.g. ``7.jpg`` and ``007.jpg``).
    """
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: missing subfolder of the {layout} scene")
    files: dict[int, Path] = {}
    for path in folder.iterdir():
        match = pattern.fullmatch(path.name)
        if match is None:
            continue
        frame_id = int(match.group(1))
        if frame_id in files:
            raise error(f"{folder}: frame {frame_id} stored twice ({files[frame_id].name}, {path.name})")
        files[frame_id] = path
    return files


def frame_path(scene_folder: Path, files: dict[int, Path], skipped: list[int], frame_id: int) -> Path:
    """The file of ``frame_id``; ``KeyError`` naming the scene if it was skipped or does not exist."""
    if frame_id in skipped:
        raise KeyError(f"{scene_folder}: frame {frame_id} was skipped because its pose is not finite")
    if frame_id not in files:
        raise KeyError(f"{scene_folder}: no frame {frame_id}")
    return files[frame_id]


def list_ids(ids: set[int]) -> str:
    """The first ten ids, sorted, for an error message."""
    ordered = sorted(ids)
    text = ", ".join(map(str, ordered[:_MAX_LISTED]))
    return text if len(ordered) <= _MAX_LISTED else f"{text}, ... ({len(ordered)} in total)"


def valid_poses(poses: np.ndarray, frame_ids: list[int], source: Path, error: type[ValueError]) -> tuple[np.ndarray, list[int]]:
    """Split camera-to-world poses into the usable ones and those of lost tracking.

    A pose holding a non-finite value marks lost tracking (ScanNet's ``-inf``, Neural
    RGB-D's ``nan``) and its frame is skipped, as the reference loaders do. A finite pose
    must be a rigid transform: a rotation block with orthonormal rows and determinant +1
    and a last row ``0 0 0 1`` (within 1e-3); anything else, an all-zero matrix say, is
    an error, as is a scene where no frame is left.

    Parameters
    ----------
    poses : np.ndarray
        (N, 4, 4) matrices in ``frame_ids`` order.
    frame_ids : list[int]
        the frame id of each pose.
    source : Path
        the file (or folder) the poses came from, for messages.
    error : type[ValueError]
        the layout's format error.

    Returns
    -------
    tuple[np.ndarray, list[int]]
        ``(valid, skipped)``: a boolean mask over the N poses and the skipped frame ids.
    """
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    finite = np.isfinite(poses).all(axis=(1, 2))
    rotations = poses[:, :3, :3]
    gram_error = np.abs(rotations @ rotations.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2), initial=0.0)
    bottom_error = np.abs(poses[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1, initial=0.0)
    with np.errstate(invalid="ignore"):
        rigid = (gram_error <= _RIGID_TOLERANCE) & (bottom_error <= _RIGID_TOLERANCE) & (np.linalg.det(rotations) > 0)
    bad = finite & ~rigid
    if bad.any():
        first = int(np.argmax(bad))
        raise error(
            f"{source}: pose of frame {frame_ids[first]} is not a rigid camera-to-world transform "
            f"(rotation rows off orthonormal by {gram_error[first]:.3g}, last row {(poses[first, 3] + 0.0).tolist()})"
        )
    if not finite.any():
        raise error(f"{source}: no frame has a valid pose (all {len(poses)} are non-finite: lost tracking)")
    return finite, [frame_id for frame_id, ok in zip(frame_ids, finite) if not ok]


class RGBDFrames:
    """Lazy frame access shared by the scene classes of the layouts (a mixin for dataclasses).

    A subclass has the fields ``folder``, ``frame_ids``, ``skipped``, ``_color_files`` and
    ``_depth_files`` (frame id → file), the class attribute ``format_error`` (its
    ``ValueError`` subclass) and ``depth_units_per_metre``.
    """

    format_error: ClassVar[type[ValueError]]

    def __len__(self) -> int:
        return len(self.frame_ids)

    def color(self, frame_id: int) -> np.ndarray:
        """Colour image of frame ``frame_id`` as an (H, W, 3) uint8 RGB array.

        Raises
        ------
        KeyError
            if the frame does not exist or was skipped.
        format_error
            naming the file, if it is unreadable or not 8-bit RGB.
        """
        return read_rgb(frame_path(self.folder, self._color_files, self.skipped, frame_id), self.format_error)

    def depth(self, frame_id: int) -> np.ndarray:
        """Depth map of frame ``frame_id`` as an (H, W) float32 array in metres, 0 = invalid.

        Raises
        ------
        KeyError
            if the frame does not exist or was skipped.
        format_error
            naming the file, if it is unreadable or not a 16-bit single-channel image.
        """
        path = frame_path(self.folder, self._depth_files, self.skipped, frame_id)
        return read_depth(path, self.format_error, self.depth_units_per_metre)
