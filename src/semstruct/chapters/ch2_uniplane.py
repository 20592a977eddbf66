"""Chapter 2 UniPlane: the parameter schema of ``notebooks/ch2_uniplane.ipynb`` and the builders of its settings."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field

from semstruct.chapters.real_scene_params import RealSceneDir
from semstruct.chapters.schema import ChapterParams, ExistingFile, Probability, Seeds

if TYPE_CHECKING:
    from semstruct.methods.uniplane.comparison import InferenceSettings
    from semstruct.methods.uniplane.network import UniPlaneConfig
    from semstruct.methods.uniplane.training import UniPlaneTrainSettings

__all__ = ["MODEL_VARIANTS", "Ch2UniplaneParams", "inference_settings", "model_variants", "uniplane_config", "uniplane_train_settings"]

#: Table 2.3's four networks: name -> (use_queries, use_std).
MODEL_VARIANTS = {
    "planarrecon": (False, False),
    "planarrecon_std": (False, True),
    "uniplane_nostd": (True, False),
    "uniplane": (True, True),
}


class Ch2UniplaneParams(ChapterParams):
    """Chapter 2: UniPlane against PlanarRecon-style, volume + Seq-RANSAC and depth + PEAC baselines."""

    n_train_rooms: int = Field(24, ge=1, description="rooms whose fragments train the four networks")
    n_val_rooms: int = Field(12, ge=1, description="rooms in each of the two validation sets")
    max_fragments: int = Field(4, ge=1, description="9-keyframe fragments kept per room (in walk order)")
    width: int = Field(80, ge=16, le=1280, description="image width in pixels (ScanNet: 640)")
    height: int = Field(60, ge=12, le=960, description="image height in pixels (ScanNet: 480)")
    voxel_size: float = Field(0.16, gt=0.0, description="voxel edge in metres (paper: 0.04)")
    label_cutoff: float = Field(0.32, gt=0.0, description="voxel-to-plane label distance cut-off, metres (PlanarRecon: 0.36)")
    val_b_shape: Literal["rect", "l_shaped"] | None = Field("l_shaped", description="room shape of validation set B (None draws)")
    val_b_furniture: int | None = Field(7, ge=0, description="furniture items tried in set B rooms (None draws 3-7)")
    alpha: float = Field(0.5, gt=0.0, description="MnasNet width multiplier")
    feature_channels: int = Field(16, ge=1, description="image feature channels unprojected into the volume")
    trunk_width: int = Field(32, ge=4, multiple_of=4, description="3D trunk channels")
    trunk_layers: int = Field(3, ge=1)
    embed_dim: int = Field(32, ge=4, description="voxel/plane embedding width of the masks")
    n_queries: int = Field(48, ge=1, description="detection queries N (paper: 100)")
    decoder_layers: int = Field(2, ge=1)
    epochs: int = Field(12, ge=1)
    lr: float = Field(2e-3, gt=0.0)
    seeds: Seeds = 2
    mnasnet_weights: ExistingFile | None = Field(None, description="local torchvision MnasNet state dict to start the 2D backbone from")
    occupancy_threshold: Probability = 0.5
    class_threshold: Probability = 0.5
    mask_threshold: Probability = 0.5
    plane_params: Literal["query", "voxels", "fit"] = Field("query", description="UniPlane plane parameters: per-plane MLP, mean of per-voxel heads, or mask fit")
    ransac_threshold: float = Field(0.25, gt=0.0, description="Seq-RANSAC inlier distance, metres (PlanarRecon: 0.25)")
    sweep_depths: int = Field(48, ge=2, description="depth hypotheses of the plane-sweep stereo")
    texture_rooms: int = Field(2, ge=0, description="validation rooms per set whose UniPlane planes get textures")
    texture_steps: int = Field(60, ge=1, description="Adam steps of the rendering-loss refinement")
    texture_resolution: int = Field(64, ge=4, description="texels per side of each plane chart")
    geometry_threshold: float = Field(0.08, gt=0.0, description="distance for Prec/Recall/F-score, metres (paper: 0.05 at 4 cm voxels)")
    real_scenes: list[RealSceneDir] = Field(default_factory=list, description="folders of real RGB-D scenes (any layout `semstruct planes` reads) for the real-scene section; default none")
    real_frames: str = Field("::1", pattern=r"^-?[0-9]*:-?[0-9]*(:-?[0-9]*)?$", description="START:STOP:STEP slice of each real scene's frames")
    real_width: int = Field(160, ge=16, description="working image width of the real scenes (pixels)")


# Builders: the one place where a Chapter 2 parameter becomes a setting of the library.
# The library's settings classes carry no default for these fields. The method imports
# sit inside the builders so that validating parameters (config, the CLIs) loads no torch.


def inference_settings(params: Ch2UniplaneParams) -> InferenceSettings:
    """Inference shared by Table 2.3's rows: ``occupancy_threshold``, ``class_threshold``, ``mask_threshold``,
    Seq-RANSAC's ``ransac_threshold``, the plane sweep's ``sweep_depths`` and UniPlane's ``plane_params``."""
    from semstruct.methods.uniplane.comparison import InferenceSettings

    return InferenceSettings(
        occupancy_threshold=params.occupancy_threshold,
        class_threshold=params.class_threshold,
        mask_threshold=params.mask_threshold,
        ransac_threshold=params.ransac_threshold,
        sweep_depths=params.sweep_depths,
        plane_params=params.plane_params,
    )


def uniplane_config(params: Ch2UniplaneParams) -> UniPlaneConfig:
    """UniPlane's architecture (with queries and feature std): MnasNet ``alpha``, ``feature_channels``, the 3D trunk
    (``trunk_width``, ``trunk_layers``), ``embed_dim``, ``n_queries`` and ``decoder_layers``; attention heads keep the library's."""
    from semstruct.methods.uniplane.network import UniPlaneConfig

    return UniPlaneConfig(
        alpha=params.alpha,
        feature_channels=params.feature_channels,
        width=params.trunk_width,
        trunk_layers=params.trunk_layers,
        embed_dim=params.embed_dim,
        n_queries=params.n_queries,
        decoder_layers=params.decoder_layers,
    )


def model_variants(params: Ch2UniplaneParams) -> dict[str, UniPlaneConfig]:
    """Table 2.3's networks (:data:`MODEL_VARIANTS`), each :func:`uniplane_config` with or without queries and std."""
    from dataclasses import replace

    config = uniplane_config(params)
    return {name: replace(config, use_queries=queries, use_std=std) for name, (queries, std) in MODEL_VARIANTS.items()}


def uniplane_train_settings(params: Ch2UniplaneParams, config: UniPlaneConfig) -> UniPlaneTrainSettings:
    """Training of one network ``config``: ``epochs`` of Adam at ``lr``, the 2D backbone from ``mnasnet_weights``
    (``None``: from scratch); the loss weights and mask targets keep the library's."""
    from semstruct.methods.uniplane.training import UniPlaneTrainSettings

    return UniPlaneTrainSettings(config=config, epochs=params.epochs, lr=params.lr, backbone_weights=params.mnasnet_weights)

