"""Chapter 4 OrientDream: the parameter schema of ``notebooks/ch4_orientdream.ipynb``."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from semstruct.chapters.schema import ChapterParams, Probability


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
    t3d_prompts: int = Field(3, ge=1, description="prompts of the text-to-3D experiments (paper: 64)")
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
