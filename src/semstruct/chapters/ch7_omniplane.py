"""§7.1 OminiPlane: the parameter schema of ``notebooks/ch7_omniplane.ipynb``, the builders of its settings and its evaluation loop."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import Field

from semstruct.chapters.real_scene_params import RealSceneDir
from semstruct.chapters.schema import ChapterParams

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

    from semstruct.methods.ominiplane.evaluation import PlaneEvalSettings
    from semstruct.methods.ominiplane.model import RansacSettings, TrainSettings

__all__ = [
    "Ch7OminiplaneParams",
    "ablation_row",
    "baseline_predictor",
    "evaluate",
    "observe",
    "ominiplane_predictor",
    "plane_eval_settings",
    "ransac_settings",
    "setups",
    "train_settings",
]

#: ``(cloud, rng) -> (planes (K, 4), labels (N,))``.
Predictor = Callable[[Any, "np.random.Generator"], tuple[Any, Any]]


class Ch7OminiplaneParams(ChapterParams):
    """§7.1: OminiPlane on procedural rooms: single view, sparse views, monocular video."""

    n_train_scenes: int = Field(32, ge=1, description="rooms whose views train the detection queries")
    n_test_scenes: int = Field(24, ge=1, description="held-out rooms every setup is evaluated on")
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
    real_scenes: list[RealSceneDir] = Field(default_factory=list, description="folders of real RGB-D scenes (any layout `semstruct planes` reads) for the real-scene section; default none")
    real_frames: str = Field("::1", pattern=r"^-?[0-9]*:-?[0-9]*(:-?[0-9]*)?$", description="START:STOP:STEP slice of each real scene's frames")
    real_width: int = Field(160, ge=16, description="working image width of the real scenes (pixels)")


# Builders: the one place where a §7.1 parameter becomes a setting of the library.
# The library's settings classes carry no default for these fields. The method imports
# sit inside the builders so that validating parameters (config, the CLIs) loads no torch.


def ransac_settings(params: Ch7OminiplaneParams) -> RansacSettings:
    """Detection-guided RANSAC (Eqs. 7.4–7.6): ε ``ransac_threshold``, ``ransac_iterations``,
    ``class_thresh``, ``mask_thresh`` and ``min_plane_points``; the duplicate rule keeps the library's."""
    from semstruct.methods.ominiplane.model import RansacSettings

    return RansacSettings(
        threshold=params.ransac_threshold,
        max_iterations=params.ransac_iterations,
        class_thresh=params.class_thresh,
        mask_thresh=params.mask_thresh,
        min_points=params.min_plane_points,
    )


def plane_eval_settings(params: Ch7OminiplaneParams) -> PlaneEvalSettings:
    """The plane-level TP (``iou_thresh``, ``normal_deg``, ``offset_thresh``) and the F-score's ``geometry_threshold``."""
    from semstruct.methods.ominiplane.evaluation import PlaneEvalSettings

    return PlaneEvalSettings(
        iou_thresh=params.iou_thresh,
        normal_deg=params.normal_deg,
        offset=params.offset_thresh,
        geometry_threshold=params.geometry_threshold,
    )


def train_settings(params: Ch7OminiplaneParams, *, use_normals: bool = True) -> TrainSettings:
    """Training of the detection queries: ``epochs``, ``lr``, ``n_queries``, ``query_width``, planes of at least
    ``min_plane_points``; ``use_normals=False`` is the "without normals" ablation."""
    from semstruct.methods.ominiplane.model import TrainSettings

    return TrainSettings(
        epochs=params.epochs,
        lr=params.lr,
        min_points=params.min_plane_points,
        n_queries=params.n_queries,
        width=params.query_width,
        use_normals=use_normals,
    )


def setups(params: Ch7OminiplaneParams) -> list[tuple[str, str, int]]:
    """§7.1.2's setups as ``(name, kind, n_views)``: single view, each of ``sparse_views``, monocular video."""
    return [("single view", "single", 1)] + [(f"sparse view ({k})", "sparse", k) for k in params.sparse_views] + [("monocular video", "video", 0)]


def observe(params: Ch7OminiplaneParams, views_list: Sequence[Any], rng: np.random.Generator, strength: float | None = None) -> list[dict]:
    """Every room in every setup through the prior (depth errors ×``strength``, default ``prior_strength``):
    :func:`~semstruct.data.synth.plane_views.observe_setups` with ``pixel_stride``, ``max_points``, ``video_keyframes``."""
    from semstruct.data.synth.geometric_prior import DepthErrorModel
    from semstruct.data.synth.plane_views import observe_setups

    return observe_setups(
        list(views_list), setups(params), DepthErrorModel(strength=params.prior_strength if strength is None else strength), rng,
        stride=params.pixel_stride, max_points=params.max_points, video_keyframes=params.video_keyframes,
    )


def ominiplane_predictor(params: Ch7OminiplaneParams, net: Any, n_semantic: int, *, use_normals: bool = True) -> Predictor:
    """``(cloud, rng) -> (planes, labels)`` of a trained query network with the chapter's RANSAC (:func:`ransac_settings`)."""
    from semstruct.methods.ominiplane.model import ominiplane_predict

    settings = ransac_settings(params)
    return lambda cloud, item_rng: ominiplane_predict(net, cloud, n_semantic, item_rng, settings, use_normals=use_normals)


def baseline_predictor(params: Ch7OminiplaneParams) -> Predictor:
    """Sequential RANSAC on the same cloud ("without detection queries") with the chapter's ε, iterations and smallest plane."""
    from semstruct.geometry.ransac import sequential_ransac

    def predict(cloud: Any, item_rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        return sequential_ransac(
            cloud.points, item_rng, threshold=params.ransac_threshold, min_inliers=params.min_plane_points, max_iterations=params.ransac_iterations
        )

    return predict


def evaluate(params: Ch7OminiplaneParams, items: Sequence[dict], gt_planes: Sequence[np.ndarray], predict: Predictor, method: str) -> pd.DataFrame:
    """Table 7.1's rows of one method: every item scored (:func:`plane_eval_settings`, item ``i`` seeded ``(seed, i)``);
    each item keeps its prediction under ``item["pred"][method]``."""
    from semstruct.methods.ominiplane.evaluation import evaluate_items

    table, predictions = evaluate_items(items, gt_planes, predict, params.seed, plane_eval_settings(params))
    for it, prediction in zip(items, predictions):
        it.setdefault("pred", {})[method] = prediction
    return table.assign(method=method)


def ablation_row(params: Ch7OminiplaneParams, name: str, items: Sequence[dict], gt_planes: Sequence[np.ndarray], predict: Predictor) -> dict[str, Any]:
    """One row of the ablation table: ``{"variant": name, **metrics averaged over every item}``."""
    from semstruct.methods.ominiplane.evaluation import evaluate_items

    table, _ = evaluate_items(items, gt_planes, predict, params.seed, plane_eval_settings(params))
    return {"variant": name, **table.drop(columns=["setup", "scene", "planes"]).mean().to_dict()}
