"""Every row of Tables 2.1–2.4 as one reconstruction function over a room's fragments, timed and scored.

Rows (the dissertation's name → what runs here):

* ``TSDF + Seq-RANSAC`` (NeuralRecon / Atlas + Seq-RANSAC): the PlanarRecon-style network's
  TSDF head, marching cubes, sequential RANSAC on the oriented vertices;
* ``Plane sweep + PEAC`` (ESTDepth + PEAC): plane-sweep stereo depth per keyframe, PEAC
  planes per keyframe, heuristic merge;
* ``PlanarRecon`` / ``PlanarRecon w/ std``: per-voxel plane attributes, mean-shift, the
  released tracking and fusion heuristics (without / with the multi-view std feature);
* ``UniPlane w/o std``, ``UniPlane w/ heuristic tracking``, ``UniPlane``: query detection
  (§2.3.2) with query tracking (§2.3.3), or per-fragment queries merged by the heuristics.

Time and peak memory cover everything after the images are loaded (network, grouping,
tracking) and are reported per keyframe, as Table 2.1 does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from semstruct.core.progress import tqdm

from semstruct.core.resource_usage import measure
from semstruct.methods.planarrecon.tracking import heuristic_track
from semstruct.methods.uniplane import UniPlaneNet, predict_fragment, query_track
from semstruct.methods.uniplane.baselines import depth_peac_planes, planarrecon_planes, plane_sweep_view_depth, tsdf_ransac_planes
from semstruct.methods.uniplane.evaluation import evaluate_scene
from semstruct.types.fragments import FragmentScene
from semstruct.types.plane_set import PlaneSet

__all__ = ["METHODS", "InferenceSettings", "ChapterModels", "reconstruct", "run_methods"]

METHODS = (
    "TSDF + Seq-RANSAC",
    "Plane sweep + PEAC",
    "PlanarRecon",
    "PlanarRecon w/ std",
    "UniPlane w/o std",
    "UniPlane w/ heuristic tracking",
    "UniPlane",
)


@dataclass(frozen=True, kw_only=True)
class InferenceSettings:
    """Thresholds of inference shared by the rows; ``plane_params`` is UniPlane's read-out (see
    :func:`semstruct.methods.uniplane.mask_plane_parameters`).

    Chapter 2's come from :func:`semstruct.chapters.ch2_uniplane.inference_settings`."""

    occupancy_threshold: float
    class_threshold: float
    mask_threshold: float
    ransac_threshold: float
    sweep_depths: int
    plane_params: str


@dataclass(frozen=True)
class ChapterModels:
    """The four trained networks of Table 2.3 (PlanarRecon-style without queries, UniPlane with)."""

    planarrecon: UniPlaneNet
    planarrecon_std: UniPlaneNet
    uniplane_nostd: UniPlaneNet
    uniplane: UniPlaneNet


def _thresholds(s: InferenceSettings) -> dict:
    return {"occupancy_threshold": s.occupancy_threshold, "class_threshold": s.class_threshold, "mask_threshold": s.mask_threshold}


def _predictions(net: UniPlaneNet, room: FragmentScene, s: InferenceSettings) -> list:
    plane_params = s.plane_params if net.config.use_queries else "query"
    return [predict_fragment(net, f, **_thresholds(s), plane_params=plane_params) for f in room.fragments]


def _planarrecon(net: UniPlaneNet, room: FragmentScene, s: InferenceSettings) -> tuple[PlaneSet, list[np.ndarray]]:
    preds = _predictions(net, room, s)
    attributes = [(p.centers, p.normals, p.offsets, p.plane_centers) for p in preds]
    return planarrecon_planes(attributes, voxel_size=room.settings.voxel_size), [p.occupancy_prob for p in preds]


def reconstruct(method: str, room: FragmentScene, models: ChapterModels, s: InferenceSettings) -> tuple[PlaneSet, list[np.ndarray] | None]:
    """The scene planes of ``method`` (one of :data:`METHODS`) and, for network rows, each fragment's occupancy probabilities."""
    if method == "TSDF + Seq-RANSAC":
        preds = _predictions(models.planarrecon, room, s)
        planes = tsdf_ransac_planes(room.fragments, [p.tsdf for p in preds], threshold=s.ransac_threshold)
        return planes, [p.occupancy_prob for p in preds]
    if method == "Plane sweep + PEAC":
        depth = lambda fragment, view: plane_sweep_view_depth(fragment, view, n_depths=s.sweep_depths)  # noqa: E731
        return depth_peac_planes(room.fragments, depth, voxel_size=room.settings.voxel_size), None
    if method == "PlanarRecon":
        return _planarrecon(models.planarrecon, room, s)
    if method == "PlanarRecon w/ std":
        return _planarrecon(models.planarrecon_std, room, s)
    if method in ("UniPlane", "UniPlane w/o std"):
        net = models.uniplane if method == "UniPlane" else models.uniplane_nostd
        return query_track(net, room.fragments, **_thresholds(s), plane_params=s.plane_params), None
    if method == "UniPlane w/ heuristic tracking":
        preds = _predictions(models.uniplane, room, s)
        return heuristic_track([p.planes for p in preds], voxel_size=room.settings.voxel_size), [p.occupancy_prob for p in preds]
    raise ValueError(f"unknown method {method!r}; expected one of {METHODS}")


def run_methods(
    sets: dict[str, list[FragmentScene]],
    models: ChapterModels,
    settings: InferenceSettings,
    *,
    threshold: float,
    methods: tuple[str, ...] = METHODS,
    progress: bool = True,
    reconstruct_fn: Callable[..., tuple[PlaneSet, list[np.ndarray] | None]] = reconstruct,
) -> tuple[pd.DataFrame, dict[tuple[str, int, str], PlaneSet], dict[tuple[str, int], list[np.ndarray]]]:
    """Reconstruct and score every room of every set with every method.

    Returns
    -------
    tuple[pd.DataFrame, dict[tuple[str, int, str], PlaneSet], dict[tuple[str, int], list[np.ndarray]]]
        one row per (set, room, method) with every :func:`evaluate_scene` metric,
        ``ms_per_keyframe`` and ``peak_mb``; the planes by (set, room index, method); the
        UniPlane network's occupancy probabilities by (set, room index) for the recording.
    """
    rows, planes, occupancy = [], {}, {}
    jobs = [(name, room, method) for name, rooms in sets.items() for room in rooms for method in methods]
    for name, room, method in tqdm(jobs, desc="reconstructing", disable=not progress):
        with measure() as usage:
            result, occ = reconstruct_fn(method, room, models, settings)
        keyframes = sum(len(f.frame_ids) for f in room.fragments)
        planes[(name, room.index, method)] = result
        if occ is not None and method == "UniPlane w/ heuristic tracking":
            occupancy[(name, room.index)] = occ
        rows.append(
            {
                "set": name,
                "room": room.index,
                "method": method,
                **evaluate_scene(result, room, threshold=threshold),
                "ms_per_keyframe": 1000.0 * usage.seconds / keyframes,
                "peak_mb": usage.peak_bytes / 2**20,
            }
        )
    return pd.DataFrame(rows), planes, occupancy
