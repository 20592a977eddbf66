"""The chapters of the workspace: notebook, output folder and parameter schema of each.

Adding a chapter means adding its parameter model and one :class:`Chapter` entry here, its
notebook under ``notebooks/``, its section in ``params.yaml`` and its stage in ``dvc.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Probability = Annotated[float, Field(ge=0.0, le=1.0)]


class ChapterParams(BaseModel):
    """Common base: unknown keys are errors, every chapter has a seed."""

    model_config = ConfigDict(extra="forbid", strict=True)

    seed: int = Field(0, ge=0, description="seed of every random draw in the chapter")


CORRUPTION_NAMES = (
    "delete_vertex",
    "split_and_perturb_edges",
    "split_and_drop_pieces",
    "split_edges",
    "remove_fraction",
    "add_wrong_edges",
    "duplicate_vertices",
    "move_vertices",
)


class Ch7WireframesParams(ChapterParams):
    """§7.2: wireframe metrics, their properties and their alignment with (simulated) raters."""

    n_buildings: int = Field(40, ge=2, description="ground-truth buildings in the corrupted pool (Pool 3)")
    corruptions: list[Literal[CORRUPTION_NAMES]] = Field(  # type: ignore[valid-type]
        default_factory=lambda: list(CORRUPTION_NAMES), min_length=1
    )
    severities: list[Probability] = Field(default_factory=lambda: [0.25, 0.5, 1.0], min_length=1)
    property_trials: int = Field(40, ge=1, description="random buildings per metric-property test")
    smoothness_steps: int = Field(10, ge=3, description="increments of one vertex move in the smoothness test")
    smoothness_step: float = Field(0.05, gt=0.0, le=1.0, description="metres per smoothness increment")
    vert_thresh: float = Field(0.5, gt=0.0, description="corner match threshold, metres (HSS: 0.5)")
    edge_thresh: float = Field(0.5, gt=0.0, description="edge Hausdorff match threshold, metres")
    iou_radius: float = Field(0.5, gt=0.0, description="cylinder radius of edge IoU, metres (HSS: 0.5)")
    sample_spacing: float = Field(0.25, gt=0.0, description="spacing of points sampled along edges, metres")
    iou_method: Literal["points", "voxel", "mesh"] = "points"
    mixed_per_building: int = Field(6, ge=0, description="items per building chaining several corruptions")
    n_raters: int = Field(12, ge=2, description="simulated raters (the expert panel is not available)")
    triplets_per_rater: int = Field(300, ge=1)
    rater_noise: float = Field(
        0.05, ge=0.0, description="std of a rater's perception noise, as a fraction of the rebuild effort"
    )
    rater_bias: float = Field(0.3, ge=0.0, description="std of a rater's relative weight on each kind of correction")
    effort_vertex: float = Field(1.0, gt=0.0, description="correction cost of placing a vertex (the unit)")
    effort_edge: float = Field(0.5, ge=0.0, description="cost of drawing or deleting an edge")
    effort_split_vertex: float = Field(0.1, ge=0.0, description="cost of an extra collinear vertex")
    effort_duplicate: float = Field(0.5, ge=0.0, description="cost of merging a duplicated vertex")
    effort_per_metre: float = Field(1.0, ge=0.0, description="cost per metre of dragging a misplaced vertex")
    bt_reg: float = Field(0.01, ge=0.0, description="λ of Eq. (7.11)")
    rankings_csv: str | None = Field(None, description="real triplet rankings (rater,item_a,item_b,item_c,ranking)")
    wireframes_dir: str | None = Field(
        None, description="the ranked wireframes: <dir>/<building>/gt.obj and <dir>/<building>/<name>.obj"
    )

    @field_validator("rankings_csv")
    @classmethod
    def _csv_exists(cls, value: str | None) -> str | None:
        if value is not None and not Path(value).is_file():
            raise ValueError(f"file not found: {value}")
        return value

    @field_validator("wireframes_dir")
    @classmethod
    def _dir_exists(cls, value: str | None) -> str | None:
        if value is not None and not Path(value).is_dir():
            raise ValueError(f"folder not found: {value}")
        return value

    @model_validator(mode="after")
    def _wireframes_need_rankings(self) -> Ch7WireframesParams:
        if self.wireframes_dir is not None and self.rankings_csv is None:
            raise ValueError("wireframes_dir is set without rankings_csv: real wireframes need their real rankings")
        return self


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


@dataclass(frozen=True)
class Chapter:
    """One chapter: its notebook, the schema of its ``params.yaml`` section and its run-time budgets.

    ``budget_seconds`` maps a profile to the wall time the chapter must finish in on a
    2-core CPU (checked by ``benchmarks/bench_chapters.py``, not by the tests).
    """

    name: str
    title: str
    notebook: str
    params_model: type[ChapterParams]
    budget_seconds: dict[str, float]


CHAPTERS: dict[str, Chapter] = {
    chapter.name: chapter
    for chapter in (
        Chapter(
            name="ch7_wireframes",
            title="§7.2 Aligning automated metrics with human experts for structured reconstruction",
            notebook="notebooks/ch7_wireframes.ipynb",
            params_model=Ch7WireframesParams,
            budget_seconds={"smoke": 60.0, "default": 180.0},
        ),
        Chapter(
            name="ch7_omniplane",
            title="§7.1 OminiPlane: reconstructing planes from single view, sparse view and monocular video",
            notebook="notebooks/ch7_omniplane.ipynb",
            params_model=Ch7OminiplaneParams,
            budget_seconds={"smoke": 60.0, "default": 480.0},
        ),
    )
}
