"""The files of one method's planes on a real scene: ``planes.ply``, ``planes.json``, ``metrics.json``, ``planes.rrd``.

* ``planes.ply`` — the mesh with plane ids as vertex colours in PlanarRecon's encoding
  (:func:`~semstruct.data.formats.plane_ply.write_plane_mesh_ply`; read back with
  :func:`~semstruct.data.formats.plane_ply.read_plane_mesh_ply`);
* ``planes.json`` — the scene, the method, what it was trained on, and per plane ``n``,
  ``d``, area and vertex count (:func:`~semstruct.chapters.real_scenes.plane_table`);
* ``metrics.json`` — numbers only: the depth agreement of
  :func:`~semstruct.chapters.real_scenes.depth_agreement` and, for tracked poses with GT
  poses present, ``ate_rmse_m`` and ``ate_rmse_aligned_m``;
* ``planes.rrd`` — the input frames (colour and depth under a pinhole camera) on a
  ``frame`` timeline, the GT (and tracked) camera path, and the mesh coloured by plane.

:func:`write_plane_outputs` writes the four into a new folder atomically.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from semstruct.chapters.real_scenes import PlaneMesh, RealScene, plane_table
from semstruct.core.atomic import atomic_outputs
from semstruct.data.formats.plane_ply import write_plane_mesh_ply
from semstruct.viz.plane_recording import log_camera, log_plane_annotations

__all__ = ["OUTPUT_FILES", "trajectory_errors", "log_real_scene", "write_plane_outputs"]

OUTPUT_FILES = ("planes.ply", "planes.json", "metrics.json", "planes.rrd")


def trajectory_errors(mesh: PlaneMesh, scene: RealScene) -> dict[str, float]:
    """``ate_rmse_m`` and ``ate_rmse_aligned_m`` of the method's poses against the scene's, or ``{}`` without tracked poses."""
    if mesh.poses is None:
        return {}
    from semstruct.methods.planarnerf.tracking import ate_rmse

    gt = scene.views.poses
    return {"ate_rmse_m": ate_rmse(mesh.poses, gt), "ate_rmse_aligned_m": ate_rmse(mesh.poses, gt, align=True)}


def log_real_scene(rec: rr.RecordingStream, base: str, scene: RealScene, meshes: list[PlaneMesh]) -> None:
    """Log a real scene and the meshes of its methods under ``base``.

    ``base/camera`` (``Transform3D`` + ``Pinhole`` with ``image`` and ``depth``) on the
    ``frame`` timeline; ``base/gt_path`` and ``base/<method>/path`` as static line strips;
    ``base/<method>/mesh`` as a static ``Mesh3D`` with ``class_ids`` = plane ids under one
    ``AnnotationContext`` (``base``).
    """
    views = scene.views
    n_planes = max([int(m.labels.max(initial=0)) for m in meshes] + [1])
    log_plane_annotations(rec, base, n_planes)
    rec.log(f"{base}/gt_path", rr.LineStrips3D([views.poses[:, :3, 3]], colors=[[255, 255, 255]], radii=0.005), static=True)
    for mesh in meshes:
        name = mesh.method.replace("-", "_")
        rec.log(f"{base}/{name}/mesh", rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.faces, class_ids=mesh.labels.astype(np.uint16)), static=True)
        if mesh.poses is not None:
            rec.log(f"{base}/{name}/path", rr.LineStrips3D([mesh.poses[:, :3, 3]], colors=[[255, 80, 80]], radii=0.005), static=True)
    for i, (frame, pose) in enumerate(zip(views.frames, views.poses)):
        rec.set_time("frame", sequence=int(scene.frame_ids[i]))
        log_camera(rec, f"{base}/camera", views.K, pose, frame.color)
        rec.log(f"{base}/camera/depth", rr.DepthImage(frame.depth, meter=1.0))


def _blueprint(base: str) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="planes", origin=base),
            rrb.Vertical(
                rrb.Spatial2DView(name="input colour", origin=f"{base}/camera/image"),
                rrb.Spatial2DView(name="input depth", origin=f"{base}/camera/depth"),
            ),
            column_shares=[3, 1],
        ),
        collapse_panels=True,
    )


def write_plane_outputs(out: str | Path, scene: RealScene, mesh: PlaneMesh, metrics: dict[str, float]) -> dict[str, Path]:
    """Write the four output files of one method into the new folder ``out``, all or nothing.

    Parameters
    ----------
    out : str or Path
        a folder that does not exist yet or is empty (the caller checks).
    scene : RealScene
    mesh : PlaneMesh
    metrics : dict[str, float]
        numbers for ``metrics.json``.

    Returns
    -------
    dict[str, Path]
        file name → final path.
    """
    out = Path(out)
    description = {
        "scene": str(scene.folder),
        "format": scene.format,
        "frames": [int(i) for i in scene.frame_ids],
        "method": mesh.method,
        "note": mesh.note,
        "plane_encoding": "vertex colour = PlanarRecon code 100 * id (R*65536 + G*256 + B), white = non-planar",
        "planes": plane_table(mesh),
    }
    with atomic_outputs(out) as (partial,):
        partial.mkdir()
        write_plane_mesh_ply(partial / "planes.ply", mesh.vertices, mesh.faces, mesh.labels)
        (partial / "planes.json").write_text(json.dumps(description, indent=1, allow_nan=False) + "\n")
        (partial / "metrics.json").write_text(json.dumps({k: float(v) for k, v in metrics.items()}, indent=1) + "\n")
        rec = rr.RecordingStream("semstruct_planes", recording_id=f"planes_{scene.folder.name}_{mesh.method}")
        rec.save(str(partial / "planes.rrd"))
        rec.send_blueprint(_blueprint("planes"))
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Y_DOWN if scene.format == "7scenes" else rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        log_real_scene(rec, "planes", scene, [mesh])
        rec.flush()
        rec.disconnect()
    return {name: out / name for name in OUTPUT_FILES}
