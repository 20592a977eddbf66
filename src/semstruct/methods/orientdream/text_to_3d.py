"""Text-to-3D of §4.3.2–4.3.3: score distillation (SDS) and decoupled back-propagation into an :class:`ObjectField`.

Both loops optimise a radiance field (:class:`~semstruct.nn.object_field.ObjectField`)
so that its renderings from random orbit cameras (:func:`sample_cameras`, the object
data's convention: azimuth 0 is the front, +y) look like what a 2D diffusion prior
(:class:`Guidance`) expects for the prompt at that camera:

* :func:`optimize_sds` is DreamFusion's score distillation as threestudio runs it (the
  SDS baseline and "Our-SDS" of Table 4.3): render, noise to a random ``t``, one guided
  ``ε̂``, gradient ``w(t) (ε̂ − ε)`` into the rendering
  (:func:`~semstruct.methods.orientdream.diffusion.sds_grad`), one Adam step.
* :func:`optimize_decoupled` is §4.3.3's decoupled back-propagation ("Our-Decoupled"):
  one guided ``ε̂`` per batch of views, one DDIM jump (Eqs. (4.6)–(4.7)) from ``x_t`` to
  ``x_{t−step}``, then several plain-MSE NeRF updates towards that fixed target, with the
  jump ``step`` and the range of ``t`` shrinking during training.

The prior is one of three variants of §4.3.2 / §4.4 (:func:`text_guidance`: the base model
with DreamFusion's view-suffixed prompts; :func:`orientation_guidance`: OrientDream,
``c′ = c + p`` from the camera; :func:`camera_guidance`: MVDream-style camera input).
Renderings ``[0, 1]`` enter the diffusion model as ``x = 2 · rgb − 1``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F

from semstruct.core.progress import tqdm

from semstruct.methods.orientdream.diffusion import Condition, NoiseSchedule, guided_eps, make_condition, sds_grad
from semstruct.methods.orientdream.orientation_encoding import OrientationEmbedding, view_suffix
from semstruct.methods.orientdream.unet import ConditionalUNet
from semstruct.nn.devices import module_device
from semstruct.nn.object_field import render_views
from semstruct.nn.text_encoder import TextEncoder
from semstruct.render.object_views import DEFAULT_DISTANCE, orbit_pose
from semstruct.render.raycast import SCANNET_FOCAL

__all__ = [
    "DECAYS",
    "DEFAULT_FOV",
    "CameraBatch",
    "CameraRanges",
    "DecoupledSettings",
    "DiffusionGuidance",
    "Guidance",
    "Renderer",
    "SDSSettings",
    "anneal",
    "camera_guidance",
    "decoupled_target",
    "flatten_pose",
    "optimize_decoupled",
    "optimize_sds",
    "orientation_guidance",
    "sample_cameras",
    "text_guidance",
]

DEFAULT_FOV = math.degrees(2.0 * math.atan(320.0 / SCANNET_FOCAL))
"""Horizontal field of view (57.95°) of :func:`~semstruct.render.raycast.default_intrinsics`, the object views' camera."""

DECAYS = ("linear", "cosine")
"""Schedules of :func:`anneal`."""


def _check_range(value, name: str, lo: float, hi: float, *, open_lo: bool = False, open_hi: bool = False) -> tuple[float, float]:
    """``value`` as a float pair ``(a, b)`` with ``a ≤ b`` inside ``[lo, hi]`` (ends open as asked)."""
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    left = "(" if open_lo else "["
    right = ")" if open_hi else "]"
    ok_lo = (a > lo) if open_lo else (a >= lo)
    ok_hi = (b < hi) if open_hi else (b <= hi)
    if not (math.isfinite(a) and math.isfinite(b) and ok_lo and ok_hi and a <= b):
        raise ValueError(f"{name} must satisfy low <= high inside {left}{lo}, {hi}{right}, got {value!r}")
    return a, b


def _check_positive_int(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _check_positive(value, name: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number, got {value!r}")


# --------------------------------------------------------------------------- cameras


@dataclass(frozen=True)
class CameraRanges:
    """Ranges of the random training cameras of :func:`sample_cameras` (degrees and world units).

    The defaults are the object data's (:func:`~semstruct.render.object_views.sample_orbit`
    at :data:`~semstruct.render.object_views.DEFAULT_DISTANCE`, the field of view of
    :func:`~semstruct.render.raycast.default_intrinsics`), the cameras the diffusion
    models were trained on. threestudio samples elevation −10°…90°, distance 1.5…2.0 (for
    a radius-2 scene) and vertical field of view 40°…70°.

    Attributes
    ----------
    elevation_range : (float, float)
        Inside ``(−90, 90)``.
    azimuth_range : (float, float)
        Inside ``[−360, 360]``; 0 is the object's front (+y).
    distance_range : (float, float)
        Camera distance from the origin, ``> 1`` (outside the box ``[−1, 1]³`` seen from a side).
    fov_range : (float, float)
        Horizontal field of view, inside ``(0, 180)``.
    """

    elevation_range: tuple[float, float] = (-10.0, 60.0)
    azimuth_range: tuple[float, float] = (-180.0, 180.0)
    distance_range: tuple[float, float] = (DEFAULT_DISTANCE, DEFAULT_DISTANCE)
    fov_range: tuple[float, float] = (DEFAULT_FOV, DEFAULT_FOV)

    def __post_init__(self) -> None:
        checks = {
            "elevation_range": (-90.0, 90.0, True, True),
            "azimuth_range": (-360.0, 360.0, False, False),
            "distance_range": (1.0, math.inf, True, True),
            "fov_range": (0.0, 180.0, True, True),
        }
        for name, (lo, hi, open_lo, open_hi) in checks.items():
            object.__setattr__(self, name, _check_range(getattr(self, name), f"CameraRanges.{name}", lo, hi, open_lo=open_lo, open_hi=open_hi))


class CameraBatch(NamedTuple):
    """``n`` cameras of :func:`sample_cameras` (float32 tensors)."""

    poses: torch.Tensor
    """(n, 4, 4) camera-to-world, OpenCV frame (:func:`~semstruct.render.object_views.orbit_pose`)."""
    K: torch.Tensor
    """(n, 3, 3) pinhole intrinsics, pixel centres at integer coordinates."""
    azimuths: torch.Tensor
    """(n,) degrees."""
    elevations: torch.Tensor
    """(n,) degrees."""


def _uniform(bounds: tuple[float, float], n: int, generator: torch.Generator | None) -> torch.Tensor:
    lo, hi = bounds
    return lo + (hi - lo) * torch.rand(n, generator=generator, dtype=torch.float64)


def sample_cameras(
    ranges: CameraRanges, n: int, generator: torch.Generator | None = None, *, width: int = 32, height: int = 32
) -> CameraBatch:
    """``n`` random orbit cameras looking at the origin: azimuth, elevation (in degrees), distance and field of view uniform in ``ranges``.

    Poses follow :func:`~semstruct.render.object_views.orbit_pose` (azimuth 0 puts the
    camera on +y, in front of the object). ``K`` has ``f_x = f_y = (W / 2) / tan(fov / 2)``
    and the principal point at ``((W − 1) / 2, (H − 1) / 2)``: at :data:`DEFAULT_FOV` it is
    :func:`~semstruct.render.raycast.default_intrinsics` ``(width, height)``.
    """
    n = _check_positive_int(n, "n")
    width, height = _check_positive_int(width, "width"), _check_positive_int(height, "height")
    azimuths = _uniform(ranges.azimuth_range, n, generator)
    elevations = _uniform(ranges.elevation_range, n, generator)
    distances = _uniform(ranges.distance_range, n, generator)
    fovs = _uniform(ranges.fov_range, n, generator)
    poses = np.stack([orbit_pose(a, e, d) for a, e, d in zip(azimuths.tolist(), elevations.tolist(), distances.tolist())])
    focal = 0.5 * width / torch.tan(torch.deg2rad(fovs) / 2)
    K = torch.zeros(n, 3, 3, dtype=torch.float64)
    K[:, 0, 0], K[:, 1, 1] = focal, focal
    K[:, 0, 2], K[:, 1, 2], K[:, 2, 2] = (width - 1) / 2, (height - 1) / 2, 1.0
    return CameraBatch(torch.as_tensor(poses, dtype=torch.float32), K.float(), azimuths.float(), elevations.float())


# --------------------------------------------------------------------------- guidance


class Guidance(Protocol):
    """A 2D diffusion prior for text-to-3D: its noise schedule and a guided noise prediction per view.

    ``eps(x_t (B, 3, H, W), t (B,) long, poses (B, 4, 4), azimuths (B,), elevations (B,))``
    returns the guided ``ε̂`` ``(B, 3, H, W)``, without gradient.
    """

    schedule: NoiseSchedule

    def eps(self, x_t: torch.Tensor, t: torch.Tensor, poses: torch.Tensor, azimuths: torch.Tensor, elevations: torch.Tensor) -> torch.Tensor: ...


ConditionFn = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], tuple[Condition, Condition]]


@dataclass
class DiffusionGuidance:
    """:class:`Guidance` of a :class:`~semstruct.methods.orientdream.unet.ConditionalUNet` with classifier-free guidance.

    ``ε̂ = ε_θ(x_t, t, ∅′) + s · (ε_θ(x_t, t, c′) − ε_θ(x_t, t, ∅′))``
    (:func:`~semstruct.methods.orientdream.diffusion.guided_eps`), ``conditions(poses, azimuths,
    elevations) → (cond, uncond)`` building the variant's conditioning. Build it with
    :func:`text_guidance`, :func:`orientation_guidance` or :func:`camera_guidance`. The
    UNet is called as it is (put it in eval mode).

    Attributes
    ----------
    unet : ConditionalUNet
    conditions : callable
    scale : float
        ``s``: threestudio's SDS uses 100; a DDIM sampler, and so the targets of
        :func:`optimize_decoupled`, rather Stable Diffusion's 7.5.
    schedule : NoiseSchedule
        The one the UNet was trained with; it also says whether the UNet outputs ``ε`` or
        ``v`` (``prediction``).
    """

    unet: ConditionalUNet
    conditions: ConditionFn
    scale: float = 100.0
    schedule: NoiseSchedule | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.scale, (int, float)) and math.isfinite(self.scale)):
            raise ValueError(f"scale must be a finite number, got {self.scale!r}")
        if self.schedule is None:
            self.schedule = NoiseSchedule()

    @torch.no_grad()
    def eps(self, x_t: torch.Tensor, t: torch.Tensor, poses: torch.Tensor, azimuths: torch.Tensor, elevations: torch.Tensor) -> torch.Tensor:
        """``ε̂`` of ``x_t`` ``(B, 3, H, W)``, computed on the UNet's device and returned on ``x_t``'s."""
        cond, uncond = self.conditions(poses, azimuths, elevations)
        device = module_device(self.unet)
        return guided_eps(self.unet, x_t.to(device), t, cond, uncond, self.scale, self.schedule).to(x_t.device)


def _check_pair(unet: ConditionalUNet, text_encoder: TextEncoder, camera: bool) -> None:
    if text_encoder.dim != unet.config.context_dim:
        raise ValueError(f"text_encoder.dim ({text_encoder.dim}) must equal the UNet's context_dim ({unet.config.context_dim})")
    if camera != (unet.config.camera_dim is not None):
        need = "a UNet with camera_dim" if camera else "a UNet without camera_dim"
        raise ValueError(f"this guidance needs {need}, got camera_dim={unet.config.camera_dim}")


def text_guidance(
    unet: ConditionalUNet,
    text_encoder: TextEncoder,
    prompt: str,
    scale: float = 100.0,
    schedule: NoiseSchedule | None = None,
    suffix: bool = True,
    negative_prompt: str = "",
) -> DiffusionGuidance:
    """DreamFusion's prior: the text-only model, each view prompted ``prompt + view_suffix(azimuth, elevation)``.

    With ``suffix=False`` every view gets the bare prompt. The unconditional prompt is
    ``negative_prompt`` (``""`` by default): a negative prompt takes the place of the empty
    one in classifier-free guidance, as Stable Diffusion pipelines and threestudio use it,
    so the guidance pushes away from it (the DreamFusion editing baseline of Table 5.1).
    """
    _check_pair(unet, text_encoder, camera=False)

    def conditions(poses, azimuths, elevations):
        tails = [view_suffix(a, e) if suffix else "" for a, e in zip(azimuths.tolist(), elevations.tolist())]
        return make_condition(text_encoder, [prompt + s for s in tails]), make_condition(text_encoder, [negative_prompt] * len(tails))

    return DiffusionGuidance(unet, conditions, scale, schedule)


def orientation_guidance(
    unet: ConditionalUNet,
    text_encoder: TextEncoder,
    orientation: OrientationEmbedding,
    prompt: str,
    scale: float = 100.0,
    schedule: NoiseSchedule | None = None,
) -> DiffusionGuidance:
    """OrientDream's prior (§4.3.2): the original prompt, context ``c′ = c + p(pose)`` in both guidance terms."""
    _check_pair(unet, text_encoder, camera=False)

    def conditions(poses, azimuths, elevations):
        b = poses.shape[0]
        return (
            make_condition(text_encoder, [prompt] * b, orientation=orientation, poses=poses),
            make_condition(text_encoder, [""] * b, orientation=orientation, poses=poses),
        )

    return DiffusionGuidance(unet, conditions, scale, schedule)


def flatten_pose(poses: torch.Tensor) -> torch.Tensor:
    """MVDream's camera input: camera-to-world poses ``(B, 4, 4)`` flattened row-major to ``(B, 16)``."""
    return poses.reshape(poses.shape[0], 16)


def camera_guidance(
    unet: ConditionalUNet,
    text_encoder: TextEncoder,
    camera_fn: Callable[[torch.Tensor], torch.Tensor] | None,
    prompt: str,
    scale: float = 100.0,
    schedule: NoiseSchedule | None = None,
) -> DiffusionGuidance:
    """MVDream-style prior: the original prompt and the camera ``camera_fn(poses)`` (None: :func:`flatten_pose`) as UNet input."""
    _check_pair(unet, text_encoder, camera=True)
    to_camera = flatten_pose if camera_fn is None else camera_fn

    def conditions(poses, azimuths, elevations):
        b, camera = poses.shape[0], to_camera(poses)
        return make_condition(text_encoder, [prompt] * b, camera=camera), make_condition(text_encoder, [""] * b, camera=camera)

    return DiffusionGuidance(unet, conditions, scale, schedule)


# --------------------------------------------------------------------------- settings


def _check_common(settings, cls: str) -> None:
    for name in ("iterations", "batch", "n_samples", "width", "height"):
        _check_positive_int(getattr(settings, name), f"{cls}.{name}")
    _check_positive(settings.lr, f"{cls}.lr")
    _check_positive(settings.adam_eps, f"{cls}.adam_eps")
    t_range = _check_range(settings.t_range, f"{cls}.t_range", 0.0, 1.0)
    object.__setattr__(settings, "t_range", t_range)
    if not (isinstance(settings.background, (int, float)) and 0.0 <= settings.background <= 1.0):
        raise ValueError(f"{cls}.background must be a grey level in [0, 1], got {settings.background!r}")


@dataclass(frozen=True, kw_only=True)
class SDSSettings:
    """Settings of :func:`optimize_sds` (threestudio's DreamFusion defaults where they apply).

    Attributes
    ----------
    iterations : int
        Adam steps (threestudio: 10 000; Table 4.3's "Our-SDS").
    batch : int
        Views rendered per step (threestudio: 1; MVDream: 4).
    lr : float
        Adam learning rate of all field parameters (threestudio: 0.01 for the hash grid,
        0.001 for the MLPs); Adam ``betas = (0.9, 0.99)`` as threestudio.
    adam_eps : float
        Adam's ``ε`` (threestudio and Instant-NGP: 1e-15, so that rarely hit hash entries
        with tiny gradients still move). Adam is scale-invariant at this ``ε``: even
        rounding-level gradients become full-size steps.
    t_range : (float, float)
        ``t ~ U{⌊lo · T⌋, …, ⌊hi · T⌋}`` per view (threestudio: 0.02, 0.98).
    width, height, n_samples : int
        Rendering size (the diffusion model's training size) and samples per ray.
    background : float
        Background grey of the renderings (1 = white, as the object data).
    perturb : bool
        Stratified (jittered) ray samples.
    seed : int
        Seeds cameras, timesteps, noise and ray jitter.

    The guidance scale belongs to the :class:`Guidance` (100 in threestudio and the
    constructors' default; our small priors are also usable at lower scales).
    """

    iterations: int
    batch: int
    lr: float
    adam_eps: float = 1e-15
    t_range: tuple[float, float] = (0.02, 0.98)
    width: int
    height: int
    n_samples: int
    background: float = 1.0
    perturb: bool = True
    seed: int

    def __post_init__(self) -> None:
        _check_common(self, "SDSSettings")


@dataclass(frozen=True, kw_only=True)
class DecoupledSettings:
    """Settings of :func:`optimize_decoupled` (§4.3.3); the shared ones as :class:`SDSSettings`.

    Attributes
    ----------
    iterations : int
        Outer steps, each with one guided diffusion evaluation.
    nerf_steps_per_eval : int
        NeRF (Adam) updates per diffusion evaluation, towards the same fixed target.
    t_range, t_range_end : (float, float)
        Fractions of ``T`` between which ``t`` is drawn at the first and the last outer
        step; the bounds move between them by ``decay`` ("we move away from uniform
        sampling, opting instead to strategically decrease the choice of T"). The default
        end ``(0.02, 0.5)`` is ProlificDreamer's annealed ``max_step_percent``.
    step_start, step_end : float
        The DDIM jump ``step`` as a fraction of ``T`` at the first and the last outer
        step, decaying by ``decay``; ``t − step < 0`` jumps to ``x̂_0`` (Eq. (4.7)). The
        start 1.0 makes the first targets one-step solutions ``x̂_0``.
    decay : {"linear", "cosine"}
        Schedule of both (:func:`anneal`); "linear" is Fig. 4.4's "decay linearly".
    """

    iterations: int
    nerf_steps_per_eval: int
    batch: int
    lr: float
    adam_eps: float = 1e-15
    t_range: tuple[float, float] = (0.02, 0.98)
    t_range_end: tuple[float, float] = (0.02, 0.5)
    step_start: float
    step_end: float
    decay: str = "linear"
    width: int
    height: int
    n_samples: int
    background: float = 1.0
    perturb: bool = True
    seed: int

    def __post_init__(self) -> None:
        _check_common(self, "DecoupledSettings")
        _check_positive_int(self.nerf_steps_per_eval, "DecoupledSettings.nerf_steps_per_eval")
        object.__setattr__(self, "t_range_end", _check_range(self.t_range_end, "DecoupledSettings.t_range_end", 0.0, 1.0))
        for name in ("step_start", "step_end"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < value <= 1.0):
                raise ValueError(f"DecoupledSettings.{name} must be a fraction of T in (0, 1], got {value!r}")
        if self.decay not in DECAYS:
            raise ValueError(f"DecoupledSettings.decay must be one of {DECAYS}, got {self.decay!r}")

    def progress(self, iteration: int) -> float:
        """Training progress ``p = iteration / (iterations − 1)`` in ``[0, 1]`` (0 for a single iteration)."""
        return iteration / max(self.iterations - 1, 1)

    def step_size(self, iteration: int, timesteps: int) -> int:
        """The DDIM jump (whole timesteps, ≥ 1) at outer step ``iteration``: ``anneal(step_start, step_end)`` × ``T``."""
        frac = anneal(self.step_start, self.step_end, self.progress(iteration), self.decay)
        return max(1, int(round(frac * timesteps)))

    def t_bounds(self, iteration: int) -> tuple[float, float]:
        """``(lo, hi)`` fractions of ``T`` of the timesteps drawn at outer step ``iteration``."""
        p = self.progress(iteration)
        return tuple(anneal(a, b, p, self.decay) for a, b in zip(self.t_range, self.t_range_end))


def anneal(start: float, end: float, progress: float, decay: str = "linear") -> float:
    """Value between ``start`` (progress 0) and ``end`` (progress 1).

    ``"linear"``: ``start + (end − start) · p``; ``"cosine"``: ``end + (start − end) · (1 + cos πp) / 2``
    (slow at both ends, as a cosine learning-rate schedule).
    """
    if decay not in DECAYS:
        raise ValueError(f"decay must be one of {DECAYS}, got {decay!r}")
    if not 0.0 <= progress <= 1.0:
        raise ValueError(f"progress must lie in [0, 1], got {progress!r}")
    if decay == "linear":
        return start + (end - start) * progress
    return end + (start - end) * 0.5 * (1.0 + math.cos(math.pi * progress))


# --------------------------------------------------------------------------- loops


def decoupled_target(schedule: NoiseSchedule, x_t: torch.Tensor, eps: torch.Tensor, t: torch.Tensor, step: int) -> torch.Tensor:
    """The target of decoupled back-propagation: one DDIM jump ``x_t → x_{t−step}`` (Eq. (4.6), Eq. (4.7)'s ``x̂_0``), detached.

    ``t`` ``(B,)``; where ``t − step < 0`` the jump ends at ``t_prev = −1`` and the target is
    ``x̂_0 = (x_t − √(1 − ᾱ_t) ε̂) / √ᾱ_t`` itself.
    """
    step = _check_positive_int(step, "step")
    return schedule.ddim_step(x_t, eps, t, (t - step).clamp_min(-1)).detach()


def _timesteps(bounds: Sequence[float], n: int, timesteps: int, generator: torch.Generator) -> torch.Tensor:
    """``n`` integer timesteps uniform in ``{⌊lo · T⌋, …, ⌊hi · T⌋}``, clamped to ``[0, T − 1]`` (threestudio's ``min_step`` / ``max_step``)."""
    lo = min(int(bounds[0] * timesteps), timesteps - 1)
    hi = min(max(int(bounds[1] * timesteps), lo), timesteps - 1)
    return torch.randint(lo, hi + 1, (n,), generator=generator)


Renderer = Callable[[CameraBatch], torch.Tensor]
"""``render(cameras) → (B, 3, H, W)`` images in ``[0, 1]``, differentiable in the optimised module."""


@contextmanager
def _on_guidance_device(field: torch.nn.Module, guidance: Guidance, render: Renderer | None) -> Iterator[None]:
    """The volume-rendered field on its guidance's UNet's device while it is optimised, back where it was afterwards.

    A custom ``render`` (a rasterised DMTet) keeps its module where it is.
    """
    unet = getattr(guidance, "unet", None)
    home = module_device(field)
    if render is not None or unet is None or module_device(unet) == home:
        yield
        return
    field.to(module_device(unet))
    try:
        yield
    finally:
        field.to(home)


def _optimizer(field: torch.nn.Module, settings) -> torch.optim.Adam:
    return torch.optim.Adam(field.parameters(), lr=settings.lr, betas=(0.9, 0.99), eps=settings.adam_eps)


def _render(field, cams: CameraBatch, settings, generator: torch.Generator, render: Renderer | None) -> torch.Tensor:
    """Renderings of ``cams`` as diffusion images ``x = 2 · rgb − 1`` ``(B, 3, H, W)``: ``render`` if given, else volume rendering of ``field``."""
    if render is not None:
        rgb = render(cams)
    else:
        rgb = render_views(
            field, cams.poses, cams.K, settings.width, settings.height,
            n_samples=settings.n_samples, background=settings.background, generator=generator, perturb=settings.perturb,
        )
    return 2.0 * rgb - 1.0


def optimize_sds(
    field: torch.nn.Module,
    guidance: Guidance,
    ranges: CameraRanges,
    settings: SDSSettings,
    *,
    progress: bool = True,
    on_step: Callable[[int, torch.nn.Module], None] | None = None,
    render: Renderer | None = None,
) -> pd.DataFrame:
    """Score distillation (DreamFusion, §4.3.2's SDS pipeline): optimise ``field`` in place.

    The field is optimised on the device of the guidance's UNet and put back where it was
    afterwards (as is :func:`optimize_decoupled`'s).

    Each step samples ``batch`` cameras (:func:`sample_cameras`), renders them
    (differentiably), draws ``t`` per view in ``t_range`` and ``ε``, forms
    ``x_t = √ᾱ_t x + √(1 − ᾱ_t) ε``, asks the guidance for ``ε̂`` once (no gradient
    through the UNet) and back-propagates ``w(t) (ε̂ − ε)``, ``w(t) = 1 − ᾱ_t``, into the
    rendering (:func:`~semstruct.methods.orientdream.diffusion.sds_grad`), then takes one Adam step.
    ``on_step(step, field)`` runs after every step. ``field`` is any module whose parameters
    are optimised; ``render`` replaces its volume rendering (e.g. a rasterised DMTet, §5.3.3).

    Returns
    -------
    DataFrame
        One row per step: ``step``, ``loss`` (threestudio's surrogate, only its gradient
        means anything), ``grad_norm`` (``‖w (ε̂ − ε)‖`` per view, RMS over the batch),
        ``t_mean``, ``diffusion_evals`` and ``nerf_updates`` (cumulative; one evaluation is
        one guided ``ε̂``, i.e. two UNet passes), ``seconds`` (this step) and ``elapsed``.
    """
    with _on_guidance_device(field, guidance, render):
        return _sds_loop(field, guidance, ranges, settings, progress, on_step, render)


def _sds_loop(field, guidance, ranges, settings, progress, on_step, render) -> pd.DataFrame:
    gen = torch.Generator().manual_seed(settings.seed)
    opt = _optimizer(field, settings)
    schedule = guidance.schedule
    rows = []
    start = time.perf_counter()
    bar = tqdm(range(settings.iterations), desc="sds", disable=not progress)
    for step in bar:
        tic = time.perf_counter()
        cams = sample_cameras(ranges, settings.batch, gen, width=settings.width, height=settings.height)
        x = _render(field, cams, settings, gen, render)
        t = _timesteps(settings.t_range, settings.batch, schedule.timesteps, gen)
        noise = torch.randn(x.shape, generator=gen).to(x.device)
        x_t = schedule.q_sample(x.detach(), t, noise)
        eps = guidance.eps(x_t, t, cams.poses, cams.azimuths, cams.elevations)
        grad, loss = sds_grad(x, eps, noise, t, schedule)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if on_step is not None:
            on_step(step, field)
        now = time.perf_counter()
        grad_norm = grad.flatten(1).norm(dim=1).square().mean().sqrt().item()
        rows.append((step, loss.item(), grad_norm, t.float().mean().item(), step + 1, step + 1, now - tic, now - start))
        if step % 10 == 0:
            bar.set_postfix(grad=f"{grad_norm:.3g}")
    columns = ["step", "loss", "grad_norm", "t_mean", "diffusion_evals", "nerf_updates", "seconds", "elapsed"]
    return pd.DataFrame(rows, columns=columns)


def optimize_decoupled(
    field: torch.nn.Module,
    guidance: Guidance,
    ranges: CameraRanges,
    settings: DecoupledSettings,
    *,
    progress: bool = True,
    on_step: Callable[[int, torch.nn.Module], None] | None = None,
    render: Renderer | None = None,
) -> pd.DataFrame:
    """Decoupled back-propagation (§4.3.3, Fig. 4.5): a DDIM target per diffusion evaluation, then plain-MSE NeRF updates.

    Outer step ``i``:

    1. sample ``batch`` cameras and render them, ``x`` (this first rendering also serves
       the first NeRF update);
    2. draw ``t`` per view in :meth:`DecoupledSettings.t_bounds` ``(i)`` and ``ε``, and form
       ``x_t = √ᾱ_t x + √(1 − ᾱ_t) ε``;
    3. evaluate the guidance once, ``ε̂ = ε̂(x_t, t, camera)``;
    4. jump with one DDIM update (:meth:`~semstruct.methods.orientdream.diffusion.NoiseSchedule.ddim_step`,
       Eq. (4.6) with Eq. (4.7)'s ``x̂_0``) from ``t`` straight to ``t − step``,
       ``step = DecoupledSettings.step_size(i, T)``; where ``t − step < 0`` the jump goes to
       ``t_prev = −1``, i.e. the target is ``x̂_0``. The result, ``x_{t−step}``, is the fixed
       target ``y`` (as the text reads: "once X_{T−step} is determined, we proceed to
       optimize the NeRF at this specific camera location, employing a Mean Squared Error
       (MSE) loss"). Where ``t − step ≥ 0`` the target keeps the noise level of
       ``t − step`` (``√ᾱ`` contrast, ``√(1 − ᾱ)`` of ``ε̂``), which is why the default
       schedule also lowers the range of ``t``;
    5. ``nerf_steps_per_eval`` Adam updates of ``mean((x − y)²)``, re-rendering the same
       cameras each time (fresh ray jitter), with no diffusion model in the loop.

    Returns
    -------
    DataFrame
        One row per outer step: ``step``, ``loss`` (mean of its MSEs), ``loss_last`` (the
        last of them), ``step_size`` (timesteps), ``t_mean``, ``diffusion_evals`` and
        ``nerf_updates`` (cumulative), ``seconds`` (this step) and ``elapsed``.
    """
    with _on_guidance_device(field, guidance, render):
        return _decoupled_loop(field, guidance, ranges, settings, progress, on_step, render)


def _decoupled_loop(field, guidance, ranges, settings, progress, on_step, render) -> pd.DataFrame:
    gen = torch.Generator().manual_seed(settings.seed)
    opt = _optimizer(field, settings)
    schedule = guidance.schedule
    rows = []
    updates = 0
    start = time.perf_counter()
    bar = tqdm(range(settings.iterations), desc="decoupled", disable=not progress)
    for step in bar:
        tic = time.perf_counter()
        cams = sample_cameras(ranges, settings.batch, gen, width=settings.width, height=settings.height)
        x = _render(field, cams, settings, gen, render)
        t = _timesteps(settings.t_bounds(step), settings.batch, schedule.timesteps, gen)
        noise = torch.randn(x.shape, generator=gen).to(x.device)
        x_t = schedule.q_sample(x.detach(), t, noise)
        eps = guidance.eps(x_t, t, cams.poses, cams.azimuths, cams.elevations)
        jump = settings.step_size(step, schedule.timesteps)
        target = decoupled_target(schedule, x_t, eps, t, jump)
        losses = []
        for inner in range(settings.nerf_steps_per_eval):
            if inner:
                x = _render(field, cams, settings, gen, render)
            loss = F.mse_loss(x, target)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            losses.append(loss.item())
            updates += 1
        if on_step is not None:
            on_step(step, field)
        now = time.perf_counter()
        rows.append(
            (step, float(np.mean(losses)), losses[-1], jump, t.float().mean().item(), step + 1, updates, now - tic, now - start)
        )
        if step % 10 == 0:
            bar.set_postfix(mse=f"{losses[-1]:.4f}", step_size=jump)
    columns = ["step", "loss", "loss_last", "step_size", "t_mean", "diffusion_evals", "nerf_updates", "seconds", "elapsed"]
    return pd.DataFrame(rows, columns=columns)
