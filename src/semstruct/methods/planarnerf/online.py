"""PlanarNeRF's online learning loop (§3.3.2–3.3.5).

Frames of an RGB-D walkthrough arrive in order. Their poses are the GT ones, or, with
``OnlineSettings.tracking``, each new frame's pose is first tracked against the current map
(:func:`~semstruct.methods.planarnerf.tracking.track_frame`, Co-SLAM; frame 0 keeps its GT
pose, which fixes the world frame). Each new frame runs ``iterations_per_frame`` iterations; one
iteration samples ``M`` rays (pixels), a share from the current frame and the rest from the
keyframe set (every ``k``-th frame, Co-SLAM style), renders them (Eqs. (3.2)–(3.4)),
computes the Co-SLAM losses plus the plane loss of Eq. (3.5) and takes one Adam step.

Plane labels of the sampled rays:

* ``"supervised"`` (PlanarNeRF-S): the synthesizer's plane ids, mapped to classes
  ``0..C−1`` in order of first appearance (:class:`PlaneClassMap`);
* ``"self_supervised"`` (PlanarNeRF-SS): the sampled pixels' depths back-projected to world
  points (with normals from the depth image) go through the lightweight fitter f_Θ
  (Eq. (3.6)) and the global memory bank (Eqs. (3.7)–(3.9)); class = bank label − 1
  (:class:`BankLabeler`).

Timing (Table 3.1, footnotes ∤ and ⋆) is split per iteration into

* ``time_plane_ms`` — label generation (wall time of the labeler, i.e. fitter + bank in
  SS) plus the plane MLP's forward and backward, measured by hooks on ``field.plane_net``
  (forward: pre-/post-forward hooks; backward: from the gradient hook on its output to the
  gradient hook on its first layer's weight, the last gradient its backward computes).
  On CPU at one thread autograd runs the graph sequentially, so these intervals are wall
  time of the plane MLP, up to any other node the engine interleaves in between;
* ``time_geometry_ms`` — the rest of the step: ray sampling, rendering, all losses,
  backward and the Adam step (the plane loss, softmax and composite of Eq. (3.4) and the
  plane MLP's Adam update are here; they are element-wise and small).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np
import pandas as pd
import torch

from semstruct.core.progress import tqdm
from semstruct.core.runtime import current

from semstruct.geometry.camera import backproject, normals_from_depth
from semstruct.methods.planarnerf.field import (
    DEFAULT_LOSS_WEIGHTS,
    PlanarNeRFConfig,
    PlanarNeRFField,
    depth_guided_samples,
    planarnerf_losses,
    render_rays,
)
from semstruct.methods.planarnerf.memory_bank import SIMILARITIES, PlaneMemoryBank
from semstruct.methods.planarnerf.plane_fitting import FitterParams, lightweight_plane_fit
from semstruct.methods.planarnerf.tracking import TrackingSettings, predict_pose, track_frame
from semstruct.types.room_views import RoomViews

__all__ = [
    "LABEL_MODES",
    "OnlineSettings",
    "OnlineResult",
    "PlaneClassMap",
    "BankLabeler",
    "FrameRays",
    "camera_directions",
    "frame_rays",
    "run_online",
]

LABEL_MODES = ("supervised", "self_supervised")


@dataclass(frozen=True, kw_only=True)
class OnlineSettings:
    """Settings of :func:`run_online`; Chapter 3's come from :func:`semstruct.chapters.ch3_planarnerf.online_settings`.

    Only the fields that are no chapter parameter (``current_frame_share``, ``near``, ``far``,
    ``loss_weights``) have defaults.

    Attributes
    ----------
    iterations_per_frame : int
        Adam steps per new frame (Co-SLAM Replica ``mapping.iters`` 10 after ``first_iters``).
    first_frame_iterations : int or None
        Adam steps on the first frame (Co-SLAM ``mapping.first_iters``, 500 for Replica):
        the map the second frame is tracked against; ``None`` = ``iterations_per_frame``.
    rays : int
        ``M``, pixels sampled per iteration (768, §3.4 samples ablation).
    keyframe_every : int
        ``k``: frame ``i`` joins the keyframe set when ``i % k == 0`` (Co-SLAM ``keyframe_every`` 5).
    current_frame_share : float
        Fraction of the ``M`` rays taken from the current frame, in ``(0, 1]``; the rest are
        uniform over the pixels of the keyframe set (all from the current frame while the
        set is empty).
    n_samples : int
        Uniform samples per ray in ``[near, far]``; 11 more are placed around the depth
        (:func:`~semstruct.methods.planarnerf.field.depth_guided_samples`).
    near, far : float
        Sampling range of the z-depth; ``far = None`` takes the diagonal of the bounds.
    lr : float
        Adam learning rate of grid and MLPs (Co-SLAM 0.01 for both), betas (0.9, 0.99), eps 1e-15.
    loss_weights : mapping
        Overrides of :data:`~semstruct.methods.planarnerf.field.DEFAULT_LOSS_WEIGHTS`.
    labels : {"supervised", "self_supervised"}
        PlanarNeRF-S or PlanarNeRF-SS.
    fitter : FitterParams
        Θ of Eq. (3.6) (PlanarNeRF's values: §3.4.4).
    similarity, tau_dist, psi
        Memory bank of §3.3.5 (Eq. (3.8), τ_dist 0.1, ψ of Eq. (3.9); see
        :class:`~semstruct.methods.planarnerf.memory_bank.PlaneMemoryBank` on ψ).
    block_plane_gradients : bool
        Detach the plane branch from the geometry (§3.3.2, §3.4.4).
    tracking : TrackingSettings or None
        Track every frame after the first against the map (``None``: GT poses).
    n_planes : int
        ``C``, classes of the plane MLP; labels beyond ``C`` are ignored (−1).
    field_config : PlanarNeRFConfig
        Field hyper-parameters (its ``block_plane_gradients`` is overridden by the one here).
    seed : int
    """

    iterations_per_frame: int
    first_frame_iterations: int | None
    rays: int
    keyframe_every: int
    current_frame_share: float = 0.25
    n_samples: int
    near: float = 0.05
    far: float | None = None
    lr: float
    loss_weights: Mapping[str, float] = dataclass_field(default_factory=dict)
    labels: str
    fitter: FitterParams
    similarity: str
    tau_dist: float
    psi: float
    block_plane_gradients: bool
    n_planes: int
    field_config: PlanarNeRFConfig
    tracking: TrackingSettings | None
    seed: int

    def __post_init__(self) -> None:
        for name in ("iterations_per_frame", "rays", "keyframe_every", "n_samples", "n_planes"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"OnlineSettings.{name} must be a positive integer, got {value!r}")
        if self.first_frame_iterations is not None and (
            isinstance(self.first_frame_iterations, bool) or int(self.first_frame_iterations) != self.first_frame_iterations or self.first_frame_iterations < 1
        ):
            raise ValueError(f"OnlineSettings.first_frame_iterations must be None or a positive integer, got {self.first_frame_iterations!r}")
        if not 0.0 < self.current_frame_share <= 1.0:
            raise ValueError(f"OnlineSettings.current_frame_share must be in (0, 1], got {self.current_frame_share!r}")
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"OnlineSettings.lr must be positive, got {self.lr!r}")
        if not self.near >= 0:
            raise ValueError(f"OnlineSettings.near must be >= 0, got {self.near!r}")
        if self.far is not None and not self.far > self.near:
            raise ValueError(f"OnlineSettings.far must be None or > near ({self.near!r}), got {self.far!r}")
        unknown = set(self.loss_weights) - set(DEFAULT_LOSS_WEIGHTS)
        if unknown or any(not v >= 0 for v in self.loss_weights.values()):
            raise ValueError(
                f"OnlineSettings.loss_weights must map keys of {sorted(DEFAULT_LOSS_WEIGHTS)} to weights >= 0, "
                f"got {dict(self.loss_weights)!r}"
            )
        if self.labels not in LABEL_MODES:
            raise ValueError(f"OnlineSettings.labels must be one of {LABEL_MODES}, got {self.labels!r}")
        if not isinstance(self.fitter, FitterParams):
            raise ValueError(f"OnlineSettings.fitter must be a FitterParams, got {type(self.fitter).__name__}")
        if not isinstance(self.field_config, PlanarNeRFConfig):
            raise ValueError(f"OnlineSettings.field_config must be a PlanarNeRFConfig, got {type(self.field_config).__name__}")
        if self.similarity not in SIMILARITIES:
            raise ValueError(f"OnlineSettings.similarity must be one of {SIMILARITIES}, got {self.similarity!r}")
        if not (np.isfinite(self.tau_dist) and self.tau_dist > 0):
            raise ValueError(f"OnlineSettings.tau_dist must be positive, got {self.tau_dist!r}")
        if not 0.0 < self.psi <= 1.0:
            raise ValueError(f"OnlineSettings.psi must be in (0, 1], got {self.psi!r}")
        if self.tracking is not None and not isinstance(self.tracking, TrackingSettings):
            raise ValueError(f"OnlineSettings.tracking must be None or a TrackingSettings, got {type(self.tracking).__name__}")


@dataclass
class OnlineResult:
    """Output of :func:`run_online`.

    Attributes
    ----------
    field : PlanarNeRFField
    history : DataFrame
        One row per iteration: ``frame``, ``iteration``, the loss terms and ``total``,
        ``labelled_rays``, ``bank_size`` (planes in the bank, SS; plane ids in the class
        map, S) and the times (ms) ``time_geometry_ms``,
        ``time_plane_ms`` = ``time_labels_ms`` + ``time_plane_mlp_ms``.
    bank : PlaneMemoryBank or None
        The global memory bank (SS only).
    class_map : PlaneClassMap or None
        GT plane id → class (S only).
    n_frames, n_iterations : int
    bounds : (2, 3) ndarray
    poses : (n_frames, 4, 4) ndarray
        Camera-to-world poses the map was built with (tracked, or the GT ones).
    tracking_ms : (n_frames,) ndarray
        Wall time of tracking each frame (0 without tracking and for frame 0).
    """

    field: PlanarNeRFField
    history: pd.DataFrame
    bank: PlaneMemoryBank | None
    class_map: PlaneClassMap | None
    n_frames: int
    n_iterations: int
    bounds: np.ndarray
    poses: np.ndarray
    tracking_ms: np.ndarray


class PlaneClassMap:
    """PlanarNeRF-S labels: GT plane ids → classes ``0..C−1`` in order of first appearance.

    A frame's new ids are ordered by their first pixel in raster order; ids past the
    ``C``-th and id 0 (non-planar) map to −1.
    """

    def __init__(self, n_classes: int) -> None:
        self.n_classes = int(n_classes)
        self.classes: dict[int, int] = {}

    def observe(self, plane_ids: np.ndarray) -> None:
        """Register the ids of a new frame's plane-id image ``(H, W)``."""
        ids, first = np.unique(np.asarray(plane_ids).ravel(), return_index=True)
        for pid in ids[np.argsort(first)]:
            if pid > 0 and int(pid) not in self.classes:
                self.classes[int(pid)] = len(self.classes)

    def __call__(self, plane_ids: np.ndarray) -> np.ndarray:
        """Classes ``(N,)`` int64 of ids ``(N,)`` (−1 for 0, unseen or beyond ``C``)."""
        cls = np.array([self.classes.get(int(p), -1) for p in np.asarray(plane_ids).ravel()], dtype=np.int64)
        return np.where(cls < self.n_classes, cls, -1)


class BankLabeler:
    """PlanarNeRF-SS labels (§3.3.4–3.3.5): f_Θ on the sampled points, then the memory bank.

    ``__call__(points (N, 3), normals (N, 3)) -> classes (N,)``: class = bank label − 1,
    −1 for points on no plane, with a zero normal, or with a bank label beyond ``C``.
    """

    def __init__(self, bank: PlaneMemoryBank, fitter: FitterParams, n_classes: int, rng: np.random.Generator) -> None:
        self.bank, self.fitter, self.n_classes, self.rng = bank, fitter, int(n_classes), rng

    def __call__(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        classes = np.full(len(points), -1, dtype=np.int64)
        ok = np.any(normals != 0, axis=1)
        if ok.sum() < 3:
            return classes
        pts = points[ok]
        planes, fit_labels = lightweight_plane_fit(pts, normals[ok], self.rng, self.fitter)
        bank_labels = self.bank.update_from_fit(pts, planes, fit_labels)
        classes[ok] = np.where((bank_labels > 0) & (bank_labels <= self.n_classes), bank_labels - 1, -1)
        return classes


@dataclass(frozen=True)
class FrameRays:
    """Per-pixel training data of one frame, flattened over ``P = H·W`` pixels.

    ``origin`` (3,), ``dirs`` (P, 3) world directions with unit camera z (so ``o + D·d``
    is the pixel's point for z-depth ``D``), ``rgb`` (P, 3) in [0, 1], ``depth`` (P,),
    ``plane_ids`` (P,), ``points`` (P, 3) world back-projections (0 where depth is 0),
    ``normals`` (P, 3) world normals from the depth image (0 where unknown).
    """

    origin: np.ndarray
    dirs: np.ndarray
    rgb: np.ndarray
    depth: np.ndarray
    plane_ids: np.ndarray
    points: np.ndarray
    normals: np.ndarray


def camera_directions(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """Camera-frame ray directions ``(H·W, 3)`` with unit z of the pixel centres, raster order (OpenCV pinhole)."""
    v, u = np.mgrid[0:height, 0:width]
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones((height, width))], axis=-1).reshape(-1, 3)


def frame_rays(views: RoomViews, index: int, pose: np.ndarray | None = None) -> FrameRays:
    """:class:`FrameRays` of frame ``index`` of ``views`` (OpenCV pinhole) seen from ``pose`` (default: its GT cam-to-world pose)."""
    frame, K = views.frames[index], views.K
    pose = views.poses[index] if pose is None else np.asarray(pose, dtype=np.float64)
    h, w = frame.depth.shape
    cam = camera_directions(K, w, h)
    depth = frame.depth.astype(np.float64)
    points = np.zeros((h * w, 3))
    pts, idx = backproject(depth, K, pose)
    points[idx] = pts
    return FrameRays(
        origin=pose[:3, 3].copy(),
        dirs=cam @ pose[:3, :3].T,
        rgb=frame.color.reshape(-1, 3) / 255.0,
        depth=depth.ravel(),
        plane_ids=frame.plane_ids.ravel(),
        points=points,
        normals=normals_from_depth(depth, K, pose).reshape(-1, 3),
    )


class _PlaneMLPTimer:
    """Wall time of ``plane_net``'s forward and backward, accumulated by hooks (see module doc)."""

    def __init__(self, plane_net: torch.nn.Module) -> None:
        self.total = 0.0
        self._t0 = 0.0
        first_weight = next(plane_net.parameters())
        self._handles = [
            plane_net.register_forward_pre_hook(self._start),
            plane_net.register_forward_hook(self._stop_forward),
            first_weight.register_hook(self._stop_backward),
        ]

    def _start(self, *_):
        self._t0 = time.perf_counter()

    def _stop_forward(self, _module, _inputs, output):
        self.total += time.perf_counter() - self._t0
        if output.requires_grad:
            output.register_hook(self._start)

    def _stop_backward(self, _grad):
        self.total += time.perf_counter() - self._t0

    def remove(self) -> None:
        """Detach the hooks from the module."""
        for handle in self._handles:
            handle.remove()

    def take(self) -> float:
        """Seconds accumulated since the last call."""
        total, self.total = self.total, 0.0
        return total


def _default_bounds(views: RoomViews, margin: float = 0.1) -> np.ndarray:
    b = np.asarray(views.scene.mesh.bounds, dtype=np.float64)
    return np.stack([b[0] - margin, b[1] + margin])


def _gather(data: dict[int, FrameRays], frames: np.ndarray, pix: np.ndarray, name: str) -> np.ndarray:
    """Attribute ``name`` of :class:`FrameRays` at pixels ``pix`` of frames ``frames`` (both ``(M,)``), in ray order."""
    first = getattr(data[int(frames[0])], name)
    out = np.empty((len(frames), *first.shape[1:]), dtype=first.dtype)
    for f in np.unique(frames):
        sel = frames == f
        out[sel] = getattr(data[int(f)], name)[pix[sel]]
    return out


def _sample_pixels(
    rng: np.random.Generator, current: int, keyframes: list[int], n_pixels: int, settings: OnlineSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Frame and pixel indices ``(M,), (M,)`` of one iteration's rays (current frame first, then keyframes)."""
    m = settings.rays
    n_cur = m if not keyframes else max(1, int(round(settings.current_frame_share * m)))
    frames = np.concatenate([np.full(n_cur, current), rng.choice(np.asarray(keyframes, dtype=np.int64), m - n_cur)])
    return frames, rng.integers(0, n_pixels, size=m)


def run_online(
    views: RoomViews,
    settings: OnlineSettings,
    *,
    bounds: np.ndarray | None = None,
    progress: bool = True,
    frame_limit: int | None = None,
    on_frame: Callable[[int, PlanarNeRFField, np.ndarray, np.ndarray], None] | None = None,
) -> OnlineResult:
    """Train PlanarNeRF online on ``views`` (frames in order, GT poses), §3.3.2–3.3.5.

    Parameters
    ----------
    views : RoomViews
    settings : OnlineSettings
    bounds : (2, 3) array_like, optional
        Scene box of the field; default: the scene mesh's bounds grown by 0.1 m.
    progress : bool
        tqdm bar over frames.
    frame_limit : int, optional
        Use only the first ``frame_limit`` frames.
    on_frame : callable, optional
        ``on_frame(frame_index, field, points, classes)`` after each frame's iterations:
        the world points ``(K, 3)`` of the rays sampled during that frame and their plane
        classes ``(K,)`` (−1 = unlabelled), for recordings of the labels as they form.

    Returns
    -------
    OnlineResult
    """
    rng = np.random.default_rng(settings.seed)
    torch.manual_seed(settings.seed)
    gen = torch.Generator().manual_seed(settings.seed)
    box = _default_bounds(views) if bounds is None else np.asarray(bounds, dtype=np.float64).reshape(2, 3)
    far = settings.far if settings.far is not None else float(np.linalg.norm(box[1] - box[0]))
    cfg = dataclasses.replace(settings.field_config, block_plane_gradients=settings.block_plane_gradients)
    device = torch.device(current().device)  # data stay on the CPU; each iteration's batch moves
    field = PlanarNeRFField(box, settings.n_planes, cfg).to(device)
    optimizer = torch.optim.Adam(field.parameters(), lr=settings.lr, betas=(0.9, 0.99), eps=1e-15)
    weights = {**DEFAULT_LOSS_WEIGHTS, **settings.loss_weights}
    timer = _PlaneMLPTimer(field.plane_net)

    if settings.labels == "supervised":
        class_map, bank = PlaneClassMap(settings.n_planes), None

        def labeler(data, frames, pix):
            return class_map(_gather(data, frames, pix, "plane_ids"))
    else:
        class_map = None
        bank = PlaneMemoryBank(settings.similarity, settings.tau_dist, settings.psi)
        bank_labeler = BankLabeler(bank, settings.fitter, settings.n_planes, rng)

        def labeler(data, frames, pix):
            return bank_labeler(_gather(data, frames, pix, "points"), _gather(data, frames, pix, "normals"))

    n_frames = len(views.frames) if frame_limit is None else min(int(frame_limit), len(views.frames))
    data: dict[int, FrameRays] = {}
    keyframes: list[int] = []
    rows: list[dict] = []
    poses = np.asarray(views.poses[:n_frames], dtype=np.float64).copy()
    tracking_ms = np.zeros(n_frames)
    for i in tqdm(range(n_frames), desc="PlanarNeRF", unit="frame", disable=not progress):
        if settings.tracking is not None and i > 0:
            t0 = time.perf_counter()
            frame = views.frames[i]
            h, w = frame.depth.shape
            poses[i], _ = track_frame(
                field, camera_directions(views.K, w, h), frame.color.reshape(-1, 3) / 255.0, frame.depth.ravel().astype(np.float64),
                predict_pose(poses[max(0, i - 2) : i], settings.tracking.const_speed), settings.tracking,
                near=settings.near, far=far, loss_weights=weights, generator=gen,
            )
            tracking_ms[i] = 1e3 * (time.perf_counter() - t0)
        data[i] = frame_rays(views, i, poses[i])
        if class_map is not None:
            class_map.observe(views.frames[i].plane_ids)
        n_pixels = len(data[i].depth)
        frame_points, frame_classes = [], []
        n_iterations = settings.first_frame_iterations if i == 0 and settings.first_frame_iterations else settings.iterations_per_frame
        for _ in range(n_iterations):
            frames, pix = _sample_pixels(rng, i, keyframes, n_pixels, settings)
            t0 = time.perf_counter()
            label_ids = np.asarray(labeler(data, frames, pix))
            labels = torch.as_tensor(label_ids).to(device)
            t_labels = time.perf_counter() - t0
            if on_frame is not None:
                frame_points.append(_gather(data, frames, pix, "points"))
                frame_classes.append(label_ids)

            timer.take()  # drop plane-MLP time of anything outside this step (e.g. on_frame)
            t1 = time.perf_counter()
            origins = torch.as_tensor(np.stack([data[f].origin for f in frames]), dtype=torch.float32)
            dirs, rgb, depth = (
                torch.as_tensor(_gather(data, frames, pix, name), dtype=torch.float32) for name in ("dirs", "rgb", "depth")
            )
            z = depth_guided_samples(settings.rays, settings.near, far, settings.n_samples, depth, generator=gen)
            origins, dirs, rgb, depth, z = (t.to(device) for t in (origins, dirs, rgb, depth, z))
            out = render_rays(field, origins, dirs, z)
            losses = planarnerf_losses(
                out, rgb, depth, z, out["sdf"], labels, weights, trunc=cfg.trunc, sc_factor=cfg.sc_factor, field=field
            )
            optimizer.zero_grad(set_to_none=True)
            losses["total"].backward()
            optimizer.step()
            t_step = time.perf_counter() - t1
            t_mlp = timer.take()
            rows.append({
                "frame": i,
                "iteration": len(rows),
                **{k: float(v.detach()) for k, v in losses.items()},
                "labelled_rays": int((labels >= 0).sum()),
                "bank_size": len(bank) if bank is not None else len(class_map.classes),
                "time_geometry_ms": 1e3 * (t_step - t_mlp),
                "time_labels_ms": 1e3 * t_labels,
                "time_plane_mlp_ms": 1e3 * t_mlp,
                "time_plane_ms": 1e3 * (t_labels + t_mlp),
            })
        if i % settings.keyframe_every == 0:
            keyframes.append(i)
        if on_frame is not None:
            on_frame(i, field, np.concatenate(frame_points), np.concatenate(frame_classes))
    timer.remove()
    return OnlineResult(field, pd.DataFrame(rows), bank, class_map, n_frames, len(rows), box, poses, tracking_ms)
