"""Chapter 5 EA3D: the parameter schema of ``notebooks/ch5_ea3d.ipynb``."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from semstruct.chapters.schema import ChapterParams, ExistingFile
from semstruct.data.synth.composite_objects import parse_composite_spec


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
    clip_objects: int = Field(160, ge=4, description="composites the in-domain CLIP trains on")
    clip_epochs: int = Field(8, ge=1)

    @field_validator("scenes")
    @classmethod
    def _scenes_exist(cls, value: list[str]) -> list[str]:
        for spec in value:
            parse_composite_spec(spec)
        return value
