"""UniPlane (Chapter 2): unified plane detection, reconstruction and tracking with queries, its baselines and the Tables 2.1–2.4 comparison.

Modules:

* :mod:`~semstruct.methods.uniplane.artifacts` — Chapter 2's outputs as inputs of Chapter 3: its trained networks, its parameters, its validation rooms.
* :mod:`~semstruct.methods.uniplane.baselines` — The baselines of Table 2.1 (§2.4) as pipelines over a room's fragments.
* :mod:`~semstruct.methods.uniplane.comparison` — Every row of Tables 2.1–2.4 as one reconstruction function over a room's fragments, timed and scored.
* :mod:`~semstruct.methods.uniplane.evaluation` — Scoring a scene's planes against its ground truth (§2.4.2–2.4.4, Tables 2.1–2.4).
* :mod:`~semstruct.methods.uniplane.feature_volume` — Feature volume construction (§2.3.1, Fig. 2.2): back-project 2D features into a voxel grid.
* :mod:`~semstruct.methods.uniplane.loss` — UniPlane losses: MaskFormer's mask classification loss (Eq. 2.1) and the per-voxel losses.
* :mod:`~semstruct.methods.uniplane.network` — UniPlane network (§2.3, Fig. 2.3): images → feature volume → per-voxel and per-query predictions.
* :mod:`~semstruct.methods.uniplane.plots` — Figures 2.1 and 2.4: planes coloured by instance and normal-error heat maps, seen from above a room.
* :mod:`~semstruct.methods.uniplane.recording` — Rerun view of Chapter 2: per validation room, its fragments on a ``frame`` timeline and every method's planes.
* :mod:`~semstruct.methods.uniplane.texture` — Rendering-loss refinement of textured planes (UniPlane, §2.1, §2.4.3, Fig. 2.1).
* :mod:`~semstruct.methods.uniplane.tracking` — UniPlane inference: fragment prediction (§2.3.2) and query tracking over a scene (§2.3.3).
* :mod:`~semstruct.methods.uniplane.training` — Training of UniPlane (§2.3): per-voxel losses, Eq. (2.1) and TrackFormer-style track queries.

The names below are the package's public API (``from semstruct.methods.uniplane import …``),
each loaded from its module on first use.
"""

from semstruct.core.lazy_api import lazy_api

__getattr__, __dir__, __all__ = lazy_api(
    __name__,
    {
        "ChapterModels": "comparison",
        "FragmentPrediction": "tracking",
        "FragmentTargets": "loss",
        "InferenceSettings": "comparison",
        "METHODS": "comparison",
        "NO_OBJECT_WEIGHT": "loss",
        "QueryOutput": "network",
        "UniPlaneConfig": "network",
        "UniPlaneNet": "network",
        "UniPlaneTrainSettings": "training",
        "VoxelOutput": "network",
        "aligned_labels": "plots",
        "assign_voxels": "tracking",
        "error_image": "plots",
        "evaluate_scene": "evaluation",
        "fragment_loss": "training",
        "fragment_targets": "loss",
        "hungarian_match": "loss",
        "local_planes": "network",
        "log_fragment_occupancy": "recording",
        "log_method_planes": "recording",
        "log_room": "recording",
        "mask_classification_loss": "loss",
        "mask_plane_parameters": "tracking",
        "matching_cost": "loss",
        "merge_tracked": "tracking",
        "normal_errors": "evaluation",
        "overview_camera": "plots",
        "photometric_error": "texture",
        "plane_image": "plots",
        "plot_plane_panels": "plots",
        "predict_fragment": "tracking",
        "query_track": "tracking",
        "read_chapter2": "artifacts",
        "refine_textures": "texture",
        "run_methods": "comparison",
        "textured_scene_mesh": "texture",
        "track_match": "loss",
        "train_uniplane": "training",
        "voxel_losses": "loss",
        "world_planes": "network",
    },
)
