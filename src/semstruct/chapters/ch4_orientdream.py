"""Chapter 4 OrientDream: the parameter schema of ``notebooks/ch4_orientdream.ipynb``, the builders of its settings and its ring renders."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field, model_validator

from semstruct.chapters.schema import ChapterParams, Probability

if TYPE_CHECKING:
    import numpy as np
    import torch

    from semstruct.methods.orientdream.diffusion import DiffusionTrainSettings
    from semstruct.methods.orientdream.text_to_3d import DecoupledSettings, SDSSettings
    from semstruct.methods.orientdream.unet import UNetConfig
    from semstruct.nn.contrastive_clip import ClipConfig
    from semstruct.nn.view_classifier import ViewClassifierConfig

__all__ = [
    "RING_SAMPLES",
    "Ch4OrientdreamParams",
    "clip_config",
    "decoupled_settings",
    "diffusion_train_settings",
    "finetune_settings",
    "log_progress",
    "progress_frames",
    "render_ring",
    "sds_settings",
    "to_uint8",
    "unet_config",
    "view_classifier_config",
]

#: Samples per ray of the evaluation renders (finer than the optimisation's ``t3d_samples``).
RING_SAMPLES = 64


class Ch4OrientdreamParams(ChapterParams):
    """Chapter 4: orientation-conditioned diffusion (and its alternatives) and text-to-3D with SDS and decoupled back-propagation."""

    n_objects: int = Field(120, ge=4, description="textured objects of the multi-view set (the MVImgNet stand-in)")
    n_plain_objects: int = Field(120, ge=4, description="plain-textured objects (the Objaverse stand-in MVDream-style fine-tunes on)")
    n_test_objects: int = Field(24, ge=2, description="held-out textured objects (evaluator test, FID reference)")
    views_per_object: int = Field(16, ge=2, description="orbit views per object (azimuth all round, elevation -10..60)")
    image_size: int = Field(
        16, ge=16, le=256, multiple_of=8,
        description="side of the renders and of the diffusion models' images, pixels (paper: 64×64 latents of 512 images); "
        "16 fits two CPU cores: in the same training time a 32 px model draws blobs whose category and facing cannot be read",
    )
    unet_channels: list[Annotated[int, Field(ge=8, multiple_of=8)]] = Field(default_factory=lambda: [32, 48, 64])
    context_dim: int = Field(64, ge=8, multiple_of=8, description="text context width")
    unet_heads: int = Field(4, ge=1, description="attention heads of the UNet (must divide the channels of its attention levels)")
    unet_groups: int = Field(8, ge=1, description="GroupNorm groups of the UNet (must divide every level's channels)")
    base_steps: int = Field(1000, ge=1, description="Adam steps of the base model (the 'SD')")
    finetune_steps: int = Field(
        600, ge=1, description="Adam steps of every view-conditioned fine-tune, 10 epochs of the textured set (paper: 2 epochs of MVImgNet)"
    )
    batch_size: int = Field(32, ge=1)
    lr: float = Field(0.001, gt=0.0, description="Adam step of the base model")
    finetune_lr: float = Field(0.001, gt=0.0, description="Adam step of the fine-tunes")
    p_uncond: Probability = Field(0.1, description="caption dropout for classifier-free guidance")
    prediction: Literal["epsilon", "v_prediction"] = Field(
        "v_prediction", description="what the UNet outputs: the noise (Eq. 4.5 as written) or v (Stable Diffusion 2.1's parameterisation)"
    )
    guidance_scale: float = Field(3.0, gt=0.0, description="classifier-free guidance of image sampling (SD: 7.5)")
    ddim_steps: int = Field(20, ge=1)
    ddim_eta: Probability = Field(1.0, description="DDIM eta of image sampling (0 deterministic)")
    n_prompts: int = Field(8, ge=2, description="prompts: captions of held-out objects, one per category first")
    samples_per_prompt: int = Field(8, ge=1, description="images per prompt for Table 4.4 (paper: 10)")
    orientation_samples: int = Field(1, ge=1, description="images per prompt and azimuth for the orientation accuracy")
    view_elevation: float = Field(15.0, gt=-10.0, lt=60.0, description="elevation of the Fig. 4.6 / 4.7 camera rings, degrees")
    evaluator_epochs: int = Field(10, ge=1, description="epochs of the in-domain view classifier and CLIP")
    t3d_prompts: int = Field(8, ge=1, description="prompts of the text-to-3D experiments, the first of the n_prompts (paper: 64)")
    sds_iterations: int = Field(150, ge=1, description="SDS steps per scene (threestudio: 10000)")
    sds_guidance: float = Field(20.0, gt=0.0, description="guidance scale of SDS (threestudio: 100)")
    decoupled_iterations: int = Field(40, ge=1, description="diffusion evaluations per decoupled scene")
    nerf_steps_per_eval: int = Field(4, ge=1, description="NeRF updates per diffusion evaluation (decoupled)")
    decoupled_guidance: float = Field(3.0, gt=0.0, description="guidance scale of the decoupled DDIM targets")
    step_start: float = Field(1.0, gt=0.0, le=1.0, description="DDIM jump at the start, fraction of T")
    step_end: float = Field(0.25, gt=0.0, le=1.0, description="DDIM jump at the end, fraction of T")
    t3d_batch: int = Field(2, ge=1, description="views rendered per text-to-3D step")
    t3d_lr: float = Field(0.01, gt=0.0)
    t3d_samples: int = Field(24, ge=4, description="samples per ray of the radiance field")
    ablation_nerf_steps: list[Annotated[int, Field(ge=1)]] = Field(default_factory=lambda: [1, 4])
    ablation_schedules: list[Literal["constant", "linear", "cosine"]] = Field(default_factory=lambda: ["constant", "linear"])
    ring_views: int = Field(8, ge=4, description="renders per scene on the evaluation ring (Fig. 4.7: 0/45/90/...)")
    janus_views: int = Field(16, ge=4, description="renders per scene for the Janus counter")
    mesh_resolution: int = Field(48, ge=8)

    @model_validator(mode="after")
    def _text_to_3d_prompts_are_prompts(self) -> Ch4OrientdreamParams:
        if self.t3d_prompts > self.n_prompts:
            raise ValueError(f"t3d_prompts = {self.t3d_prompts} exceeds n_prompts = {self.n_prompts}: the text-to-3D prompts are the first t3d_prompts of the n_prompts prompts")
        return self


# Builders: the one place where a Chapter 4 parameter becomes a setting of the library.
# The library's settings classes carry no default for these fields. The method imports
# sit inside the builders so that validating parameters (config, the CLIs) loads no torch.


def view_classifier_config(params: Ch4OrientdreamParams) -> ViewClassifierConfig:
    """The in-domain view classifier (the evaluators' stand-in): ``evaluator_epochs``, ``seed``; its architecture keeps the library's."""
    from semstruct.nn.view_classifier import ViewClassifierConfig

    return ViewClassifierConfig(epochs=params.evaluator_epochs, seed=params.seed)


def clip_config(params: Ch4OrientdreamParams) -> ClipConfig:
    """The in-domain CLIP: a text tower ``context_dim`` wide, ``evaluator_epochs``, ``seed``."""
    from semstruct.nn.contrastive_clip import ClipConfig

    return ClipConfig(text_dim=params.context_dim, epochs=params.evaluator_epochs, seed=params.seed)


def unet_config(params: Ch4OrientdreamParams) -> UNetConfig:
    """The diffusion UNet: ``unet_channels`` per level, ``context_dim``, ``unet_heads`` attention heads, ``unet_groups`` GroupNorm groups."""
    from semstruct.methods.orientdream.unet import UNetConfig

    return UNetConfig(channels=tuple(params.unet_channels), context_dim=params.context_dim, heads=params.unet_heads, groups=params.unet_groups)


def diffusion_train_settings(params: Ch4OrientdreamParams) -> DiffusionTrainSettings:
    """Training of the base model (the "SD"), Eq. (4.5): ``base_steps`` Adam steps at ``lr`` on ``batch_size`` images,
    caption dropout ``p_uncond``, ``prediction`` (ε or v), ``seed``."""
    from semstruct.methods.orientdream.diffusion import DiffusionTrainSettings

    return DiffusionTrainSettings(
        steps=params.base_steps,
        batch_size=params.batch_size,
        lr=params.lr,
        p_uncond=params.p_uncond,
        prediction=params.prediction,
        seed=params.seed,
    )


def finetune_settings(params: Ch4OrientdreamParams) -> DiffusionTrainSettings:
    """Every view-conditioned fine-tune: :func:`diffusion_train_settings` with ``finetune_steps`` at ``finetune_lr``."""
    from dataclasses import replace

    return replace(diffusion_train_settings(params), steps=params.finetune_steps, lr=params.finetune_lr)


def sds_settings(params: Ch4OrientdreamParams) -> SDSSettings:
    """Text-to-3D with SDS: ``sds_iterations`` steps of ``t3d_batch`` views at ``t3d_lr``, renders ``image_size`` square
    with ``t3d_samples`` per ray, ``seed`` (the notebook re-seeds per prompt)."""
    from semstruct.methods.orientdream.text_to_3d import SDSSettings

    return SDSSettings(
        iterations=params.sds_iterations,
        batch=params.t3d_batch,
        lr=params.t3d_lr,
        width=params.image_size,
        height=params.image_size,
        n_samples=params.t3d_samples,
        seed=params.seed,
    )


def decoupled_settings(params: Ch4OrientdreamParams) -> DecoupledSettings:
    """Decoupled back-propagation: ``decoupled_iterations`` diffusion evaluations of ``nerf_steps_per_eval`` NeRF updates,
    DDIM jumps from ``step_start`` to ``step_end``; batch, lr, size, samples and seed as :func:`sds_settings`."""
    from semstruct.methods.orientdream.text_to_3d import DecoupledSettings

    return DecoupledSettings(
        iterations=params.decoupled_iterations,
        nerf_steps_per_eval=params.nerf_steps_per_eval,
        batch=params.t3d_batch,
        lr=params.t3d_lr,
        step_start=params.step_start,
        step_end=params.step_end,
        width=params.image_size,
        height=params.image_size,
        n_samples=params.t3d_samples,
        seed=params.seed,
    )


def render_ring(params: Ch4OrientdreamParams, field: Any, poses: np.ndarray) -> torch.Tensor:
    """Renders (V, 3, H, W) in [0, 1] of ``field`` from camera-to-world ``poses`` (V, 4, 4), ``image_size`` square,
    :data:`RING_SAMPLES` per ray."""
    import torch

    from semstruct.nn.object_field import render_views
    from semstruct.render.raycast import default_intrinsics

    K = torch.as_tensor(default_intrinsics(params.image_size, params.image_size), dtype=torch.float32)
    with torch.no_grad():
        views = render_views(
            field, torch.as_tensor(poses, dtype=torch.float32), K.expand(len(poses), 3, 3), params.image_size, params.image_size, n_samples=RING_SAMPLES
        )
        return views.clamp(0.0, 1.0)  # compositing rounds a white background to 1 ± 1e-7


def to_uint8(x: torch.Tensor) -> np.ndarray:
    """(V, 3, H, W) renders in [0, 1] as uint8 images (V, H, W, 3)."""
    import numpy as np

    return (x.detach().cpu().clamp(0, 1).permute(0, 2, 3, 1).numpy() * 255).round().astype(np.uint8)


def progress_frames(params: Ch4OrientdreamParams, method: str, pose: np.ndarray) -> tuple[Callable[[int, Any], None], list[tuple[int, np.ndarray]]]:
    """``on_step`` callback of a text-to-3D run that keeps a render from ``pose`` (1, 4, 4), and the list it fills.

    About ten renders per run (every ``sds_iterations // 10`` steps, or ``decoupled_iterations``
    for OrientDream-decoupled), each ``(step, (H, W, 3) uint8)``. They are kept rather than
    logged so that a run on another ``torchrun`` rank returns them; :func:`log_progress`
    puts them on the recording.
    """
    every = max(1, (params.sds_iterations if method != "OrientDream-decoupled" else params.decoupled_iterations) // 10)
    frames: list[tuple[int, np.ndarray]] = []

    def on_step(step: int, field: Any) -> None:
        if step % every == 0:
            frames.append((step, to_uint8(render_ring(params, field, pose))[0]))

    return on_step, frames


def log_progress(rec: Any, method: str, frames: Sequence[tuple[int, np.ndarray]]) -> None:
    """The renders of :func:`progress_frames` on ``rec``'s `step` timeline, at ``orientdream/progress/<method>/render``."""
    import rerun as rr

    path = f"orientdream/progress/{method.lower().replace('-', '_')}/render"
    for step, image in frames:
        rec.set_time("step", sequence=step)
        rec.log(path, rr.Image(image))


def scene_slug(method: str, prompt_index: int) -> str:
    """The recording's name of one text-to-3D scene: ``orientdream/<slug>`` (``"orientdream_sds_0"``).

    Parameters
    ----------
    method : str
        a row of Table 4.1 (``"OrientDream-SDS"``).
    prompt_index : int
        the prompt's index in the text-to-3D prompt list.

    Returns
    -------
    str
        the slug.
    """
    return f"{method.lower().replace('-', '_')}_{prompt_index}"


def recording_layout(methods: Sequence[str], prompts: Sequence[str], ring_views: int) -> Any:
    """The Chapter 4 blueprint: per prompt a column per method (its mesh on the camera ring, the ring renders), then the optimisation.

    Parameters
    ----------
    methods : Sequence[str]
        the Table 4.1 rows, in order.
    prompts : Sequence[str]
        the text-to-3D prompts (one tab each).
    ring_views : int
        the renders per ring (``orientdream/<slug>/ring/view<v>``).

    Returns
    -------
    rerun.blueprint.Tabs
        for :func:`semstruct.viz.blueprint.send_layout`; the last tab shows each method's
        render from one pose on the ``step`` timeline while it optimises (first prompt).
    """
    import rerun.blueprint as rrb

    tabs = []
    for k, prompt in enumerate(prompts):
        columns = []
        for method in methods:
            origin = f"orientdream/{scene_slug(method, k)}"
            ring = [rrb.Spatial2DView(name=f"view {v}", origin=f"{origin}/ring/view{v}") for v in range(ring_views)]
            columns.append(
                rrb.Vertical(
                    rrb.Spatial3DView(name=f"{method}: mesh and camera ring", origin=origin),
                    rrb.Grid(*ring, grid_columns=max(1, min(4, ring_views))),
                    row_shares=[2, 1],
                )
            )
        tabs.append(rrb.Horizontal(*columns, name=f"prompt {k}: {prompt}"))
    progress = [rrb.Spatial2DView(name=f"{m} (step)", origin=f"orientdream/progress/{m.lower().replace('-', '_')}/render") for m in methods]
    tabs.append(rrb.Horizontal(*progress, name="optimisation, one view on the step timeline"))
    return rrb.Tabs(*tabs)
