"""mp4 reading/writing (OpenCV) and shot-cut detection (PySceneDetect).

Chapter 6 builds its training data by running a cut detector over edited videos and
breaking them into clips (§6.3.1, Fig. 6.1). The detector here is the real peer,
PySceneDetect's ``ContentDetector`` (0.7 API), run either on an mp4 file or on an
in-memory frame array, so synthetic and real edited videos go through one code path.

Frames are always RGB ``uint8`` arrays of shape ``(T, H, W, 3)`` on the Python side;
the BGR order OpenCV and PySceneDetect use stays inside this module.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

__all__ = ["write_mp4", "read_video", "detect_cuts"]

# OpenCV reads the FFmpeg log level when its FFmpeg backend first opens a file (reading or
# writing). FFmpeg's own lines ("moov atom not found") would precede the errors here, which
# name the file; a level the user set is kept.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")


def _check_frames(frames: np.ndarray) -> np.ndarray:
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.shape[0] == 0:
        raise ValueError(f"frames must have shape (T, H, W, 3) with T >= 1, got {frames.shape}")
    if frames.dtype != np.uint8:
        raise ValueError(f"frames must be uint8, got {frames.dtype}")
    return frames


def write_mp4(path: str | Path, frames: np.ndarray, fps: float) -> Path:
    """Write RGB frames ``(T, H, W, 3) uint8`` to an mp4 file with the 'mp4v' codec.

    Returns the path. Raises ``OSError`` naming the file if OpenCV cannot open a writer
    (missing folder, unwritable location, codec unavailable).
    """
    frames = _check_frames(frames)
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    path = Path(path)
    _, height, width, _ = frames.shape
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (width, height))
    if not writer.isOpened():
        raise OSError(f"cannot open an mp4v video writer for {path} (does its folder exist?)")
    try:
        for frame in frames:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    return path


def _open_capture(path: Path) -> tuple[cv2.VideoCapture, float]:
    if not path.is_file():
        raise FileNotFoundError(f"video file not found: {path}")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        cap.release()
        raise ValueError(f"cannot open video file (unreadable or not a video): {path}")
    return cap, float(cap.get(cv2.CAP_PROP_FPS))


def _iter_bgr(cap: cv2.VideoCapture) -> Iterator[np.ndarray]:
    while True:
        ok, frame = cap.read()
        if not ok:
            return
        yield frame


def read_video(path: str | Path, *, max_width: int | None = None) -> tuple[np.ndarray, float]:
    """Read a video file into RGB frames ``(T, H, W, 3) uint8`` and its frame rate.

    With ``max_width``, frames wider than it are downscaled (area interpolation) to that
    width, keeping the aspect ratio. Raises ``FileNotFoundError`` for a missing file and
    ``ValueError`` for a file OpenCV cannot decode or that holds no frames, naming it.
    """
    path = Path(path)
    cap, fps = _open_capture(path)
    frames = []
    try:
        for bgr in _iter_bgr(cap):
            if max_width is not None and bgr.shape[1] > max_width:
                height = max(1, round(bgr.shape[0] * max_width / bgr.shape[1]))
                bgr = cv2.resize(bgr, (max_width, height), interpolation=cv2.INTER_AREA)
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    finally:
        cap.release()
    if not frames:
        raise ValueError(f"video file has no decodable frames: {path}")
    if not fps > 0:
        raise ValueError(f"video file reports no valid frame rate ({fps}): {path}")
    return np.stack(frames), fps


def detect_cuts(
    path_or_frames: str | Path | np.ndarray,
    *,
    fps: float | None = None,
    threshold: float = 27.0,
    min_scene_len: int = 4,
) -> np.ndarray:
    """Detect hard cuts with PySceneDetect's ``ContentDetector`` (the cut detector of §6.3.1).

    ``path_or_frames`` is an mp4 path (its own frame rate is used) or RGB frames
    ``(T, H, W, 3) uint8`` with ``fps`` given. ``threshold`` is ContentDetector's score
    threshold; ``min_scene_len`` (frames) is kept small because PySceneDetect's default
    of 15 frames hides the short shots of edited videos.

    Returns ``(K,) int64``: the frame indices at which a new shot starts, ascending,
    excluding 0 (empty when there is no cut).
    """
    # Imported here so that reading/writing video does not pay PySceneDetect's import.
    from scenedetect import ContentDetector, FrameTimecode

    if isinstance(path_or_frames, (str, Path)):
        cap, video_fps = _open_capture(Path(path_or_frames))
        rate = float(fps) if fps is not None else video_fps
        frames_bgr: Iterator[np.ndarray] = _iter_bgr(cap)
    else:
        if fps is None:
            raise ValueError("fps is required when detect_cuts is given a frame array")
        cap = None
        rate = float(fps)
        frames = _check_frames(path_or_frames)
        frames_bgr = (cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in frames)
    if not rate > 0:
        raise ValueError(f"fps must be positive, got {rate}")

    detector = ContentDetector(threshold=threshold, min_scene_len=int(min_scene_len))
    cuts: list[int] = []
    last = None
    try:
        for i, bgr in enumerate(frames_bgr):
            last = FrameTimecode(i, fps=rate)
            cuts.extend(tc.frame_num for tc in detector.process_frame(last, bgr))
    finally:
        if cap is not None:
            cap.release()
    if last is not None:
        cuts.extend(tc.frame_num for tc in detector.post_process(last))
    return np.array(sorted(c for c in set(cuts) if c > 0), dtype=np.int64)
