"""§7.1 OminiPlane: the parameter schema of ``notebooks/ch7_omniplane.ipynb``."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from semstruct.chapters.schema import ChapterParams


class Ch7OminiplaneParams(ChapterParams):
    """§7.1: OminiPlane on procedural rooms: single view, sparse views, monocular video."""

    n_train_scenes: int = Field(32, ge=1, description="rooms whose views train the detection queries")
    n_test_scenes: int = Field(6, ge=1, description="held-out rooms every setup is evaluated on")
    frames_per_scene: int = Field(80, ge=10, description="frames of each walkthrough")
    width: int = Field(160, ge=32, le=1920, description="rendered width in pixels (ScanNet: 640)")
    height: int = Field(120, ge=24, le=1440, description="rendered height in pixels (ScanNet: 480)")
    pixel_stride: int = Field(2, ge=1, description="every n-th pixel row and column becomes a point")
    max_points: int = Field(4096, ge=256, description="points kept after aggregation (Eq. 7.2)")
    sparse_views: list[Annotated[int, Field(ge=2)]] = Field(default_factory=lambda: [2, 5], min_length=1)
    video_keyframes: int = Field(20, ge=2, description="keyframes aggregated in the monocular-video setup")
    prior_strength: float = Field(1.0, ge=0.0, description="multiplier of every monocular-depth error")
    depth_noise: float = Field(0.0, ge=0.0, description="sensor depth noise of the renderer (σ = k·depth²)")
    n_queries: int = Field(24, ge=1, description="detection queries N (paper: 100)")
    query_width: int = Field(64, ge=8, description="feature width d of F and W_k")
    epochs: int = Field(20, ge=1)
    lr: float = Field(3e-3, gt=0.0)
    ransac_threshold: float = Field(0.04, gt=0.0, description="inlier threshold ε of Eq. (7.5), metres")
    ransac_iterations: int = Field(200, ge=1)
    class_thresh: float = Field(0.5, ge=0.0, le=1.0)
    mask_thresh: float = Field(0.5, ge=0.0, le=1.0)
    min_plane_points: int = Field(30, ge=3, description="smallest plane, in points")
    iou_thresh: float = Field(0.5, ge=0.0, le=1.0, description="plane-level TP: mask IoU at least")
    normal_deg: float = Field(10.0, gt=0.0, description="plane-level TP: normal error below, degrees")
    offset_thresh: float = Field(0.1, gt=0.0, description="plane-level TP: offset error below, metres")
    geometry_threshold: float = Field(0.05, gt=0.0, description="F-score threshold of the geometry metrics")
    ablation_queries: list[Annotated[int, Field(ge=1)]] = Field(default_factory=lambda: [8, 48])
    ablation_prior_strength: list[Annotated[float, Field(ge=0.0)]] = Field(default_factory=lambda: [0.0, 2.0])
    ablation_no_normals: bool = True
