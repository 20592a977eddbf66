"""Chapter 2 UniPlane: the parameter schema of ``notebooks/ch2_uniplane.ipynb``."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from semstruct.chapters.schema import ChapterParams, ExistingFile, Probability


class Ch2UniplaneParams(ChapterParams):
    """Chapter 2: UniPlane against PlanarRecon-style, volume + Seq-RANSAC and depth + PEAC baselines."""

    n_train_rooms: int = Field(24, ge=1, description="rooms whose fragments train the four networks")
    n_val_rooms: int = Field(8, ge=1, description="rooms in each of the two validation sets")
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
