"""Rerun views of §7.2's wireframe pools and of the solids the edge-IoU metric compares."""

from __future__ import annotations

import numpy as np
import rerun as rr

from semstruct.metrics.wireframe import edge_prism_meshes, matched_pred_edges
from semstruct.types.wireframe import Wireframe
from semstruct.types.wireframe_pool import WireframePool
from semstruct.viz.recording import log_wireframe

GT_RGB = (170, 170, 170)
CORRECT_RGB = (40, 180, 60)
WRONG_RGB = (220, 40, 40)


def edge_colors(pred: Wireframe, gt: Wireframe, thresh: float) -> np.ndarray:
    """(M, 3) uint8: green for predicted edges within ``thresh`` (segment Hausdorff) of a GT edge, red otherwise."""
    ok = matched_pred_edges(pred.vertices, pred.edges, gt.vertices, gt.edges, thresh)
    return np.where(ok[:, None], np.array(CORRECT_RGB), np.array(WRONG_RGB)).astype(np.uint8)


def log_pool(rec: rr.RecordingStream, pool: WireframePool, buildings: list[str], thresh: float) -> None:
    """Log, for each building, its GT and every item of every pool as ``<pool>/<building>/{gt,<item>}``.

    Items are placed at the GT's position (they share its world frame), so the viewer shows
    each one over the GT when both are visible.
    """
    for (pool_name, building), part in pool.table.groupby(["pool", "building"]):
        if building not in buildings:
            continue
        gt = pool.gts[building]
        log_wireframe(rec, f"{pool_name}/{building}/gt", gt.vertices, gt.edges, colors=GT_RGB, radius=0.06)
        for item in part.index:
            pred = pool.wireframes[item]
            name = item.split("/", 1)[1].replace("@", "_s")
            log_wireframe(rec, f"{pool_name}/{building}/{name}", pred.vertices, pred.edges, colors=edge_colors(pred, gt, thresh))


def log_iou_cylinders(rec: rr.RecordingStream, entity: str, pred: Wireframe, gt: Wireframe, radius: float) -> None:
    """Log the 6-sided prisms of the mesh edge-IoU around ``pred`` and ``gt`` as translucent meshes."""
    for name, wf, rgba in (("gt", gt, (170, 170, 170, 90)), ("pred", pred, (40, 120, 220, 110))):
        meshes = edge_prism_meshes(wf.vertices, wf.edges, radius)
        if not meshes:
            continue
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        vertices = np.concatenate([m.vertices for m in meshes])
        faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
        rec.log(
            f"{entity}/{name}",
            rr.Mesh3D(vertex_positions=vertices, triangle_indices=faces, albedo_factor=rgba),
            static=True,
        )
