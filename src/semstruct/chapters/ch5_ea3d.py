"""Chapter 5 EA3D: the parameter schema of ``notebooks/ch5_ea3d.ipynb`` and the builders of its settings."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, field_validator

from semstruct.chapters.schema import ChapterParams, ExistingFile
from semstruct.data.synth.composite_objects import parse_composite_spec

if TYPE_CHECKING:
    import numpy as np

    from semstruct.methods.ea3d.distill import DistillSettings
    from semstruct.methods.ea3d.masks import OccupancyConfig, OccupancySettings
    from semstruct.methods.ea3d.object_field_fit import FieldFitSettings
    from semstruct.methods.orientdream.text_to_3d import SDSSettings
    from semstruct.nn.contrastive_clip import ClipConfig
    from semstruct.nn.dmtet import DMTetConfig


SCENE_PATTERN = r"^(leaf|bunny|pear):[a-z]+(\+[a-z]+)?$"


class Ch5Ea3dParams(ChapterParams):
    """Chapter 5: prompt-driven 3D masks by occupancy fields, dual DMTet distillation and editing."""

    ch4_dir: str = Field("reports/ch4_orientdream", description="finished Chapter 4 run whose base diffusion model guides the SDS edits")
    sam_checkpoint: ExistingFile | None = Field(None, description="local segment_anything checkpoint (vit_b/l/h) to use instead of the trained segmenter")
    sam_model_type: Literal["vit_b", "vit_l", "vit_h"] = "vit_b"
    scenes: list[Annotated[str, Field(pattern=SCENE_PATTERN)]] = Field(
        default_factory=lambda: ["leaf:ladybug", "bunny:hat", "pear:stem", "leaf:ladybug+mug"], min_length=1,
        description="composite objects 'support:item[+item]' (the last may have two items: the multi-part edit)",
    )
    view_size: int = Field(64, ge=16, le=256, multiple_of=8, description="side of every rendered view, pixels")
    train_views: int = Field(32, ge=4, description="views the initial NeRF is fitted to")
    nerf_iterations: int = Field(300, ge=1)
    nerf_rays: int = Field(1024, ge=16, description="rays per NeRF fitting step")
    depth_threshold: float = Field(1.0, gt=0.0, description="λ of Eq. (5.4), world units")
    depth_eps: float = Field(0.5, gt=0.0, description="ε in the denominator of Eq. (5.3)")
    segmenter_objects: int = Field(120, ge=2, description="random composites the default segmenter trains on")
    segmenter_views: int = Field(6, ge=1, description="views per training composite")
    segmenter_steps: int = Field(400, ge=1)
    prompt: Literal["text", "point", "box"] = Field("point", description="prompt kind of the main runs (all three are compared)")
    mask_views: int = Field(16, ge=2, description="NeRF views segmented per scene (N of §5.3.1)")
    occupancy_iterations: int = Field(200, ge=1)
    occupancy_rays: int = Field(512, ge=16)
    occupancy_samples: int = Field(24, ge=4, description="samples per ray of Eqs. (5.1)-(5.2)")
    global_weight: float = Field(1.0, ge=0.0, description="weight of L_global in Eq. (5.9)")
    occupancy_threshold: float = Field(0.5, gt=0.0, lt=1.0, description="λ of Eqs. (5.12)/(5.14)")
    dmtet_resolution: int = Field(24, ge=4, description="cubes per side of the DMTet grid (threestudio: 128)")
    init_iterations: int = Field(200, ge=1, description="steps fitting the DMTet SDF to its initialisation")
    distill_iterations: int = Field(150, ge=1)
    distill_views: int = Field(4, ge=1, description="views per distillation step")
    segmentation_resolutions: list[Annotated[int, Field(ge=8, le=512)]] = Field(
        default_factory=lambda: [32, 64, 128, 256], min_length=2, description="segmenter input sizes of the Fig. 5.6 ablation"
    )
    ablation_distill_iterations: int = Field(80, ge=1, description="distillation steps of each resolution-ablation run")
    edit_category: Literal["bunny", "cat", "dog", "bird", "car", "chair", "lamp", "mug"] = Field(
        "bird", description="Chapter 4 object that replaces a leaf's item in the content edits"
    )
    sds_iterations: int = Field(100, ge=1, description="SDS steps of every content edit and baseline")
    sds_guidance: float = Field(20.0, gt=0.0)
    sds_lr: float = Field(0.01, gt=0.0)
    sds_batch: int = Field(2, ge=1, description="views rendered per SDS step")
    sds_samples: int = Field(24, ge=4, description="samples per ray of the SDS renders")
    clip_objects: int = Field(160, ge=4, description="composites the in-domain CLIP trains on")
    clip_epochs: int = Field(8, ge=1)
    clip_text_dim: int = Field(64, ge=8, description="width of the in-domain CLIP's text tower")

    @field_validator("scenes")
    @classmethod
    def _scenes_exist(cls, value: list[str]) -> list[str]:
        for spec in value:
            parse_composite_spec(spec)
        return value


# Builders: the one place where a Chapter 5 parameter becomes a setting of the library.
# The library's settings classes carry no default for these fields. The method imports
# sit inside the builders so that validating parameters (config, the CLIs) loads no torch.


def field_fit_settings(params: Ch5Ea3dParams) -> FieldFitSettings:
    """The initial NeRF fit: ``nerf_iterations`` steps of ``nerf_rays`` rays; samples, lr and seed keep the library's."""
    from semstruct.methods.ea3d.object_field_fit import FieldFitSettings

    return FieldFitSettings(iterations=params.nerf_iterations, rays_per_step=params.nerf_rays)


def occupancy_settings(params: Ch5Ea3dParams) -> OccupancySettings:
    """Eq. (5.9)'s occupancy fit: ``occupancy_iterations`` steps of ``occupancy_rays`` rays, ``occupancy_samples`` per ray,
    L_global weighted by ``global_weight``."""
    from semstruct.methods.ea3d.masks import OccupancySettings

    return OccupancySettings(
        iterations=params.occupancy_iterations,
        rays_per_step=params.occupancy_rays,
        n_samples=params.occupancy_samples,
        global_weight=params.global_weight,
    )


def occupancy_config(params: Ch5Ea3dParams) -> OccupancyConfig:
    """The occupancy networks, seeded by ``seed``; the architecture keeps the library's."""
    from semstruct.methods.ea3d.masks import OccupancyConfig

    return OccupancyConfig(seed=params.seed)


def dmtet_config(params: Ch5Ea3dParams) -> DMTetConfig:
    """The dual DMTets: a ``dmtet_resolution`` grid, seeded by ``seed``."""
    from semstruct.nn.dmtet import DMTetConfig

    return DMTetConfig(grid_resolution=params.dmtet_resolution, seed=params.seed)


def distill_settings(params: Ch5Ea3dParams) -> DistillSettings:
    """The DMTet distillation: ``distill_iterations`` steps of ``distill_views`` views, ``seed``."""
    from semstruct.methods.ea3d.distill import DistillSettings

    return DistillSettings(iterations=params.distill_iterations, views_per_step=params.distill_views, seed=params.seed)


def clip_config(params: Ch5Ea3dParams) -> ClipConfig:
    """The in-domain CLIP of the edit scores: a ``clip_text_dim`` text tower, ``clip_epochs``, ``seed``."""
    from semstruct.nn.contrastive_clip import ClipConfig

    return ClipConfig(text_dim=params.clip_text_dim, epochs=params.clip_epochs, seed=params.seed)


def sds_settings(params: Ch5Ea3dParams, prior_size: int) -> SDSSettings:
    """SDS of the content edits and baselines: ``sds_iterations`` steps of ``sds_batch`` views at ``sds_lr``,
    ``sds_samples`` per ray, renders ``prior_size`` square (the size Chapter 4's prior was trained at), ``seed``."""
    from semstruct.methods.orientdream.text_to_3d import SDSSettings

    return SDSSettings(
        iterations=params.sds_iterations,
        batch=params.sds_batch,
        lr=params.sds_lr,
        width=prior_size,
        height=prior_size,
        n_samples=params.sds_samples,
        seed=params.seed,
    )


def composite_views(
    params: Ch5Ea3dParams, n_objects: int, n_views: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, list[list[str]], list[str]]:
    """Views (``view_size`` square) of composites cycling through every (support, item) pair, every fourth leaf with a
    second item: ``(images, part ids, part nouns per view, caption per view)``."""
    import numpy as np

    from semstruct.data.synth.composite_objects import SUPPORT_ITEMS, make_composite, render_composite_views
    from semstruct.render.object_views import sample_orbit
    from semstruct.render.raycast import default_intrinsics

    pairs = [(support, item) for support, items in SUPPORT_ITEMS.items() for item in items]
    K = default_intrinsics(params.view_size, params.view_size)
    images, parts, nouns, captions = [], [], [], []
    for i in range(n_objects):
        support, item = pairs[i % len(pairs)]
        items = [item]
        if support == "leaf" and i % 4 == 0:
            items.append(str(rng.choice([x for x in SUPPORT_ITEMS["leaf"] if x != item])))
        c = make_composite(support, items, rng)
        poses, _, _ = sample_orbit(rng, n_views)
        im, pid = render_composite_views(c.obj, poses, K, params.view_size, params.view_size)
        images.append(im)
        parts.append(pid)
        nouns += [c.obj.part_names] * n_views
        captions += [c.caption] * n_views
    return np.concatenate(images), np.concatenate(parts), nouns, captions
