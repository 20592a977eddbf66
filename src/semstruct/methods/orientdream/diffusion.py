"""Denoising diffusion for Ch. 4: noise schedule, DDIM (Eqs. (4.6)–(4.7)), guidance, training (Eq. (4.5)), SDS.

* :class:`NoiseSchedule`: ``T`` betas (Stable Diffusion's scaled-linear 0.00085–0.012 by
  default), ``ᾱ_t = Π_{i ≤ t} (1 − β_i)`` (the ``α_t`` of Eqs. (4.6)–(4.7)), the forward
  process ``q_sample``, the ``x_0`` estimate of Eq. (4.7) and the DDIM update of Eq. (4.6)
  from any ``t`` to any ``t_prev < t`` — the jump ``x_T → x_{T−step}`` of decoupled
  back-propagation (§4.3.3). ``t_prev = −1`` means ``ᾱ = 1``, the clean image.
* What the UNet outputs (the schedule's ``prediction``, diffusers' ``prediction_type``):
  ``"epsilon"``, the noise ``ε`` itself, or ``"v_prediction"``, the velocity
  ``v = √ᾱ_t ε − √(1 − ᾱ_t) x_0`` (Salimans & Ho 2022) of Stable Diffusion 2.1, the
  chapter's base model. Everything downstream works with ``ε̂``
  (:meth:`NoiseSchedule.eps_from_output`, ``ε̂ = √ᾱ_t v̂ + √(1 − ᾱ_t) x_t``).
* :func:`guided_eps` (classifier-free guidance) and :func:`ddim_sample`.
* :func:`train_diffusion`: the DDPM loss, Eq. (4.5), for the base
  text-to-image model and the orientation-conditioned fine-tune (context ``c′ = c + p``,
  :class:`~semstruct.methods.orientdream.orientation_encoding.OrientationEmbedding`), with caption
  dropout for guidance.
* :func:`sds_grad`: the score-distillation gradient (DreamFusion, as threestudio weights
  it) for the SDS text-to-3D baseline of §4.3.2.

Timesteps are 0-based, ``t ∈ {0, …, T − 1}``: step ``t`` has noise level ``ᾱ_t`` (index
``t`` of the cumulative product), as in diffusers. Images are ``(B, C, H, W)`` floats in
``[−1, 1]`` (:func:`images_to_tensor`); the models run in pixel space (no VAE).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from torch import nn
from semstruct.core.progress import tqdm

from semstruct.methods.orientdream.orientation_encoding import OrientationEmbedding
from semstruct.methods.orientdream.unet import ConditionalUNet
from semstruct.nn.text_encoder import TextEncoder
from semstruct.nn.training_run import TrainingRun

__all__ = [
    "BETA_SCHEDULES",
    "Condition",
    "DiffusionTrainSettings",
    "NoiseSchedule",
    "PREDICTION_TYPES",
    "ddim_sample",
    "ddim_timesteps",
    "guided_eps",
    "images_to_tensor",
    "make_condition",
    "sds_grad",
    "tensor_to_images",
    "train_diffusion",
]

BETA_SCHEDULES = {"scaled_linear": (0.00085, 0.012), "linear": (1e-4, 0.02)}
"""Beta schedules and their default ``(β_start, β_end)``: Stable Diffusion's (betas linear
in ``√β``) and DDPM's (linear in ``β``)."""

PREDICTION_TYPES = ("epsilon", "v_prediction")
"""What a UNet trained under a :class:`NoiseSchedule` outputs (diffusers' ``prediction_type``)."""


class NoiseSchedule:
    """Variance schedule of a ``T``-step diffusion and the closed forms built on it.

    Parameters
    ----------
    timesteps : int
        ``T`` (1000).
    kind : {"scaled_linear", "linear"}
        ``"scaled_linear"``: ``β_t = (√β_start + t/(T−1) · (√β_end − √β_start))²`` (Stable
        Diffusion, diffusers ``scaled_linear``); ``"linear"``: linear in ``β`` (DDPM).
    beta_start, beta_end : float or None
        None takes the kind's defaults from :data:`BETA_SCHEDULES`.
    prediction : {"epsilon", "v_prediction"}
        What the UNet outputs (:data:`PREDICTION_TYPES`): the noise, or the velocity
        ``v = √ᾱ_t ε − √(1 − ᾱ_t) x_0``.

    Attributes
    ----------
    betas, alphas_cumprod : (T,) float64 tensors
        ``β_t`` and ``ᾱ_t``.
    """

    def __init__(
        self, timesteps: int = 1000, kind: str = "scaled_linear", beta_start: float | None = None, beta_end: float | None = None,
        prediction: str = "epsilon",
    ) -> None:
        if isinstance(timesteps, bool) or int(timesteps) != timesteps or timesteps < 2:
            raise ValueError(f"timesteps must be an integer >= 2, got {timesteps!r}")
        if kind not in BETA_SCHEDULES:
            raise ValueError(f"kind must be one of {tuple(BETA_SCHEDULES)}, got {kind!r}")
        if prediction not in PREDICTION_TYPES:
            raise ValueError(f"prediction must be one of {PREDICTION_TYPES}, got {prediction!r}")
        self.prediction = prediction
        default_start, default_end = BETA_SCHEDULES[kind]
        b0 = default_start if beta_start is None else float(beta_start)
        b1 = default_end if beta_end is None else float(beta_end)
        if not 0.0 < b0 <= b1 < 1.0:
            raise ValueError(f"betas must satisfy 0 < beta_start <= beta_end < 1, got {b0}, {b1}")
        self.timesteps, self.kind = int(timesteps), kind
        if kind == "scaled_linear":
            self.betas = torch.linspace(b0**0.5, b1**0.5, self.timesteps, dtype=torch.float64) ** 2
        else:
            self.betas = torch.linspace(b0, b1, self.timesteps, dtype=torch.float64)
        self.alphas_cumprod = torch.cumprod(1.0 - self.betas, dim=0)
        self._alpha_bar_ext = torch.cat([torch.ones(1, dtype=torch.float64), self.alphas_cumprod])

    def __repr__(self) -> str:
        b0, b1 = float(self.betas[0]), float(self.betas[-1])
        return f"NoiseSchedule(timesteps={self.timesteps}, kind={self.kind!r}, betas={b0:.5g}…{b1:.5g}, prediction={self.prediction!r})"

    def _steps(self, t, name: str, allow_clean: bool) -> torch.Tensor:
        t = torch.as_tensor(t)
        if t.is_floating_point() or t.dtype == torch.bool:
            raise ValueError(f"{name} must hold integer timesteps, got dtype {t.dtype}")
        lo = -1 if allow_clean else 0
        if t.numel() and (int(t.min()) < lo or int(t.max()) >= self.timesteps):
            raise ValueError(f"{name} must lie in [{lo}, {self.timesteps - 1}], got {t.tolist()}")
        return t.long()

    def alpha_bar(self, t) -> torch.Tensor:
        """``ᾱ_t`` (float64, the shape of ``t``) for integer ``t`` in ``[−1, T − 1]``; ``ᾱ_{−1} = 1``."""
        return self._alpha_bar_ext[self._steps(t, "t", allow_clean=True) + 1]

    def _coefficient(self, t, x: torch.Tensor, name: str = "t", allow_clean: bool = False) -> torch.Tensor:
        """``ᾱ_t`` shaped to broadcast against ``x`` ``(B, …)``: ``t`` a scalar or ``(B,)``."""
        t = self._steps(t, name, allow_clean)
        if t.ndim > 1 or (t.ndim == 1 and t.shape[0] != x.shape[0]):
            raise ValueError(f"{name} must be a scalar or have shape ({x.shape[0]},), got {tuple(t.shape)}")
        ab = self._alpha_bar_ext[t + 1].to(dtype=x.dtype, device=x.device)
        return ab.reshape(-1, *([1] * (x.ndim - 1))) if t.ndim == 1 else ab

    def q_sample(self, x0: torch.Tensor, t, noise: torch.Tensor) -> torch.Tensor:
        """Forward process ``x_t = √ᾱ_t · x_0 + √(1 − ᾱ_t) · ε``."""
        ab = self._coefficient(t, x0)
        return ab.sqrt() * x0 + (1 - ab).sqrt() * noise

    def target(self, x0: torch.Tensor, noise: torch.Tensor, t) -> torch.Tensor:
        """What the UNet is trained to output for ``x_t = q_sample(x0, t, noise)``: ``ε``, or ``v = √ᾱ_t ε − √(1 − ᾱ_t) x_0``."""
        if self.prediction == "epsilon":
            return noise
        ab = self._coefficient(t, x0)
        return ab.sqrt() * noise - (1 - ab).sqrt() * x0

    def eps_from_output(self, output: torch.Tensor, x_t: torch.Tensor, t) -> torch.Tensor:
        """The noise estimate ``ε̂`` from the UNet's ``output`` at ``x_t``: the output itself, or ``√ᾱ_t v̂ + √(1 − ᾱ_t) x_t``."""
        if self.prediction == "epsilon":
            return output
        ab = self._coefficient(t, x_t)
        return ab.sqrt() * output + (1 - ab).sqrt() * x_t

    def predict_x0(self, x_t: torch.Tensor, eps: torch.Tensor, t) -> torch.Tensor:
        """The clean-image estimate of Eq. (4.7): ``x̂_0 = (x_t − √(1 − ᾱ_t) · ε̂) / √ᾱ_t`` (no clipping)."""
        ab = self._coefficient(t, x_t)
        return (x_t - (1 - ab).sqrt() * eps) / ab.sqrt()

    def ddim_step(
        self,
        x_t: torch.Tensor,
        eps: torch.Tensor,
        t,
        t_prev,
        eta: float = 0.0,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """DDIM update from step ``t`` to any earlier step ``t_prev`` (Eq. (4.6), with Eq. (4.7)'s ``x̂_0``).

        ``x_{t_prev} = √ᾱ_prev · x̂_0 + √(1 − ᾱ_prev − σ²) · ε̂ + σ · z``, with
        ``σ = η · √((1 − ᾱ_prev) / (1 − ᾱ_t)) · √(1 − ᾱ_t / ᾱ_prev)`` and ``z ~ N(0, I)``
        (Song et al. 2021, Eq. (12)). ``η = 0`` (the default) is the deterministic update
        of Eq. (4.6); ``t_prev = −1`` returns ``x̂_0`` itself. ``t`` and ``t_prev`` are
        integers or ``(B,)`` tensors with ``t_prev < t`` everywhere; the jump may span any
        number of steps.
        """
        if not 0.0 <= eta:
            raise ValueError(f"eta must be >= 0, got {eta!r}")
        ab = self._coefficient(t, x_t)
        ab_prev = self._coefficient(t_prev, x_t, "t_prev", allow_clean=True)
        t_now, t_to = torch.as_tensor(t), torch.as_tensor(t_prev)
        if not bool((t_to < t_now).all()):
            raise ValueError(f"t_prev must be smaller than t, got t={t_now.tolist()}, t_prev={t_to.tolist()}")
        x0 = (x_t - (1 - ab).sqrt() * eps) / ab.sqrt()
        sigma = eta * ((1 - ab_prev) / (1 - ab) * (1 - ab / ab_prev)).sqrt()
        x_prev = ab_prev.sqrt() * x0 + (1 - ab_prev - sigma**2).clamp_min(0).sqrt() * eps
        if eta > 0:
            x_prev = x_prev + sigma * torch.randn(x_t.shape, generator=generator, dtype=x_t.dtype).to(x_t.device)
        return x_prev


def ddim_timesteps(steps: int, timesteps: int = 1000) -> list[int]:
    """Decreasing DDIM timesteps: ``steps`` evenly spaced from ``T − 1`` down to 0, rounded ("trailing" spacing).

    Starting at ``T − 1`` makes the first step see the noise level the sampler starts from
    (Lin et al. 2024, "Common diffusion noise schedules and sample steps are flawed"); one
    step is ``[T − 1]``. The sampler then jumps from the last entry to ``t_prev = −1``.
    """
    if isinstance(steps, bool) or int(steps) != steps or not 1 <= steps <= timesteps:
        raise ValueError(f"steps must be an integer in [1, {timesteps}], got {steps!r}")
    return [int(round(v)) for v in np.linspace(timesteps - 1, 0, int(steps))]


@dataclass
class Condition:
    """What the UNet is conditioned on.

    ``context`` ``(B, L, D)`` is ``c`` or ``c′``, ``mask`` ``(B, L)`` its key-padding mask
    (True at padding), ``camera`` ``(B, camera_dim)`` the optional MVDream-style camera input.
    """

    context: torch.Tensor
    mask: torch.Tensor | None = None
    camera: torch.Tensor | None = None


def make_condition(
    text_encoder: TextEncoder,
    captions: Sequence[str],
    *,
    orientation: OrientationEmbedding | None = None,
    poses=None,
    camera=None,
) -> Condition:
    """:class:`Condition` of ``B`` captions: text context ``c``, or ``c′ = c + p`` with ``orientation`` and ``poses`` ``(B, 4, 4)``.

    The unconditional input of classifier-free guidance is ``make_condition(encoder, [""] * B, …)``
    with the same ``orientation``, ``poses`` and ``camera``: the guidance then amplifies
    the text, while the view conditioning is present in both terms (as MVDream keeps its
    camera in both).
    """
    if orientation is not None and poses is None:
        raise ValueError("poses are required with an orientation embedding")
    device = text_encoder.position_embedding.device
    ids = text_encoder.tokenizer.encode(list(captions)).to(device)
    poses = None if poses is None else torch.as_tensor(poses).to(device)
    camera = None if camera is None else torch.as_tensor(camera, dtype=torch.float32).to(device)
    context, mask = text_encoder(ids)
    if orientation is not None:
        context = orientation.condition(context, poses)
    return Condition(context, mask, camera)


def _eps(model: ConditionalUNet, x_t: torch.Tensor, t, cond: Condition, schedule: NoiseSchedule | None) -> torch.Tensor:
    output = model(x_t, t, cond.context, cond.mask, cond.camera)
    return output if schedule is None else schedule.eps_from_output(output, x_t, t)


def guided_eps(
    model: ConditionalUNet, x_t: torch.Tensor, t, cond: Condition, uncond: Condition, scale: float, schedule: NoiseSchedule | None = None
) -> torch.Tensor:
    """Classifier-free guidance: ``ε̂ = ε_θ(x_t, t, ∅) + s · (ε_θ(x_t, t, c) − ε_θ(x_t, t, ∅))``.

    ``s = 1`` is the conditional prediction, ``s = 0`` the unconditional one; Stable
    Diffusion samples at 7.5 and threestudio's SDS uses 100. ``schedule`` turns the UNet's
    output into ``ε̂`` (:meth:`NoiseSchedule.eps_from_output`); None takes it as ``ε̂``.
    """
    eps_c = _eps(model, x_t, t, cond, schedule)
    eps_u = _eps(model, x_t, t, uncond, schedule)
    return eps_u + scale * (eps_c - eps_u)


@torch.no_grad()
def ddim_sample(
    model: ConditionalUNet,
    shape: Sequence[int],
    cond: Condition,
    uncond: Condition | None = None,
    guidance_scale: float = 7.5,
    steps: int = 50,
    generator: torch.Generator | None = None,
    *,
    schedule: NoiseSchedule | None = None,
    eta: float = 0.0,
) -> torch.Tensor:
    """Images ``(B, C, H, W)`` in ``[−1, 1]``-ish (unclipped) by DDIM from ``x_T ~ N(0, I)``.

    ``steps`` updates of :meth:`NoiseSchedule.ddim_step` over :func:`ddim_timesteps`,
    the last one to ``t_prev = −1``, each with :func:`guided_eps`. With ``uncond=None``
    the prediction is the conditional one and ``guidance_scale`` must be 1. ``schedule``
    must be the one the model was trained with (default :class:`NoiseSchedule`). ``eta``
    is DDIM's η: 0 is the deterministic sampler of Eq. (4.6), 1 re-injects the DDPM amount
    of noise at every step, which also washes out errors of the first, low-signal steps
    (with SD's schedule ``√ᾱ_{T−1} ≈ 0.07``). The model is called as it is; put it in
    eval mode first.
    """
    shape = tuple(int(s) for s in shape)
    if len(shape) != 4 or shape[0] != cond.context.shape[0]:
        raise ValueError(f"shape must be (B, C, H, W) with B = {cond.context.shape[0]} (the condition's batch), got {shape}")
    if uncond is None and guidance_scale != 1:
        raise ValueError(f"guidance_scale must be 1 without an unconditional input, got {guidance_scale!r}")
    schedule = schedule if schedule is not None else NoiseSchedule()
    device = cond.context.device
    x = torch.randn(shape, generator=generator).to(device)
    ts = ddim_timesteps(steps, schedule.timesteps)
    for t, t_prev in zip(ts, [*ts[1:], -1]):
        if uncond is None:
            eps = _eps(model, x, t, cond, schedule)
        else:
            eps = guided_eps(model, x, t, cond, uncond, guidance_scale, schedule)
        x = schedule.ddim_step(x, eps, t, t_prev, eta, generator)
    return x


def sds_grad(
    x: torch.Tensor, eps_pred: torch.Tensor, noise: torch.Tensor, t, schedule: NoiseSchedule
) -> tuple[torch.Tensor, torch.Tensor]:
    """Score-distillation gradient ``w(t) · (ε̂ − ε)`` with ``w(t) = 1 − ᾱ_t`` (DreamFusion, threestudio's weighting).

    Use (the SDS baseline of §4.3.2): render ``x`` (requires grad) from a random camera,
    draw ``t ~ U[0.02 T, 0.98 T]`` and ``ε``, form ``x_t = schedule.q_sample(x.detach(), t, ε)``,
    predict ``ε̂ = guided_eps(model, x_t, t, cond, uncond, 100)`` without gradient (the
    UNet Jacobian is skipped, which is what makes it SDS), then call ``loss.backward()``.

    Returns
    -------
    grad : (B, C, H, W) tensor, detached
        ``(1 − ᾱ_t) · (ε̂ − ε)``.
    loss : scalar tensor
        threestudio's surrogate ``0.5 · ‖x − sg(x − grad)‖² / B`` (sum over pixels),
        whose gradient with respect to ``x`` is ``grad / B``. Its value is not a
        meaningful objective; only its gradient is.
    """
    if x.shape != eps_pred.shape or x.shape != noise.shape:
        raise ValueError(f"x, eps_pred and noise must have one shape, got {tuple(x.shape)}, {tuple(eps_pred.shape)}, {tuple(noise.shape)}")
    w = 1 - schedule._coefficient(t, x)
    grad = (w * (eps_pred - noise)).detach()
    target = (x - grad).detach()
    return grad, 0.5 * F.mse_loss(x, target, reduction="sum") / x.shape[0]


def images_to_tensor(images) -> torch.Tensor:
    """uint8 images ``(N, H, W, 3 or 4)`` → float32 ``(N, 3, H, W)`` in ``[−1, 1]`` (alpha dropped: renders are already composited)."""
    arr = np.asarray(images)
    if arr.dtype != np.uint8 or arr.ndim != 4 or arr.shape[-1] not in (3, 4):
        raise ValueError(f"images must be uint8 of shape (N, H, W, 3 or 4), got {arr.dtype} {arr.shape}")
    return torch.from_numpy(arr[..., :3].astype(np.float32) / 127.5 - 1.0).permute(0, 3, 1, 2).contiguous()


def tensor_to_images(x: torch.Tensor) -> np.ndarray:
    """Float ``(N, 3, H, W)`` in ``[−1, 1]`` → uint8 ``(N, H, W, 3)`` (clipped), the inverse of :func:`images_to_tensor`."""
    if x.ndim != 4 or x.shape[1] != 3:
        raise ValueError(f"x must have shape (N, 3, H, W), got {tuple(x.shape)}")
    arr = ((x.detach().float().clamp(-1, 1) + 1) * 127.5).round().to(torch.uint8)
    return arr.permute(0, 2, 3, 1).cpu().numpy()


@dataclass(frozen=True, kw_only=True)
class DiffusionTrainSettings:
    """Settings of :func:`train_diffusion`.

    Attributes
    ----------
    steps, batch_size : int
        Adam steps and images per step (drawn uniformly with replacement).
    lr : float
        Adam learning rate.
    p_uncond : float
        Probability that a training caption is replaced by ``""`` (0.1), which trains
        the unconditional prediction classifier-free guidance needs.
    timesteps, beta_schedule, prediction
        The :class:`NoiseSchedule` (:meth:`noise_schedule`); sample with the same one.
        ``prediction="v_prediction"`` trains the UNet to output ``v`` (Stable Diffusion
        2.1's parameterisation) instead of ``ε``.
    grad_clip : float or None
        Gradient-norm clipping of all trained parameters.
    train_text_encoder : bool
        Train the text encoder too (base model from scratch), or keep it frozen (the
        fine-tune: Stable Diffusion's CLIP is never trained).
    seed : int
        Seeds batches, timesteps, noise and caption dropout.
    """

    steps: int
    batch_size: int
    lr: float
    p_uncond: float
    timesteps: int = 1000
    beta_schedule: str = "scaled_linear"
    prediction: str
    grad_clip: float | None = 1.0
    train_text_encoder: bool = True
    seed: int

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "timesteps"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"DiffusionTrainSettings.{name} must be a positive integer, got {value!r}")
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"DiffusionTrainSettings.lr must be positive, got {self.lr!r}")
        if not 0.0 <= self.p_uncond <= 1.0:
            raise ValueError(f"DiffusionTrainSettings.p_uncond must be in [0, 1], got {self.p_uncond!r}")
        if self.beta_schedule not in BETA_SCHEDULES:
            raise ValueError(f"DiffusionTrainSettings.beta_schedule must be one of {tuple(BETA_SCHEDULES)}, got {self.beta_schedule!r}")
        if self.prediction not in PREDICTION_TYPES:
            raise ValueError(f"DiffusionTrainSettings.prediction must be one of {PREDICTION_TYPES}, got {self.prediction!r}")
        if self.grad_clip is not None and not self.grad_clip > 0:
            raise ValueError(f"DiffusionTrainSettings.grad_clip must be None or positive, got {self.grad_clip!r}")

    def noise_schedule(self) -> NoiseSchedule:
        """The :class:`NoiseSchedule` of these settings."""
        return NoiseSchedule(self.timesteps, self.beta_schedule, prediction=self.prediction)


class _DenoisingLoss(nn.Module):
    """The Eq. (4.5) loss of one batch, as one module holding every trained network (the module DDP wraps)."""

    def __init__(self, unet, text_encoder, orientation, schedule: NoiseSchedule, train_text_encoder: bool) -> None:
        super().__init__()
        self.unet, self.text_encoder, self.orientation = unet, text_encoder, orientation
        self.schedule, self.train_text_encoder = schedule, train_text_encoder

    def forward(self, x0, t, noise, ids, poses, camera) -> torch.Tensor:
        with torch.set_grad_enabled(self.train_text_encoder):
            context, mask = self.text_encoder(ids)
        if self.orientation is not None:
            context = self.orientation.condition(context, poses)
        x_t = self.schedule.q_sample(x0, t, noise)
        output = self.unet(x_t, t, context, mask, camera)
        return F.mse_loss(output.float(), self.schedule.target(x0, noise, t))


def train_diffusion(
    unet: ConditionalUNet,
    text_encoder: TextEncoder,
    images,
    captions: Sequence[str],
    settings: DiffusionTrainSettings,
    *,
    poses=None,
    orientation: OrientationEmbedding | None = None,
    camera=None,
    progress: bool = True,
) -> pd.DataFrame:
    """Train ``ε_θ`` with the DDPM loss ``‖ε − ε_θ(x_t, t, c′)‖²`` (Eq. (4.5)); the modules are updated in place.

    Each step draws a batch of images, a timestep ``t ~ U{0, …, T − 1}`` and noise ``ε`` per
    image, replaces each caption by ``""`` with probability ``p_uncond``, and regresses
    the noise. With ``settings.prediction="v_prediction"`` the UNet regresses
    ``v = √ᾱ_t ε − √(1 − ᾱ_t) x_0`` instead (:meth:`NoiseSchedule.target`); since
    ``ε − ε̂ = √ᾱ_t (v − v̂)``, this is Eq. (4.5) weighted by ``1/ᾱ_t``, which puts more
    weight on the noisy steps that decide an image's layout. The context is the text encoder's ``c``; with ``orientation`` it is
    ``c′ = orientation.condition(c, poses)`` (OrientDream, ``c′ = c + p``); with a UNet
    that has ``camera_dim``, ``camera`` is its camera input (MVDream-style). Dropping the
    caption keeps the orientation and camera, as :func:`make_condition` builds the
    unconditional input. To fine-tune (§4.4.1), pass the trained base ``unet`` and
    ``text_encoder`` with a new ``orientation`` (zero-initialised, so training starts at
    the base model) and, as a rule, ``train_text_encoder=False``.

    Parameters
    ----------
    unet, text_encoder
        Trained in place (the text encoder only with ``settings.train_text_encoder``);
        left in eval mode.
    images : (N, C, H, W) float array or tensor in [−1, 1]
        Training images (:func:`images_to_tensor`).
    captions : N strings
    settings : DiffusionTrainSettings
    poses : (N, 4, 4) camera-to-world, required with ``orientation``
    orientation : OrientationEmbedding or None
        Trained in place along with the UNet.
    camera : (N, camera_dim) or None
        Required exactly when ``unet.config.camera_dim`` is set (e.g. ``poses.reshape(N, 16)``).
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    DataFrame
        One row per step: ``step``, ``loss`` (the batch's mean squared error) and
        ``seconds`` since the start.
    """
    x_all = torch.as_tensor(images)
    if not x_all.is_floating_point() or x_all.ndim != 4 or x_all.shape[1] != unet.config.in_channels:
        raise ValueError(
            f"images must be floats of shape (N, {unet.config.in_channels}, H, W) in [-1, 1] (see images_to_tensor), "
            f"got {x_all.dtype} {tuple(x_all.shape)}"
        )
    n = x_all.shape[0]
    if n == 0 or len(captions) != n:
        raise ValueError(f"need at least one image and one caption per image, got {n} images and {len(captions)} captions")
    if float(x_all.abs().max()) > 1.0 + 1e-6:
        raise ValueError(f"images must lie in [-1, 1], got values up to {float(x_all.abs().max()):.3g}")
    if (orientation is None) != (poses is None):
        raise ValueError("poses and orientation must be given together")
    if poses is not None:
        poses = torch.as_tensor(poses)
        if tuple(poses.shape) != (n, 4, 4):
            raise ValueError(f"poses must have shape ({n}, 4, 4), got {tuple(poses.shape)}")
    if (camera is None) != (unet.config.camera_dim is None):
        raise ValueError(f"camera must be given exactly when the UNet has camera_dim (camera_dim={unet.config.camera_dim})")
    if camera is not None:
        camera = torch.as_tensor(camera, dtype=torch.float32)
        if tuple(camera.shape) != (n, unet.config.camera_dim):
            raise ValueError(f"camera must have shape ({n}, {unet.config.camera_dim}), got {tuple(camera.shape)}")
    if text_encoder.dim != unet.config.context_dim:
        raise ValueError(f"text_encoder.dim ({text_encoder.dim}) must equal the UNet's context_dim ({unet.config.context_dim})")

    x_all = x_all.to(dtype=torch.float32)
    ids_all = text_encoder.tokenizer.encode(list(captions))
    gen = torch.Generator().manual_seed(settings.seed)
    torch.manual_seed(settings.seed)  # dropout inside the modules

    modules: list[nn.Module] = [unet] + ([orientation] if orientation is not None else [])
    if settings.train_text_encoder:
        modules.append(text_encoder)
    params = [p for m in modules for p in m.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=settings.lr)
    run = TrainingRun("diffusion", settings, (x_all, list(captions), poses, camera), code=__name__)
    tracked = {"unet": unet, "text_encoder": text_encoder} | ({"orientation": orientation} if orientation is not None else {})
    run.track(modules=tracked, optimizers={"adam": opt}, generators={"batches": gen})
    status, done, rows = run.restore()
    rows = [tuple(r) for r in rows] if rows is not None else []
    if status != "finished":
        objective = _DenoisingLoss(unet, text_encoder, orientation, settings.noise_schedule(), settings.train_text_encoder)
        _fit(run, objective, modules, opt, params, gen, x_all, ids_all, poses, camera, settings, done, rows, progress)
    for m in (unet, text_encoder, orientation):
        if m is not None:
            m.eval()
    return pd.DataFrame(rows, columns=["step", "loss", "seconds"])


def _fit(run, objective: _DenoisingLoss, modules, opt, params, gen, x_all, ids_all, poses, camera, settings, done, rows, progress) -> None:
    """Steps ``done + 1 … steps − 1`` of :func:`train_diffusion` (``modules``: the trained ones), appending ``(step, loss, seconds)`` to ``rows``."""
    n, schedule = x_all.shape[0], objective.schedule
    loss_module = run.distributed(objective, find_unused_parameters=True)
    device = run.device
    empty = objective.text_encoder.tokenizer.encode([""])
    for m in modules:
        m.train()
    objective.text_encoder.train(settings.train_text_encoder)

    start = time.perf_counter() - (rows[-1][2] if rows else 0.0)
    mine, weight = run.shard(settings.batch_size), run.weight(settings.batch_size)
    bar = tqdm(range(done + 1, settings.steps), desc="diffusion", disable=not progress)
    for step in bar:
        # The global batch is drawn on every rank; each rank trains on its rows of it.
        idx = torch.randint(n, (settings.batch_size,), generator=gen)[mine]
        drop = (torch.rand(settings.batch_size, generator=gen) < settings.p_uncond)[mine]
        t = torch.randint(schedule.timesteps, (settings.batch_size,), generator=gen)[mine]
        noise = torch.randn((settings.batch_size, *x_all.shape[1:]), generator=gen)[mine]
        ids = torch.where(drop[:, None], empty, ids_all[idx])
        batch = [x_all[idx], t, noise, ids, None if poses is None else poses[idx], None if camera is None else camera[idx]]
        with run.autocast():
            loss = loss_module(*(None if b is None else b.to(device) for b in batch)) * weight
        run.step(loss, opt, clip=settings.grad_clip, parameters=params)
        rows.append((step, run.total(loss.item()) / run.world_size, time.perf_counter() - start))
        if step % 50 == 0:
            bar.set_postfix(loss=f"{rows[-1][1]:.4f}")
        run.checkpoint(step, rows)
    run.finish(settings.steps - 1, rows)
