"""§7.2 wireframe metrics: the parameter schema of ``notebooks/ch7_wireframes.ipynb`` and the builders of its settings."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field, model_validator

from semstruct.chapters.schema import ChapterParams, ExistingDir, ExistingFile, Probability

if TYPE_CHECKING:
    from semstruct.methods.wireframes.properties import PropertySettings

__all__ = ["CORRUPTION_NAMES", "Ch7WireframesParams", "property_settings"]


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
    rankings_csv: ExistingFile | None = Field(None, description="real triplet rankings (rater,item_a,item_b,item_c,ranking)")
    wireframes_dir: ExistingDir | None = Field(
        None, description="the ranked wireframes: <dir>/<building>/gt.obj and <dir>/<building>/<name>.obj"
    )

    @model_validator(mode="after")
    def _wireframes_need_rankings(self) -> Ch7WireframesParams:
        if self.wireframes_dir is not None and self.rankings_csv is None:
            raise ValueError("wireframes_dir is set without rankings_csv: real wireframes need their real rankings")
        return self


# Builders: the one place where a §7.2 parameter becomes a setting of the library.
# The library's settings classes carry no default for these fields. The method imports
# sit inside the builders so that validating parameters (config, the CLIs) loads no torch.


def property_settings(params: Ch7WireframesParams) -> PropertySettings:
    """The smoothness path of §7.2.2's property tests: ``smoothness_steps`` increments of ``smoothness_step`` metres;
    the monotonicity steps keep the library's."""
    from semstruct.methods.wireframes.properties import PropertySettings

    return PropertySettings(smoothness_steps=params.smoothness_steps, smoothness_step=params.smoothness_step)
