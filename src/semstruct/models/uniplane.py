"""UniPlane (Chapter 2): unified plane detection, reconstruction and tracking with queries.

Public API, split over

* :mod:`~semstruct.models.uniplane_net` — :class:`UniPlaneNet` and its config (§2.3.1, §2.3.2),
* :mod:`~semstruct.models.uniplane_loss` — Hungarian matching and Eq. (2.1),
* :mod:`~semstruct.models.uniplane_train` — :func:`train_uniplane` (with TrackFormer-style track queries),
* :mod:`~semstruct.models.uniplane_tracking` — :func:`predict_fragment` and :func:`query_track` (§2.3.3).
"""

from semstruct.models.uniplane_loss import (
    NO_OBJECT_WEIGHT,
    FragmentTargets,
    fragment_targets,
    hungarian_match,
    mask_classification_loss,
    matching_cost,
    track_match,
    voxel_losses,
)
from semstruct.models.uniplane_net import QueryOutput, UniPlaneConfig, UniPlaneNet, VoxelOutput, local_planes, world_planes
from semstruct.models.uniplane_tracking import FragmentPrediction, assign_voxels, mask_plane_parameters, merge_tracked, predict_fragment, query_track
from semstruct.models.uniplane_train import UniPlaneTrainSettings, fragment_loss, train_uniplane

__all__ = [
    "NO_OBJECT_WEIGHT",
    "FragmentPrediction",
    "FragmentTargets",
    "QueryOutput",
    "UniPlaneConfig",
    "UniPlaneNet",
    "UniPlaneTrainSettings",
    "VoxelOutput",
    "assign_voxels",
    "fragment_loss",
    "fragment_targets",
    "hungarian_match",
    "local_planes",
    "mask_classification_loss",
    "mask_plane_parameters",
    "matching_cost",
    "merge_tracked",
    "predict_fragment",
    "query_track",
    "track_match",
    "train_uniplane",
    "voxel_losses",
    "world_planes",
]
