"""The files of one method's planes on a real scene: ``planes.ply``, ``planes.json``, ``metrics.json``, ``planes.rrd``.

* ``planes.ply`` — the mesh with plane ids as vertex colours in PlanarRecon's encoding
  (:func:`~semstruct.data.formats.plane_ply.write_plane_mesh_ply`; read back with
  :func:`~semstruct.data.formats.plane_ply.read_plane_mesh_ply`);
* ``planes.json`` — the scene, the method, what it was trained on, and per plane ``n``,
  ``d``, area and vertex count (:func:`~semstruct.chapters.real_scenes.plane_table`);
* ``metrics.json`` — numbers only: the depth agreement of
  :func:`~semstruct.chapters.real_scenes.depth_agreement` and, for tracked poses with GT
  poses present, ``ate_rmse_m`` and ``ate_rmse_aligned_m``;
* ``planes.rrd`` — the input frames (colour under a pinhole camera, and depth) on a
  ``frame`` timeline, the GT (and tracked) camera path, and the mesh coloured by plane.

:func:`write_plane_outputs` writes the four into a new folder atomically; :func:`scene_panels`
gives the image rows of the chapters' real-scene figures.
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
from semstruct.viz.plane_recording import log_camera, log_plane_annotations, plane_palette

__all__ = ["OUTPUT_FILES", "trajectory_errors", "log_real_scene", "write_plane_outputs", "scene_panels"]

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

    ``base/camera`` (``Transform3D`` + ``Pinhole`` with its ``image``) and ``base/input_depth``
    (kept out of the camera, so the 3D view shows the meshes rather than the depth cloud) on
    the ``frame`` timeline; ``base/gt_path`` and ``base/<method>/path`` as static line strips;
    ``base/<method>/mesh`` as a static ``Mesh3D`` with ``class_ids`` = plane ids under one
    ``AnnotationContext`` (``base``) and the same palette as vertex colours.
    """
    views = scene.views
    n_planes = max([int(m.labels.max(initial=0)) for m in meshes] + [1])
    log_plane_annotations(rec, base, n_planes)
    rec.log(f"{base}/gt_path", rr.LineStrips3D([views.poses[:, :3, 3]], colors=[[255, 255, 255]], radii=0.005), static=True)
    for mesh in meshes:
        name = mesh.method.replace("-", "_")
        # Vertex colours as well as class ids: the 0.41 viewer draws a mesh with class ids alone in no colour at all.
        colours = plane_palette(n_planes)[mesh.labels]
        rec.log(
            f"{base}/{name}/mesh",
            rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.faces, vertex_colors=colours, class_ids=mesh.labels.astype(np.uint16)),
            static=True,
        )
        if mesh.poses is not None:
            rec.log(f"{base}/{name}/path", rr.LineStrips3D([mesh.poses[:, :3, 3]], colors=[[255, 80, 80]], radii=0.005), static=True)
    for i, (frame, pose) in enumerate(zip(views.frames, views.poses)):
        rec.set_time("frame", sequence=int(scene.frame_ids[i]))
        log_camera(rec, f"{base}/camera", views.K, pose, frame.color)
        rec.log(f"{base}/input_depth", rr.DepthImage(frame.depth, meter=1.0))


def _blueprint(base: str) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="planes", origin=base),
            rrb.Vertical(
                rrb.Spatial2DView(name="input colour", origin=f"{base}/camera/image"),
                rrb.Spatial2DView(name="input depth", origin=f"{base}/input_depth"),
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


def _depth_error_image(depth: np.ndarray, K: np.ndarray, pose: np.ndarray, vertices: np.ndarray, max_error: float) -> np.ndarray:
    """(H, W, 3) uint8: each valid depth pixel coloured by its point's distance to the nearest mesh vertex (red = ``max_error`` or more)."""
    import matplotlib
    from scipy.spatial import cKDTree

    from semstruct.geometry.camera import backproject

    image = np.full((*depth.shape, 3), 255, np.uint8)
    points, pix = backproject(depth.astype(np.float64), K, pose)
    if len(points) and len(vertices):
        dist = cKDTree(vertices).query(points)[0]
        colours = matplotlib.colormaps["RdYlGn_r"](np.clip(dist / max_error, 0, 1))[:, :3]
        image.reshape(-1, 3)[pix] = (colours * 255).astype(np.uint8)
    return image


def scene_panels(scene: RealScene, meshes: list[PlaneMesh], *, max_error: float = 0.05, frame: int | None = None) -> list[tuple[str, list[tuple[str, np.ndarray]]]]:
    """Rows for :func:`~semstruct.methods.planarnerf.plots.plot_image_grid`: one per method, seen from one input camera.

    Each row shows the input colour and depth of frame ``frame`` (default: the middle one),
    the method's mesh vertices coloured by plane (splatted into that camera, grey =
    non-planar) and the input depth's distance to the mesh (green 0, red ``max_error`` m).
    """
    from semstruct.methods.uniplane.plots import splat

    views = scene.views
    i = len(views.frames) // 2 if frame is None else frame
    f, pose = views.frames[i], views.poses[i]
    h, w = f.depth.shape
    depth_image = (255 * (1 - np.clip(f.depth / max(float(f.depth.max()), 1e-6), 0, 1))).astype(np.uint8)
    depth_image = np.where(f.depth[..., None] > 0, depth_image[..., None].repeat(3, -1), 255).astype(np.uint8)
    rows = []
    for mesh in meshes:
        ids = splat(mesh.vertices, mesh.labels, views.K, pose, w, h, radius=2).astype(np.int64)
        palette = plane_palette(int(mesh.labels.max(initial=0)))
        planes_image = np.where(ids[..., None] >= 0, palette[np.maximum(ids, 0)], 255).astype(np.uint8)
        rows.append((f"{mesh.method}, frame {scene.frame_ids[i]}", [
            ("input colour", f.color),
            ("input depth", depth_image),
            ("mesh by plane", planes_image),
            (f"depth to mesh (red >= {max_error * 100:g} cm)", _depth_error_image(f.depth, views.K, pose, mesh.vertices, max_error)),
        ]))
    return rows
