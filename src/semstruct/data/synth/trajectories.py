"""Hand-held camera walkthroughs of synthetic rooms, keyframes and fragments.

Stand-in for ScanNet capture trajectories. Poses are 4×4 camera-to-world matrices in the
OpenCV camera frame (x right, y down, z forward), as ScanNet stores them. Keyframe
selection and fragment grouping follow NeuralRecon (and PlanarRecon, §7.1, which reuses
them): a frame becomes a keyframe when it rotated more than 15° or moved more than 0.1 m
from the last keyframe, and consecutive keyframes form fragments of 9.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from semstruct.data.synth.rooms import inside_outline
from semstruct.types.plane_scene import PlaneScene

_MARGIN = 0.3  # camera keeps this far from walls and furniture boxes, metres
_MIN_LEG = 1.0  # minimum distance between consecutive waypoints, metres
_MAX_YAW_RATE = 30.0  # deg/s: the gaze turns no faster than a careful scanner would
_CANDIDATES = 64  # random floor points drawn per waypoint
_MAX_DEAD_ENDS = 2000


def _wall_distance(points: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """(P,) distance of 2D ``points`` (P, 2) to the closest edge of the closed ``outline`` (V, 2)."""
    a, b = outline[None], np.roll(outline, -1, axis=0)[None]
    ab = b - a
    s = np.clip(np.einsum("pvi,pvi->pv", points[:, None] - a, ab) / np.einsum("pvi,pvi->pv", ab, ab), 0.0, 1.0)
    return np.linalg.norm(points[:, None] - (a + s[..., None] * ab), axis=2).min(axis=1)


def _centroid(outline: np.ndarray) -> np.ndarray:
    """Area centroid (2,) of a simple polygon ``outline`` (V, 2) (shoelace formula)."""
    p, q = outline, np.roll(outline, -1, axis=0)
    cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
    return ((p + q) * cross[:, None]).sum(axis=0) / (3.0 * cross.sum())


def free_space(scene: PlaneScene, points: np.ndarray, margin: float = _MARGIN) -> np.ndarray:
    """(P,) bool: 2D ``points`` (P, 2) lie inside the room, ≥ ``margin`` from every wall and obstacle box."""
    points = np.asarray(points, dtype=np.float64)
    ok = inside_outline(points, scene.footprint) & (_wall_distance(points, scene.footprint) >= margin)
    for x0, y0, x1, y1 in scene.obstacles:
        dx = np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - points[:, 1], points[:, 1] - y1), 0.0)
        ok &= np.hypot(dx, dy) >= margin
    return ok


def look_rotation(forward: np.ndarray) -> np.ndarray:
    """Camera-to-world rotations (N, 3, 3), OpenCV frame, looking along unit ``forward`` (N, 3) with no roll (Z up).

    Columns are the camera's right (x), down (y) and forward (z) axes in world coordinates.
    """
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    return np.stack([right, np.cross(forward, right), forward], axis=2)


def _catmull_rom(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, n: int) -> np.ndarray:
    """``n`` points (n, 2) of the centripetal Catmull–Rom segment from ``p1`` to ``p2`` (end excluded).

    Centripetal parametrisation (α = 0.5) never forms cusps or self-intersections within a
    segment and overshoots little, so a checked segment stays close to its chord.
    """
    t1 = np.linalg.norm(p1 - p0) ** 0.5
    t2 = t1 + np.linalg.norm(p2 - p1) ** 0.5
    t3 = t2 + np.linalg.norm(p3 - p2) ** 0.5
    t = np.linspace(t1, t2, n, endpoint=False)[:, None]
    a1 = (t1 - t) / t1 * p0 + t / t1 * p1
    a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2
    a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3
    b1 = (t2 - t) / t2 * a1 + t / t2 * a2
    b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3
    return (t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2


def _free_path(scene: PlaneScene, rng: np.random.Generator, length: float) -> np.ndarray:
    """A dense (~1 cm spacing) smooth 2D path (M, 2) of at least ``length`` metres in the free space.

    Waypoints are drawn one at a time; a waypoint is kept only if its straight leg and the
    spline segment it completes are free; when none of ``_CANDIDATES`` random points
    qualifies the last waypoint is dropped (backtracking), so long paths cost linear, not
    exponential, time.
    """
    lo, hi = scene.footprint.min(axis=0), scene.footprint.max(axis=0)

    def candidates() -> np.ndarray:
        c = rng.uniform(lo, hi, size=(_CANDIDATES, 2))
        return c[free_space(scene, c)]

    points: list[np.ndarray] = []
    segments: list[np.ndarray] = []  # segments[i] runs from points[i + 1] to points[i + 2]
    total, failures = 0.0, 0
    while total < length + 0.1:
        if failures > _MAX_DEAD_ENDS:
            raise ValueError("could not find a free walkthrough path; the room is too cluttered")
        added = False
        for q in candidates():
            if not points:
                points.append(q)
                added = True
                break
            leg = np.linalg.norm(q - points[-1])
            chord = points[-1] + np.linspace(0, 1, max(2, int(leg / 0.05)))[:, None] * (q - points[-1])
            if leg < _MIN_LEG or not free_space(scene, chord).all():
                continue
            if len(points) >= 3:
                n = max(2, int(np.linalg.norm(points[-1] - points[-2]) / 0.01))
                seg = _catmull_rom(points[-3], points[-2], points[-1], q, n)
                if not free_space(scene, seg).all():
                    continue
                segments.append(seg)
                total += np.linalg.norm(np.diff(seg, axis=0), axis=1).sum()
            points.append(q)
            added = True
            break
        if not added:
            failures += 1
            if points:
                points.pop()
                if len(segments) > max(len(points) - 3, 0):
                    total -= np.linalg.norm(np.diff(segments.pop(), axis=0), axis=1).sum()
    return np.concatenate(segments)


def walkthrough(
    scene: PlaneScene,
    rng: np.random.Generator,
    n_frames: int,
    *,
    height: tuple[float, float] = (1.3, 1.7),
    speed: float = 0.3,
    fps: float = 10.0,
) -> np.ndarray:
    """A smooth hand-held walk through the room: camera-to-world poses (n_frames, 4, 4), OpenCV frame.

    The camera centre follows a centripetal Catmull–Rom spline through random waypoints of
    the free floor area (≥ 0.3 m from walls and from the floor footprints of furniture,
    doors and clutter; consecutive waypoints ≥ 1 m apart, joined by free straight legs and
    free spline segments), at constant ``speed`` (m/s) sampled at ``fps``. Eye height
    drifts smoothly within ``height``. The gaze turns (at most 30°/s) towards a blend of the
    walking direction and the room's centroid (weights 1:2), with a slowly varying yaw
    offset (±35°) and a downward pitch of 10–35°, plus hand-held jitter (~3 mm, ~0.3° at
    frame rate).

    Raises
    ------
    ValueError
        On bad arguments, or when no free path is found (a room too cluttered).
    """
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    if speed <= 0 or fps <= 0:
        raise ValueError(f"speed and fps must be positive, got speed={speed}, fps={fps}")
    if not 0 < height[0] <= height[1]:
        raise ValueError(f"height must be (low, high) with 0 < low <= high, got {height}")
    if len(scene.footprint) < 3:
        raise ValueError("scene has no room footprint (walkthrough needs a random_room scene)")
    step = speed / fps
    xy = _free_path(scene, rng, step * max(n_frames - 1, 1))
    # np.interp over arc length: constant walking speed along the dense path.
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    s = step * np.arange(n_frames)
    xy = np.column_stack([np.interp(s, arc, xy[:, 0]), np.interp(s, arc, xy[:, 1])])

    def smooth(sigma_frames: float, amplitude: float, size: int = 1) -> np.ndarray:
        """Gaussian noise low-passed over ``sigma_frames`` with stationary std ``amplitude``, (n_frames, size)."""
        pad = int(4 * sigma_frames) + 1
        x = gaussian_filter1d(rng.normal(size=(n_frames + 2 * pad, size)), sigma_frames, axis=0)[pad:-pad]
        # The filter's own gain (the L2 norm of its kernel), not the sample std, so short
        # sequences are not stretched to the full amplitude.
        impulse = np.zeros(2 * pad + 1)
        impulse[pad] = 1.0
        return amplitude * x / np.linalg.norm(gaussian_filter1d(impulse, sigma_frames))

    slow = 3.0 * fps  # gaze and height vary over a few seconds
    z = np.clip(np.mean(height) + smooth(slow, (height[1] - height[0]) / 4)[:, 0], *height)
    heading = np.gradient(xy, axis=0) if n_frames > 1 else np.array([[1.0, 0.0]])
    # Look between the walking direction and the room's centroid, so views show the room
    # rather than the nearest wall.
    inward = _centroid(scene.footprint) - xy
    inward /= np.maximum(np.linalg.norm(inward, axis=1, keepdims=True), 1e-9)
    gaze = heading / np.linalg.norm(heading, axis=1, keepdims=True) + 2.0 * inward
    target = np.unwrap(np.arctan2(gaze[:, 1], gaze[:, 0])) + np.clip(smooth(slow, 0.3)[:, 0], -0.6, 0.6)
    # Follow the gaze target with a bounded turn rate (a reversal at a waypoint becomes a
    # slow turn), then round off the kinks the rate limit leaves.
    max_step = np.deg2rad(_MAX_YAW_RATE) / fps
    yaw = np.empty(n_frames)
    yaw[0] = target[0]
    for i in range(1, n_frames):
        yaw[i] = yaw[i - 1] + np.clip(target[i] - yaw[i - 1], -max_step, max_step)
    yaw = gaussian_filter1d(yaw, 0.5 * fps, mode="nearest")
    pitch = -np.clip(0.38 + smooth(slow, 0.1)[:, 0], 0.17, 0.61)
    jitter_rot = smooth(1.5, np.deg2rad(0.3), 3)
    jitter_pos = smooth(1.5, 0.003, 3)

    forward = np.column_stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
    rotation = Rotation.from_rotvec(jitter_rot).as_matrix() @ look_rotation(forward)
    poses = np.tile(np.eye(4), (n_frames, 1, 1))
    poses[:, :3, :3] = rotation
    poses[:, :3, 3] = np.column_stack([xy, z]) + jitter_pos
    poses[:, 2, 3] = np.clip(poses[:, 2, 3], *height)
    return poses


def _check_poses(poses: np.ndarray) -> np.ndarray:
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses must have shape (N, 4, 4), got {poses.shape}")
    return poses


def select_keyframes(poses: np.ndarray, *, rotation_deg: float = 15.0, translation: float = 0.1) -> np.ndarray:
    """Keyframe indices (M,) int64 of camera-to-world ``poses`` (N, 4, 4), NeuralRecon's rule.

    Frame 0 is a keyframe; frame i becomes the next keyframe when the relative rotation
    angle to the last keyframe exceeds ``rotation_deg`` or its camera centre moved more
    than ``translation`` metres.
    """
    poses = _check_poses(poses)
    if not len(poses):
        return np.zeros(0, dtype=np.int64)
    keys = [0]
    cos_max = np.cos(np.deg2rad(rotation_deg))
    for i in range(1, len(poses)):
        last = poses[keys[-1]]
        cos = (np.trace(last[:3, :3].T @ poses[i, :3, :3]) - 1.0) / 2.0
        if cos < cos_max or np.linalg.norm(poses[i, :3, 3] - last[:3, 3]) > translation:
            keys.append(i)
    return np.array(keys, dtype=np.int64)


def fragments(keyframe_indices: np.ndarray, size: int = 9) -> list[np.ndarray]:
    """Consecutive non-overlapping groups (each (size,) int64) of keyframe indices (M,), NeuralRecon's fragments.

    An incomplete tail is dropped.
    """
    if size < 1:
        raise ValueError(f"size must be >= 1, got {size}")
    keys = np.asarray(keyframe_indices, dtype=np.int64)
    return [keys[i : i + size] for i in range(0, len(keys) - size + 1, size)]


def pose_noise(poses: np.ndarray, rng: np.random.Generator, rotation_deg: float, translation: float) -> np.ndarray:
    """Poses (N, 4, 4) with independent per-frame noise, modelling tracking error.

    Each pose's orientation is pre-multiplied (in the world frame) by a rotation whose
    rotation-vector components are ``N(0, rotation_deg²)`` (degrees), and each camera
    centre is moved by ``N(0, translation²)`` metres per axis.
    """
    poses = _check_poses(poses)
    if rotation_deg < 0 or translation < 0:
        raise ValueError(f"noise levels must be >= 0, got rotation_deg={rotation_deg}, translation={translation}")
    out = poses.copy()
    delta = Rotation.from_rotvec(np.deg2rad(rng.normal(0.0, rotation_deg, (len(poses), 3)))).as_matrix()
    out[:, :3, :3] = delta @ poses[:, :3, :3]
    out[:, :3, 3] += rng.normal(0.0, translation, (len(poses), 3))
    return out
