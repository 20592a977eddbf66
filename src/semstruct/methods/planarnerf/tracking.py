"""Co-SLAM camera tracking against a frozen PlanarNeRF map (§3.2, §3.4.2) and the ATE metric.

PlanarNeRF runs on Co-SLAM (§3.4.2: "We employ Co-SLAM [114] as our backbone"), and
Fig. 3.2 has it "enabling online pose estimation". Co-SLAM (``coslam.py``
``tracking_render``) tracks each new frame by gradient descent on its camera-to-world pose
alone:

1. initialise with the constant-velocity model (:func:`predict_pose`);
2. draw a fixed set of pixels of the frame;
3. per iteration, turn the pose parameters (:func:`pose_parameters` /
   :func:`pose_from_parameters`) into a pose, cast the pixels' rays from it, render them
   through the current map (Eqs. (3.2)–(3.3), :func:`~semstruct.methods.planarnerf.field.render_rays`),
   score them with the mapping losses (rgb, depth, SDF and free-space; no smoothness, no
   plane loss) and take one Adam step on the pose parameters, the map frozen;
4. keep the pose with the lowest loss (``tracking.best: True``).

:func:`track_frame` is that loop for one frame; the caller alternates it with mapping.
:func:`ate_rmse` is the absolute trajectory error of Co-SLAM's ``tools/eval_ate.py``
(RMSE of camera centres, optionally after Horn's rigid alignment).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial.transform import Rotation
from torch import nn

from semstruct.methods.planarnerf.field import DEFAULT_LOSS_WEIGHTS, depth_guided_samples, planarnerf_losses, render_rays
from semstruct.nn.devices import module_device

__all__ = ["TrackingSettings", "pose_parameters", "pose_from_parameters", "predict_pose", "track_frame", "ate_rmse"]


@dataclass(frozen=True, kw_only=True)
class TrackingSettings:
    """Settings of :func:`track_frame`; Chapter 3's come from :func:`semstruct.chapters.ch3_planarnerf.tracking_settings`.

    Co-SLAM ``configs/Replica/replica.yaml`` and ``configs/ScanNet/scannet.yaml`` agree on
    the values cited below (``iter`` 10, ``sample`` 1024, ``lr_rot`` = ``lr_trans`` = 0.001,
    ``const_speed: True``). They fit our walkthroughs
    (:func:`~semstruct.data.synth.trajectories.walkthrough`, 0.3 m/s at 10 fps, 3 cm and
    ~1.5° between frames): the constant-velocity prediction is off by 2–3 mm and ~0.2°
    on average (a few cm at the sharpest turns), within the ~1 cm / ~1° that 10 Adam
    steps of 0.001 can move the translation / the quaternion.

    Attributes
    ----------
    iterations : int
        Pose updates per frame (Co-SLAM ``tracking.iter`` 10).
    rays : int
        Pixels drawn once per frame and used in every iteration (``tracking.sample`` 1024);
        all valid pixels when the frame has fewer.
    lr_rot, lr_trans : float
        Adam learning rates of the quaternion and of the translation (``tracking.lr_rot``,
        ``tracking.lr_trans`` 0.001).
    n_samples : int
        Uniform depth samples per ray in ``[near, far]``; 11 more go around the measured
        depth (:func:`~semstruct.methods.planarnerf.field.depth_guided_samples`; Co-SLAM Replica
        ``n_samples_d`` 32).
    const_speed : bool
        Initialise with the constant-velocity model of :func:`predict_pose`
        (``tracking.const_speed``); else with the previous pose.

    Co-SLAM's ``ignore_edge_W``/``_H`` (20 px of a 1200×680 or 640×480 frame) is left to
    the caller, who passes the pixels of the cropped frame to :func:`track_frame`;
    ``wait_iters`` (stop after 100 iterations without improvement) never triggers with
    10 iterations and is not implemented.
    """

    iterations: int
    rays: int
    lr_rot: float
    lr_trans: float
    n_samples: int
    const_speed: bool = True

    def __post_init__(self) -> None:
        for name in ("iterations", "rays", "n_samples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"TrackingSettings.{name} must be a positive integer, got {value!r}")
        for name in ("lr_rot", "lr_trans"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
                raise ValueError(f"TrackingSettings.{name} must be a positive finite number, got {value!r}")
        if not isinstance(self.const_speed, (bool, np.bool_)):
            raise ValueError(f"TrackingSettings.const_speed must be a bool, got {self.const_speed!r}")


def pose_parameters(pose, *, dtype: torch.dtype = torch.float64) -> tuple[torch.Tensor, torch.Tensor]:
    """Quaternion and translation of camera-to-world poses, the variables tracking optimises.

    Co-SLAM offers axis-angle (``rot_rep: 'axis_angle'``, its Replica config) and
    quaternions (``rot_rep: 'quat'``, its ScanNet config). We take the quaternion: ScanNet
    is the dissertation's benchmark (Tables 3.1, 3.2), and its map to rotations
    (:func:`pose_from_parameters`) is smooth everywhere, whereas Co-SLAM's axis-angle map
    divides by the angle and is undefined at the identity ("identity init would cause
    inf", ``coslam.py``).

    Parameters
    ----------
    pose : (..., 4, 4) array_like or Tensor
        Rigid transforms; the rotation block is projected to the nearest rotation.
    dtype : torch.dtype
        Of the returned tensors.

    Returns
    -------
    rot : (..., 4) Tensor
        Unit quaternion ``(w, x, y, z)``, real part first, with ``w >= 0``.
    trans : (..., 3) Tensor
    """
    p = pose.detach().cpu().double().numpy() if isinstance(pose, torch.Tensor) else np.asarray(pose, dtype=np.float64)
    if p.shape[-2:] != (4, 4):
        raise ValueError(f"pose must have shape (..., 4, 4), got {p.shape}")
    xyzw = Rotation.from_matrix(p[..., :3, :3].reshape(-1, 3, 3)).as_quat().reshape(*p.shape[:-2], 4)
    wxyz = np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)
    wxyz = np.where(wxyz[..., :1] < 0, -wxyz, wxyz)
    # torch.tensor copies: the translation must not alias the caller's array (Adam updates it in place).
    return torch.tensor(wxyz, dtype=dtype), torch.tensor(p[..., :3, 3], dtype=dtype)


def pose_from_parameters(rot: torch.Tensor, trans: torch.Tensor) -> torch.Tensor:
    """Camera-to-world poses ``(..., 4, 4)`` from quaternions ``rot`` ``(..., 4)`` and ``trans`` ``(..., 3)``.

    Differentiable in both. ``rot = (w, x, y, z)`` need not have unit norm: the rotation is
    that of ``rot / |rot|`` (the ``2 / |q|²`` form of pytorch3d ``quaternion_to_matrix``,
    which Co-SLAM's ``qt_to_transform_matrix`` calls), so Adam may step off the unit sphere.
    """
    if rot.shape[-1] != 4 or trans.shape[-1] != 3 or rot.shape[:-1] != trans.shape[:-1]:
        raise ValueError(
            f"rot must be (..., 4) and trans (..., 3) with the same batch shape, got {tuple(rot.shape)}, {tuple(trans.shape)}"
        )
    w, x, y, z = rot.unbind(-1)
    s = 2.0 / (rot * rot).sum(-1)
    R = torch.stack(
        [
            1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w),
            s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w),
            s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(*rot.shape[:-1], 3, 3)
    top = torch.cat([R, trans[..., :, None]], dim=-1)  # (..., 3, 4)
    bottom = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=top.dtype, device=top.device).expand(*rot.shape[:-1], 1, 4)
    return torch.cat([top, bottom], dim=-2)


def predict_pose(previous: np.ndarray, const_speed: bool = True) -> np.ndarray:
    """Initial pose ``(4, 4)`` float64 of the next frame (Co-SLAM ``predict_current_pose``).

    With ``const_speed`` and at least two poses: ``P_{i−1} P_{i−2}^{−1} P_{i−1}``, the last
    relative motion applied once more (exact for motion of constant twist). Otherwise (or
    with a single previous pose) the last pose ``P_{i−1}``.

    Parameters
    ----------
    previous : (k, 4, 4) array_like, k >= 1
        Estimated camera-to-world poses of the frames so far, oldest first.
    const_speed : bool
    """
    prev = np.asarray(previous, dtype=np.float64)
    if prev.ndim != 3 or prev.shape[1:] != (4, 4) or len(prev) < 1:
        raise ValueError(f"previous must have shape (k, 4, 4) with k >= 1, got {prev.shape}")
    if not const_speed or len(prev) == 1:
        return prev[-1].copy()
    return prev[-1] @ np.linalg.inv(prev[-2]) @ prev[-1]


def track_frame(
    field: nn.Module,
    cam_dirs,
    rgb,
    depth,
    init_pose,
    settings: TrackingSettings,
    *,
    near: float,
    far: float,
    trunc: float | None = None,
    sc_factor: float | None = None,
    loss_weights: Mapping[str, float] | None = None,
    generator: torch.Generator | None = None,
) -> tuple[np.ndarray, list[float]]:
    """Optimise one frame's camera-to-world pose against the frozen ``field`` (Co-SLAM ``tracking_render``).

    ``settings.rays`` pixels with valid depth are drawn once (without replacement) and kept
    for all iterations, as Co-SLAM does ("we fix the sampled points for optimisation"), so
    the losses of different iterations compare poses on the same pixels. Each iteration
    builds the pose from its quaternion and translation (:func:`pose_from_parameters`),
    rotates the pixels' camera directions into the world (origins: the camera centre),
    samples depths with :func:`~semstruct.methods.planarnerf.field.depth_guided_samples`
    (stratified, around the measured depth), renders with
    :func:`~semstruct.methods.planarnerf.field.render_rays` and scores the rays with
    :func:`~semstruct.methods.planarnerf.field.planarnerf_losses` without plane labels or
    smoothness: ``rgb``, ``depth``, ``sdf`` and ``fs`` weighted by ``loss_weights``
    (Co-SLAM ``get_loss_from_ret`` with its defaults). One Adam step (betas 0.9, 0.999, as
    Co-SLAM's pose optimiser) updates the rotation and translation with their own learning
    rates. The field's parameters are frozen for the call (``requires_grad`` off, restored
    after, so their ``.grad`` is untouched).

    Parameters
    ----------
    field : module
        The map, as taken by :func:`~semstruct.methods.planarnerf.field.render_rays` (a
        :class:`~semstruct.methods.planarnerf.field.PlanarNeRFField` or one with the same
        ``forward`` outputs, ``config`` and ``block_plane_gradients``).
    cam_dirs : (P, 3) array_like
        Camera-frame ray directions of the frame's pixels with unit z (OpenCV camera: x
        right, y down, z forward), so that ``D · d`` is the pixel's point at z-depth ``D``.
    rgb : (P, 3) array_like
        Colours in [0, 1].
    depth : (P,) array_like
        z-depth in metres; ``<= 0`` (or not finite) marks a pixel without depth, never drawn.
    init_pose : (4, 4) array_like
        Starting camera-to-world pose (:func:`predict_pose`).
    settings : TrackingSettings
    near, far : float
        Sampling range of the z-depth.
    trunc, sc_factor : float, optional
        SDF truncation and scene scale of the losses; default: ``field.config``'s (the
        values rendering uses).
    loss_weights : mapping, optional
        Overrides of :data:`~semstruct.methods.planarnerf.field.DEFAULT_LOSS_WEIGHTS` (Co-SLAM's
        training weights, which its tracking reuses); only ``rgb``, ``depth``, ``sdf``,
        ``fs`` enter.
    generator : torch.Generator, optional
        For the pixel draw and the stratified depths.

    Returns
    -------
    pose : (4, 4) float64 ndarray
        The evaluated pose with the lowest loss (Co-SLAM ``tracking.best``). The update
        after the last iteration is not evaluated and so never returned; with one
        iteration the result is ``init_pose``.
    losses : list of float
        The loss of each iteration, at the pose before that iteration's step.
    """
    dirs = torch.as_tensor(np.asarray(cam_dirs, dtype=np.float64))
    colours = torch.as_tensor(np.asarray(rgb), dtype=torch.float32)
    d = torch.as_tensor(np.asarray(depth), dtype=torch.float32)
    if dirs.ndim != 2 or dirs.shape[1] != 3 or colours.shape != dirs.shape or d.shape != dirs.shape[:1]:
        shapes = f"{tuple(dirs.shape)}, {tuple(colours.shape)}, {tuple(d.shape)}"
        raise ValueError(f"cam_dirs (P, 3), rgb (P, 3) and depth (P,) must agree, got {shapes}")
    valid = torch.nonzero(torch.isfinite(d) & (d > 0))[:, 0]
    if len(valid) == 0:
        raise ValueError("depth has no valid (> 0) pixel to track with")
    cfg = field.config
    trunc = cfg.trunc if trunc is None else trunc
    sc_factor = cfg.sc_factor if sc_factor is None else sc_factor
    weights = {**DEFAULT_LOSS_WEIGHTS, **(loss_weights or {})}

    pick = valid[torch.randperm(len(valid), generator=generator)[: settings.rays]]
    device = module_device(field)  # the pixels are drawn on the CPU, then move to the field
    dirs, colours, d_cpu = dirs[pick].to(device), colours[pick].to(device), d[pick]
    d = d_cpu.to(device)
    n = len(pick)

    rot, trans = (nn.Parameter(t.to(device)) for t in pose_parameters(init_pose))
    optimizer = torch.optim.Adam([{"params": [rot], "lr": settings.lr_rot}, {"params": [trans], "lr": settings.lr_trans}])
    params = list(field.parameters())
    flags = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    best_loss, best_pose, losses = math.inf, None, []
    try:
        for _ in range(settings.iterations):
            pose = pose_from_parameters(rot, trans)
            world_dirs = (dirs @ pose[:3, :3].T).float()
            origins = pose[:3, 3].float().expand(n, 3)
            z = depth_guided_samples(n, near, far, settings.n_samples, d_cpu, generator=generator).to(device)
            out = render_rays(field, origins, world_dirs, z)
            loss = planarnerf_losses(out, colours, d, z, out["sdf"], None, weights, trunc=trunc, sc_factor=sc_factor)["total"]
            value = float(loss.detach())
            losses.append(value)
            if best_pose is None or value < best_loss:  # the first pose is kept even at a NaN loss, as in Co-SLAM
                best_loss, best_pose = value, pose.detach().clone()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
    finally:
        for p, flag in zip(params, flags):
            p.requires_grad_(flag)
    return best_pose.cpu().numpy().astype(np.float64), losses


def _rigid_alignment(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation ``(3, 3)`` and translation ``(3,)`` minimising ``Σ |R s_i + t − t_i|²`` (Horn / Umeyama, no scale)."""
    mu_s, mu_t = source.mean(0), target.mean(0)
    cov = (target - mu_t).T @ (source - mu_s)  # (3, 3)
    U, _, Vt = np.linalg.svd(cov)
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U) * np.linalg.det(Vt))])
    R = U @ S @ Vt
    return R, mu_t - R @ mu_s


def ate_rmse(estimated, ground_truth, *, align: bool = False) -> float:
    """Absolute trajectory error: RMSE (m) of the camera centres of ``estimated`` vs ``ground_truth``.

    With ``align`` the estimated centres are first moved by the least-squares rigid
    transform onto the GT centres (Horn's closed form via the SVD, no scale), as Co-SLAM's
    ``tools/eval_ate.py`` (the TUM RGB-D script) does before it reports ATE RMSE.

    Parameters
    ----------
    estimated, ground_truth : (F, 4, 4) array_like
        Camera-to-world poses of the same F frames.
    align : bool
    """
    est = np.asarray(estimated, dtype=np.float64)
    gt = np.asarray(ground_truth, dtype=np.float64)
    if est.ndim != 3 or est.shape[1:] != (4, 4) or est.shape != gt.shape or len(est) == 0:
        raise ValueError(f"estimated and ground_truth must both be (F, 4, 4) with F >= 1, got {est.shape} and {gt.shape}")
    c_est, c_gt = est[:, :3, 3], gt[:, :3, 3]
    if align:
        R, t = _rigid_alignment(c_est, c_gt)
        c_est = c_est @ R.T + t
    return float(np.sqrt(np.mean(np.sum((c_est - c_gt) ** 2, axis=1))))
