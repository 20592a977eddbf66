"""Procedural raw (unedited) footage with ground-truth cut suitability (Chapter 6).

Chapter 6 learns "cut suitability" from edited videos: good cuts fall "at visually
non-distracting times, in-between actions, or static moments right before or after camera
motion" (§6.1). No raw footage can be downloaded here, so this module films a procedural
scene whose motion state is known per frame and defines suitability from that motion
state alone, independently of any model. ``semstruct.data.synth.editor`` then plays the
editor who cuts at good moments, giving the edited videos of §6.3.1.

A scene is a textured wall and floor (smooth multi-scale noise, panels, tiles, so optical
flow has texture to track) on a canvas larger than the view. The camera is a moving crop
and scale of that canvas (pans and zooms that ease in and out). Actors (a "person" or a
"dog") walk, wave, pick up and put down their object (a "bag" or a "ball") and stop.
Lighting flickers and sensor noise is added. Per-pixel class labels stand in for the
Mask R-CNN labels of §6.4.1.

Suitability rule (exact). Each frame gets a raw value from its motion state:
``static`` 0.9, or 1.0 when within 1 s of a ``camera_motion`` segment (the static moments
right before or after camera motion); ``between_actions`` 0.8; ``action`` 0.1;
``camera_motion`` 0.05. The raw values are smoothed with a Gaussian of standard
deviation 0.25 s (``scipy.ndimage.gaussian_filter1d``, mode "nearest"), so suitability
ramps down entering an action or a pan and is lowest mid-action and mid camera motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d

__all__ = [
    "MOTION_STATES",
    "CLASS_NAMES",
    "RawFootage",
    "generate_footage",
    "suitability_from_motion",
]

MOTION_STATES = ("static", "action", "camera_motion", "between_actions")
"""Names of the ``RawFootage.motion_state`` codes (index = code)."""
STATIC, ACTION, CAMERA, BETWEEN = range(4)

CLASS_NAMES = ("background", "person", "dog", "bag", "ball")
"""Names of the ``RawFootage.class_maps`` labels (index = label)."""
_ACTOR_CLASSES = (1, 2)
_OBJECT_CLASSES = (3, 4)

# Segment durations in seconds, drawn uniformly per segment.
_DURATIONS = {STATIC: (1.0, 3.0), ACTION: (1.5, 4.0), CAMERA: (1.0, 2.5), BETWEEN: (0.4, 1.2)}
# Next-state probabilities. Camera motion is always framed by static moments, as in
# footage where the operator holds, moves, and holds again.
_TRANSITIONS = {
    STATIC: ((ACTION, CAMERA), (0.65, 0.35)),
    ACTION: ((BETWEEN, STATIC), (0.6, 0.4)),
    BETWEEN: ((ACTION,), (1.0,)),
    CAMERA: ((STATIC,), (1.0,)),
}
_SUIT_RAW = {STATIC: 0.9, ACTION: 0.1, CAMERA: 0.05, BETWEEN: 0.8}
_SUIT_NEAR_CAMERA = 1.0
_NEAR_CAMERA_S = 1.0
_SUIT_SIGMA_S = 0.25


@dataclass(frozen=True)
class RawFootage:
    """One unedited take with per-frame ground truth.

    Attributes
    ----------
    frames : np.ndarray
        ``(T, H, W, 3) uint8`` RGB frames.
    fps : float
        frame rate in frames per second.
    class_maps : np.ndarray
        ``(T, H, W) uint8`` per-pixel labels, 0 background, indices into
        ``CLASS_NAMES`` (stand-in for the Mask R-CNN labels of §6.4.1).
    suitability : np.ndarray
        ``(T,) float64`` in [0, 1], ground-truth cut suitability (module
        docstring gives the rule).
    motion_state : np.ndarray
        ``(T,) int8`` codes into ``MOTION_STATES``.
    """

    frames: np.ndarray
    fps: float
    class_maps: np.ndarray
    suitability: np.ndarray
    motion_state: np.ndarray


def suitability_from_motion(motion_state: np.ndarray, fps: float) -> np.ndarray:
    """Ground-truth cut suitability ``(T,)`` in [0, 1] from motion states ``(T,)``.

    Implements the rule of the module docstring: per-state raw values (static moments
    within 1 s of camera motion highest), smoothed by a Gaussian of sigma 0.25 s.
    """
    motion_state = np.asarray(motion_state)
    raw = np.array([_SUIT_RAW[s] for s in range(len(MOTION_STATES))])[motion_state]
    camera = motion_state == CAMERA
    if camera.any():
        idx = np.arange(len(motion_state))
        cam_idx = idx[camera]
        # Distance in frames to the nearest camera-motion frame.
        pos = np.clip(np.searchsorted(cam_idx, idx), 1, len(cam_idx)) - 1
        nxt = np.minimum(pos + 1, len(cam_idx) - 1)
        dist = np.minimum(np.abs(idx - cam_idx[pos]), np.abs(idx - cam_idx[nxt]))
        raw[(motion_state == STATIC) & (dist <= _NEAR_CAMERA_S * fps)] = _SUIT_NEAR_CAMERA
    return np.clip(gaussian_filter1d(raw, _SUIT_SIGMA_S * fps, mode="nearest"), 0.0, 1.0)


def _schedule(rng: np.random.Generator, n_frames: int, fps: float) -> list[tuple[int, int, int]]:
    """Segments ``(state, start, end)`` covering ``[0, n_frames)``."""
    segments = []
    state = int(rng.choice((STATIC, ACTION)))
    t = 0
    while t < n_frames:
        lo, hi = _DURATIONS[state]
        end = min(n_frames, t + max(2, round(rng.uniform(lo, hi) * fps)))
        segments.append((state, t, end))
        t = end
        nxt, p = _TRANSITIONS[state]
        state = int(rng.choice(nxt, p=p))
    return segments


def _ease(n: int) -> np.ndarray:
    """``(n,)`` smooth 0→1 ramp (cosine ease in/out), so motions start and stop gently."""
    return 0.5 - 0.5 * np.cos(np.pi * np.linspace(0.0, 1.0, n))


def _smooth_noise(rng: np.random.Generator, h: int, w: int, scales: tuple[float, ...]) -> np.ndarray:
    """``(h, w) float32`` multi-scale blurred noise with unit-ish amplitude."""
    out = np.zeros((h, w), np.float32)
    for s in scales:
        n = cv2.GaussianBlur(rng.standard_normal((h, w), dtype=np.float32), (0, 0), s)
        out += n / (n.std() + 1e-6) / len(scales)
    return out


def _background(rng: np.random.Generator, hc: int, wc: int, horizon: int) -> np.ndarray:
    """``(hc, wc, 3) float32`` canvas: a panelled wall above ``horizon``, a tiled floor below."""
    y, x = np.mgrid[0:hc, 0:wc].astype(np.float32)
    wall_c, floor_c = rng.uniform(60, 200, 3), rng.uniform(40, 170, 3)
    tex = _smooth_noise(rng, hc, wc, (1.0, 3.0, 8.0))[..., None]
    wall = wall_c + 18.0 * tex
    # Vertical panels and a few framed rectangles ("windows", "pictures") give edges.
    period = rng.uniform(14, 26)
    wall = wall * (0.9 + 0.1 * (np.sin(2 * np.pi * x / period) > 0))[..., None]
    for _ in range(rng.integers(2, 5)):
        x0, y0 = rng.uniform(0, wc - 20), rng.uniform(0, max(1, horizon - 20))
        rw, rh = rng.uniform(10, 30), rng.uniform(8, 20)
        inside = (x >= x0) & (x < x0 + rw) & (y >= y0) & (y < y0 + rh) & (y < horizon)
        wall[inside] = rng.uniform(20, 235, 3) + 12.0 * tex[inside]
    tile = rng.uniform(8, 14)
    checker = ((np.floor(x / tile) + np.floor(y / tile)) % 2)[..., None]
    floor = floor_c * (0.8 + 0.2 * checker) + 15.0 * tex
    return np.where((y < horizon)[..., None], wall, floor).astype(np.float32)


def _actor_tracks(rng, segments, n_frames, fps, actors, camera_bounds):
    """Fill per-frame actor/object/camera parameters from the segment schedule."""
    n = len(actors)
    ax = np.empty((n, n_frames), np.float32)  # feet x
    bob = np.zeros((n, n_frames), np.float32)  # vertical gait bob
    arm = np.zeros((n, n_frames), np.float32)  # arm angle from hanging down
    lift = np.zeros((n, n_frames), np.float32)  # object: 0 on ground, 1 in hand
    ox = np.empty((n, n_frames), np.float32)  # object x while on the ground
    cam = np.empty((n_frames, 3), np.float32)  # view centre x, y and zoom
    x_lo, x_hi = camera_bounds["actor_x"]
    cur_x = np.array([a["x"] for a in actors], np.float32)
    cur_ox = cur_x + np.array([a["side"] * 9.0 for a in actors], np.float32)
    carrying = np.zeros(n, bool)
    cur_cam = np.array(camera_bounds["start"], np.float32)
    for state, s, e in segments:
        m = e - s
        r = _ease(m)
        ax[:, s:e] = cur_x[:, None]
        ox[:, s:e] = cur_ox[:, None]
        lift[:, s:e] = carrying[:, None]
        cam[s:e] = cur_cam
        if state == CAMERA:
            target = camera_bounds["sample"](rng)
            cam[s:e] = cur_cam + (target - cur_cam) * r[:, None]
            cur_cam = target
        elif state == ACTION:
            i = int(rng.integers(n))
            kind = rng.choice(("walk", "wave", "pick") if not carrying[i] else ("walk", "wave", "put"))
            if kind == "walk":
                goal = np.clip(cur_x[i] + rng.choice((-1, 1)) * rng.uniform(12, 35), x_lo, x_hi)
                ax[i, s:e] = cur_x[i] + (goal - cur_x[i]) * r
                steps = max(1.0, m / fps * 2.0)
                bob[i, s:e] = -2.0 * np.abs(np.sin(np.pi * steps * np.linspace(0, 1, m)))
                cur_x[i] = goal
            elif kind == "wave":
                # Raise the arm, wave at ~2 Hz, lower it.
                env = np.minimum(1.0, np.minimum(np.arange(m), m - 1 - np.arange(m)) / (0.25 * fps))
                arm[i, s:e] = env * (2.3 + 0.5 * np.sin(2 * np.pi * 2.0 * np.arange(m) / fps))
            else:
                # First half: walk to the object (pick) or stand still (put); second half:
                # the hand brings the object up to carrying height or down to the floor.
                h = m // 2
                if kind == "pick":
                    goal = cur_ox[i] - actors[i]["side"] * 9.0
                    ax[i, s : s + h] = cur_x[i] + (goal - cur_x[i]) * _ease(h)
                    ax[i, s + h : e] = goal
                    lift[i, s + h : e] = _ease(m - h)
                    cur_x[i] = goal
                else:
                    lift[i, s + h : e] = 1.0 - _ease(m - h)
                    cur_ox[i] = cur_x[i] + actors[i]["side"] * 9.0
                    ox[i, s + h : e] = cur_ox[i]
                arm[i, s:e] = 0.6 * np.sin(np.pi * np.linspace(0, 1, m))
                carrying[i] = kind == "pick"
    return ax, bob, arm, lift, ox, cam


def _segment_dist2(px, py, ax, ay, bx, by):
    """Squared distance of points to segments a→b (broadcast arrays)."""
    dx, dy = bx - ax, by - ay
    h = np.clip(((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy + 1e-6), 0.0, 1.0)
    return (px - ax - h * dx) ** 2 + (py - ay - h * dy) ** 2


def generate_footage(
    rng: np.random.Generator,
    *,
    n_frames: int = 240,
    width: int = 112,
    height: int = 112,
    fps: float = 8.0,
    n_actors: tuple[int, int] = (1, 3),
    actor_scale: float = 1.0,
) -> RawFootage:
    """Film one procedural take (see the module docstring for the scene and the rule).

    Parameters
    ----------
    rng : np.random.Generator
        source of all randomness; the same seed gives the same footage.
    n_frames : int, optional
        T, number of frames.
    width, height : int, optional
        W, H of the frames in pixels.
    fps : float, optional
        frame rate; durations of motions are set in seconds, so they scale with it.
    n_actors : tuple[int, int], optional
        inclusive range of the number of actors.
    actor_scale : float, optional
        multiplies the actors' height (0.28–0.4 of the frame height at 1);
        larger values film closer shots, where actions stay visible at small frame sizes.

    Returns
    -------
    RawFootage
        ``RawFootage`` with frames ``(T, H, W, 3) uint8``, class maps ``(T, H, W) uint8``,
        suitability ``(T,)`` and motion states ``(T,)``.
    """
    fps = float(fps)
    if not actor_scale > 0:
        raise ValueError(f"actor_scale must be positive, got {actor_scale}")
    # The canvas is larger than the view so the camera can pan and zoom out inside it.
    wc, hc = round(width * 1.8), round(height * 1.5)
    # Horizon and floor lines are placed relative to the initial view so actors start in shot.
    view_top, view_bottom = (hc - height) / 2, (hc + height) / 2
    horizon = round(view_top + height * rng.uniform(0.3, 0.5))
    canvas = _background(rng, hc, wc, horizon)

    def sample_camera(g):
        # Pans stay mostly horizontal and small enough that the actors remain in shot.
        z = g.uniform(0.8, 1.15)
        mx, my = (wc - width * z) / 2, (hc - height * z) / 2
        cx, cy = wc / 2 + g.uniform(-mx, mx) * 0.6, hc / 2 + g.uniform(-my, my) * 0.3
        return np.array([cx, cy, z], np.float32)

    n_act = int(rng.integers(n_actors[0], n_actors[1] + 1))
    # Each actor stands on its own floor line, so actors overlap in depth order only.
    ground = np.linspace(horizon + 0.35 * (view_bottom - horizon), view_bottom - 0.18 * height, max(n_act, 1))
    ground = ground[rng.permutation(len(ground))]
    actors = []
    for k in range(n_act):
        size = rng.uniform(0.28, 0.4) * height * actor_scale
        actors.append(
            dict(
                cls=int(rng.choice(_ACTOR_CLASSES)),
                obj_cls=int(rng.choice(_OBJECT_CLASSES)),
                x=float(rng.uniform(wc / 2 - 0.35 * width, wc / 2 + 0.35 * width)),
                y=float(ground[k]),
                size=float(size),
                side=float(rng.choice((-1.0, 1.0))),
                color=rng.uniform(30, 230, 3).astype(np.float32),
                obj_color=rng.uniform(30, 230, 3).astype(np.float32),
            )
        )
    # Nearer actors (larger y on the floor) are drawn last, i.e. in front.
    actors.sort(key=lambda a: a["y"])
    bounds = dict(
        actor_x=(wc / 2 - 0.4 * width, wc / 2 + 0.4 * width),
        start=(wc / 2, hc / 2, 1.0),
        sample=sample_camera,
    )
    segments = _schedule(rng, n_frames, fps)
    motion_state = np.empty(n_frames, np.int8)
    for state, s, e in segments:
        motion_state[s:e] = state
    ax, bob, arm, lift, ox, cam = _actor_tracks(rng, segments, n_frames, fps, actors, bounds)

    # Background: one affine crop/scale of the canvas per frame (dst pixel -> canvas point).
    frames = np.empty((n_frames, height, width, 3), np.float32)
    for t in range(n_frames):
        cx, cy, z = (float(v) for v in cam[t])
        m = np.array([[z, 0, cx - z * width / 2], [0, z, cy - z * height / 2]], np.float32)
        frames[t] = cv2.warpAffine(
            canvas,
            m,
            (width, height),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REFLECT,
        )
    # World coordinates of every pixel, separable in x and y: (T, 1, W) and (T, H, 1).
    z = cam[:, 2, None, None]
    wx = cam[:, 0, None, None] + z * (np.arange(width, dtype=np.float32)[None, None, :] - width / 2)
    wy = cam[:, 1, None, None] + z * (np.arange(height, dtype=np.float32)[None, :, None] - height / 2)

    class_maps = np.zeros((n_frames, height, width), np.uint8)
    for i, a in enumerate(actors):
        sz = a["size"]
        fx = ax[i][:, None, None]
        fy = (a["y"] + bob[i])[:, None, None]
        if a["cls"] == 1:  # person: upright body, head, one arm from the shoulder
            body = ((wx - fx) / (0.17 * sz)) ** 2 + ((wy - (fy - 0.42 * sz)) / (0.42 * sz)) ** 2 <= 1
            hx, hy, hr = fx, fy - 0.93 * sz, 0.12 * sz
            sx, sy = fx + a["side"] * 0.12 * sz, fy - 0.72 * sz
        else:  # dog: long body, head in front, "arm" is the tail
            body = ((wx - fx) / (0.4 * sz)) ** 2 + ((wy - (fy - 0.3 * sz)) / (0.17 * sz)) ** 2 <= 1
            hx, hy, hr = fx + a["side"] * 0.42 * sz, fy - 0.5 * sz, 0.14 * sz
            sx, sy = fx - a["side"] * 0.38 * sz, fy - 0.35 * sz
        head = (wx - hx) ** 2 + (wy - hy) ** 2 <= hr**2
        theta = arm[i][:, None, None]
        arm_len = 0.38 * sz
        hand_x = sx + a["side"] * arm_len * np.sin(theta)
        hand_y = sy + arm_len * np.cos(theta)
        # At least 0.6 px thick, so a waving arm is still drawn in small frames.
        limb = _segment_dist2(wx, wy, sx, sy, hand_x, hand_y) <= max(0.035 * sz, 0.6) ** 2
        mask = body | head | limb
        # Soft stripes that move with the actor give its interior texture for flow.
        shade = 0.88 + 0.12 * np.sin((wy - fy) * (6.0 / sz) * np.pi)
        frames[mask] = a["color"] * np.broadcast_to(shade, mask.shape)[mask][:, None]
        class_maps[mask] = a["cls"]

        # The object lies on the floor or travels with the hand, by the lift fraction.
        r = 0.09 * sz
        lf = lift[i][:, None, None]
        cx_o = (1 - lf) * ox[i][:, None, None] + lf * hand_x
        cy_o = (1 - lf) * (a["y"] - r) + lf * (hand_y + r)
        if a["obj_cls"] == 3:  # bag: a square
            obj = (np.abs(wx - cx_o) <= r) & (np.abs(wy - cy_o) <= r)
        else:  # ball: a disc
            obj = (wx - cx_o) ** 2 + (wy - cy_o) ** 2 <= r * r
        frames[obj] = a["obj_color"]
        class_maps[obj] = a["obj_cls"]

    # Lighting: slow drift plus occasional short flickers; then sensor noise.
    gain = 1.0 + 0.03 * gaussian_filter1d(rng.standard_normal(n_frames), fps) * np.sqrt(fps)
    flicker = rng.random(n_frames) < 0.03
    gain = gain + flicker * rng.uniform(-0.08, 0.08, n_frames)
    frames *= gain.astype(np.float32)[:, None, None, None]
    frames += 2.0 * rng.standard_normal(frames.shape, dtype=np.float32)
    frames = np.clip(frames, 0, 255).astype(np.uint8)

    return RawFootage(
        frames=frames,
        fps=fps,
        class_maps=class_maps,
        suitability=suitability_from_motion(motion_state, fps),
        motion_state=motion_state,
    )
