"""The chapters of the workspace: notebook, output folder and parameter schema of each.

Adding a chapter means adding its parameter model and one :class:`Chapter` entry here, its
notebook under ``notebooks/``, its section in ``params.yaml`` and its stage in ``dvc.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from semstruct.data.synth.composite_objects import parse_composite_spec

Probability = Annotated[float, Field(ge=0.0, le=1.0)]


def _resolve(value: str, info: ValidationInfo) -> Path:
    """``value`` as the notebooks see it: a relative path is taken from the repository root.

    The root comes from the validation context (``{"root": ...}``, given by
    :mod:`semstruct.config`); without one it is the working directory.
    """
    path = Path(value)
    root = (info.context or {}).get("root")
    return path if path.is_absolute() or root is None else Path(root) / path


def _where(value: str, path: Path) -> str:
    return value if str(path) == value else f"{value} (looked for {path})"


def _existing_file(value: str, info: ValidationInfo) -> str:
    path = _resolve(value, info)
    if not path.is_file():
        raise ValueError(f"file not found: {_where(value, path)}")
    return value


def _existing_dir(value: str, info: ValidationInfo) -> str:
    path = _resolve(value, info)
    if not path.is_dir():
        raise ValueError(f"folder not found: {_where(value, path)}")
    return value


ExistingFile = Annotated[str, AfterValidator(_existing_file)]
ExistingDir = Annotated[str, AfterValidator(_existing_dir)]


class ChapterParams(BaseModel):
    """Common base: unknown keys are errors, every float is finite, every chapter has a seed.

    ``allow_inf_nan=False`` applies to every float field of every chapter, in lists and
    mappings too: no parameter documents infinity or NaN as a value.
    """

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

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
    rankings_csv: ExistingFile | None = Field(None, description="real triplet rankings (rater,item_a,item_b,item_c,ranking)")
    wireframes_dir: ExistingDir | None = Field(
        None, description="the ranked wireframes: <dir>/<building>/gt.obj and <dir>/<building>/<name>.obj"
    )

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


FITTER_PARAMETERS = ("n_min", "epsilon", "epsilon_cluster", "tau_n", "p_hat")


class Ch3PlanarnerfParams(ChapterParams):
    """Chapter 3: PlanarNeRF-S/-SS online on Chapter 2's validation rooms, its ablations and two scenes from other layouts."""

    ch2_dir: str = Field("reports/ch2_uniplane", description="finished Chapter 2 run whose rooms and networks are reused")
    n_rooms: int = Field(3, ge=1, description="rooms of each Chapter 2 validation set (Tables 3.1-3.2)")
    iterations_per_frame: int = Field(5, ge=1, description="mapping iterations per frame (Co-SLAM: 10)")
    first_frame_iterations: int = Field(20, ge=1, description="mapping iterations on the first frame (Co-SLAM: 500)")
    rays: int = Field(768, ge=16, description="M, rays sampled per iteration (paper: 768)")
    n_samples: int = Field(16, ge=2, description="uniform samples per ray, plus 11 around the depth (Co-SLAM Replica: 32)")
    keyframe_every: int = Field(5, ge=1)
    lr: float = Field(0.01, gt=0.0)
    trunc: float = Field(0.1, gt=0.0, description="SDF truncation, metres (Co-SLAM: 0.1)")
    n_planes: int = Field(48, ge=2, description="C, plane classes of the plane MLP")
    mesh_resolution: int = Field(96, ge=16, description="marching-cubes samples along the longest side of the scene box")
    similarity: Literal["raw", "corrected", "points_to_plane"] = Field("points_to_plane", description="memory-bank similarity (Eq. 3.8 default)")
    tau_dist: float = Field(0.1, gt=0.0, description="memory-bank match threshold (paper: 0.1)")
    psi: float = Field(0.999, gt=0.0, le=1.0, description="EMA coefficient of Eq. 3.9 (paper: 0.999)")
    n_min: int = Field(1, ge=1, description="fitter: minimum points of a plane (paper: 1)")
    epsilon: float = Field(0.02, gt=0.0, description="fitter: inlier distance, metres (paper: 0.02)")
    epsilon_cluster: float = Field(1.0, gt=0.0, description="fitter: connectivity distance, metres (paper: 1)")
    tau_n: Probability = Field(0.7, description="fitter: minimum normal |cos| (paper: 0.7)")
    p_hat: float = Field(0.3, gt=0.0, lt=1.0, description="fitter: probability of missing the largest plane (paper: 0.3)")
    block_plane_gradients: bool = True
    tracking: bool = Field(False, description="track poses in every run (default: GT poses; the Replica scene is always tracked)")
    tracking_iterations: int = Field(20, ge=1, description="pose steps per frame (Co-SLAM: 10 at ~1 cm/frame; our walks move ~3 cm/frame)")
    tracking_lr: float = Field(0.003, gt=0.0, description="Adam step of rotation and translation (Co-SLAM: 0.001)")
    ablation_rooms: int = Field(1, ge=1, description="rooms of set A the ablations run on")
    ablation_fragments: int = Field(2, ge=1, description="first 9-keyframe fragments of each ablation room used")
    ablation_similarities: list[Literal["raw", "corrected", "points_to_plane"]] = Field(default_factory=lambda: ["raw", "corrected", "points_to_plane"])
    ablation_tau_dist: list[Annotated[float, Field(gt=0.0)]] = Field(default_factory=lambda: [0.01, 0.1, 0.2, 0.3, 0.5, 0.7])
    ablation_psi: list[Annotated[float, Field(gt=0.0, le=1.0)]] = Field(default_factory=lambda: [0.6, 0.7, 0.8, 0.9, 0.99, 0.999])
    ablation_rays: list[Annotated[int, Field(ge=16)]] = Field(default_factory=lambda: [256, 512, 768, 1024, 2048, 4096])
    ablation_fitter: dict[str, list[int | float]] = Field(
        default_factory=lambda: {"n_min": [1, 10], "epsilon": [0.01, 0.05], "epsilon_cluster": [0.25, 2.0], "tau_n": [0.5, 0.9], "p_hat": [0.1, 0.6]},
        description="fitter parameter -> values tried besides the chapter's (Fig. 3.8)",
    )
    extra_frames: int = Field(40, ge=2, description="frames of each Replica / Neural RGB-D layout scene (Fig. 3.7)")
    extra_width: int = Field(96, ge=16, description="image width of those scenes")
    extra_height: int = Field(72, ge=12, description="image height of those scenes")
    progress_steps: int = Field(4, ge=1, description="time steps shown per scene in Fig. 3.1")

    @field_validator("ablation_fitter")
    @classmethod
    def _fitter_keys(cls, value: dict[str, list[int | float]]) -> dict[str, list[int | float]]:
        unknown = set(value) - set(FITTER_PARAMETERS)
        if unknown:
            raise ValueError(f"unknown fitter parameters {sorted(unknown)}; allowed: {list(FITTER_PARAMETERS)}")
        return value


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


class Ch6CutsParams(ChapterParams):
    """Chapter 6: learning where to cut from (simulated) edited videos."""

    n_videos: int = Field(48, ge=4, description="edited videos in the corpus (80/20 train/test by video)")
    takes_per_video: int = Field(3, ge=1, description="raw takes the editor cuts each video from")
    take_seconds: float = Field(40.0, ge=10.0, description="length of a raw take, seconds")
    fps: float = Field(16.0, gt=8.0, le=60.0, description="frame rate of the footage (> 8 so TA can resample)")
    size: int = Field(32, ge=16, le=224, description="frame side in pixels (paper: 112)")
    actor_scale: float = Field(1.8, gt=0.0, description="actor height multiplier (closer shots)")
    clip_seconds: list[Annotated[float, Field(gt=0.0)]] = Field(
        default_factory=lambda: [4.0, 10.0], min_length=2, max_length=2, description="shot length range of the editor"
    )
    n_clips: list[Annotated[int, Field(ge=2)]] = Field(
        default_factory=lambda: [4, 6], min_length=2, max_length=2, description="shots per edited video"
    )
    editor_noise: Probability = Field(0.1, description="share of the editor's boundaries placed at random")
    test_fraction: float = Field(0.2, gt=0.0, lt=1.0, description="videos held out for testing")
    val_fraction: float = Field(0.3, gt=0.0, lt=1.0, description="training videos used for early stopping")
    negatives_per_cut: float = Field(1.0, gt=0.0, description="negative clips per detected cut")
    negative_distance_s: float = Field(2.0, ge=0.0, description="negatives keep this far from cuts (N of §6.4.1)")
    soft_per_cut: int = Field(1, ge=0, le=3, description="soft-labelled neighbours (0.5/0.25/0.125) per cut")
    flow_method: Literal["farneback", "dis"] = "farneback"
    width: float = Field(0.25, gt=0.0, le=1.0, description="R3D-18 width multiplier (paper: 1)")
    epochs: int = Field(8, ge=1)
    patience: int = Field(3, ge=1, description="early stopping patience (§6.4.3)")
    batch_size: int = Field(16, ge=2)
    lr: float = Field(0.01, gt=0.0, description="SGD learning rate (paper: 0.1)")
    momentum: float = Field(0.9, ge=0.0, lt=1.0)
    temperature: float = Field(0.07, gt=0.0, description="τ of Eq. (6.1)")
    projection_dim: int = Field(64, ge=2, description="width of the contrastive projection head")
    curriculum: list[Annotated[int, Field(ge=1)]] = Field(
        default_factory=lambda: [1, 2, 4], max_length=3, description="epochs at which Fig. 6.3's sampling gets harder"
    )
    n_raw_takes: int = Field(6, ge=1, description="held-out raw takes for the agreement study (§6.5.3)")
    peak: Probability = Field(0.9, description="a predicted peak is a local maximum above this")
    valley: Probability = Field(0.1, description="a predicted valley is a local minimum below this")
    n_pairs: int = Field(20, ge=1, description="pairs per task and raw take")
    stride: int = Field(2, ge=1, description="score every n-th window of a curve")
    min_gap_s: float = Field(1.0, ge=0.0, description="minimum gap between suggested cut points, seconds")

    @field_validator("curriculum")
    @classmethod
    def _increasing(cls, v: list[int]) -> list[int]:
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError("must be strictly increasing epochs")
        return v

    @model_validator(mode="after")
    def _ordered_ranges(self) -> Ch6CutsParams:
        if self.clip_seconds[0] > self.clip_seconds[1]:
            raise ValueError(f"clip_seconds must be [shortest, longest], got {self.clip_seconds}")
        if self.n_clips[0] > self.n_clips[1]:
            raise ValueError(f"n_clips must be [fewest, most], got {self.n_clips}")
        if self.clip_seconds[1] * self.n_clips[0] > self.take_seconds * self.takes_per_video:
            raise ValueError("takes are too short for the shots the editor must cut")
        if self.valley >= self.peak:
            raise ValueError(f"valley ({self.valley}) must be below peak ({self.peak})")
        return self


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
            name="ch2_uniplane",
            title="Chapter 2 UniPlane: unified plane detection and reconstruction from posed monocular video",
            notebook="notebooks/ch2_uniplane.ipynb",
            params_model=Ch2UniplaneParams,
            budget_seconds={"smoke": 90.0, "default": 900.0},
        ),
        Chapter(
            name="ch3_planarnerf",
            title="Chapter 3 PlanarNeRF: online learning of planar primitives with neural fields",
            notebook="notebooks/ch3_planarnerf.ipynb",
            params_model=Ch3PlanarnerfParams,
            budget_seconds={"smoke": 90.0, "default": 900.0},
        ),
        Chapter(
            name="ch4_orientdream",
            title="Chapter 4 OrientDream: orientation-conditioned diffusion and text-to-3D",
            notebook="notebooks/ch4_orientdream.ipynb",
            params_model=Ch4OrientdreamParams,
            budget_seconds={"smoke": 90.0, "default": 900.0},
        ),
        Chapter(
            name="ch5_ea3d",
            title="Chapter 5 EA3D: edit anything for 3D objects",
            notebook="notebooks/ch5_ea3d.ipynb",
            params_model=Ch5Ea3dParams,
            budget_seconds={"smoke": 90.0, "default": 720.0},
        ),
        Chapter(
            name="ch6_cuts",
            title="Chapter 6 Learning where to cut from edited videos",
            notebook="notebooks/ch6_cuts.ipynb",
            params_model=Ch6CutsParams,
            budget_seconds={"smoke": 90.0, "default": 720.0},
        ),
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
