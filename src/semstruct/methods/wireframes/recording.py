"""Rerun views of §7.2's wireframe pools and of the solids the edge-IoU metric compares.

The blueprint (:func:`pool_layout`) gives every pool a tab and every building a tab inside
it: a grid of 3D views, the GT alone first and then, one view per item, the GT (grey) under
that item with its edges coloured by the segment-Hausdorff match that §7.2's edge metrics
use (green within ``thresh`` of a GT edge, red beyond), so no two items share a view.
"""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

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


def pool_entities(pool: WireframePool, buildings: list[str]) -> dict[str, dict[str, dict[str, str]]]:
    """The entity names :func:`log_pool` gives each item: pool → building → item id → name.

    Parameters
    ----------
    pool : WireframePool
        the pool (its ``table`` has ``pool`` and ``building`` columns).
    buildings : list[str]
        the buildings to log.

    Returns
    -------
    dict[str, dict[str, dict[str, str]]]
        for each pool name and building, the item ids (``"b00/move_vertices@0.5"``) and
        their entity names under ``<pool>/<building>/`` (``"move_vertices_s0.5"``).
    """
    out: dict[str, dict[str, dict[str, str]]] = {}
    for (pool_name, building), part in pool.table.groupby(["pool", "building"]):
        if building in buildings:
            out.setdefault(str(pool_name), {})[str(building)] = {item: item.split("/", 1)[1].replace("@", "_s") for item in part.index}
    return out


def log_pool(rec: rr.RecordingStream, pool: WireframePool, buildings: list[str], thresh: float) -> None:
    """Log, for each building, its GT and every item of every pool as ``<pool>/<building>/{gt,<item>}``.

    Items are placed at the GT's position (they share its world frame); :func:`pool_layout`
    shows each one in its own view over the GT.

    Parameters
    ----------
    rec : rerun.RecordingStream
        the chapter recording.
    pool : WireframePool
        the pool.
    buildings : list[str]
        the buildings to log.
    thresh : float
        the edge-match distance (m) that colours each item's edges.
    """
    for pool_name, per_building in pool_entities(pool, buildings).items():
        for building, names in per_building.items():
            gt = pool.gts[building]
            log_wireframe(rec, f"{pool_name}/{building}/gt", gt.vertices, gt.edges, colors=GT_RGB, radius=0.06)
            for item, name in names.items():
                pred = pool.wireframes[item]
                log_wireframe(rec, f"{pool_name}/{building}/{name}", pred.vertices, pred.edges, colors=edge_colors(pred, gt, thresh))


def pool_layout(entities: dict[str, dict[str, dict[str, str]]], thresh: float, *, iou_origin: str | None = None) -> rrb.Tabs:
    """Tabs per pool and building, each a grid of 3D views: the GT alone, then the GT under each item.

    Parameters
    ----------
    entities : dict[str, dict[str, dict[str, str]]]
        what :func:`pool_entities` returns (merged over the pools logged).
    thresh : float
        the edge-match distance (m), named in every pool's tab title.
    iou_origin : str, optional
        the entity under which :func:`log_iou_cylinders` logged the edge-IoU solids; it gets
        a tab of its own.

    Returns
    -------
    rerun.blueprint.Tabs
        the layout for :func:`semstruct.viz.blueprint.send_layout`.
    """
    tabs = []
    for pool_name, per_building in entities.items():
        building_tabs = []
        for building, names in per_building.items():
            origin = f"{pool_name}/{building}"
            views = [rrb.Spatial3DView(name=f"{building} GT", origin=origin, contents=["$origin/gt/**"])]
            views += [rrb.Spatial3DView(name=name, origin=origin, contents=["$origin/gt/**", f"$origin/{name}/**"]) for name in names.values()]
            building_tabs.append(rrb.Grid(*views, name=f"{pool_name} · {building}"))
        tabs.append(rrb.Tabs(*building_tabs, name=f"pool {pool_name} (grey GT; edges green ≤ {thresh:g} m from a GT edge, red beyond)"))
    if iou_origin is not None:
        tabs.append(rrb.Spatial3DView(name="edge-IoU solids: GT grey, prediction blue", origin=iou_origin))
    return rrb.Tabs(*tabs)


def log_iou_cylinders(rec: rr.RecordingStream, entity: str, pred: Wireframe, gt: Wireframe, radius: float) -> None:
    """Log the 6-sided prisms of the mesh edge-IoU around ``pred`` and ``gt`` as translucent meshes.

    Parameters
    ----------
    rec : rerun.RecordingStream
        the chapter recording.
    entity : str
        logged as ``<entity>/gt`` and ``<entity>/pred``.
    pred, gt : Wireframe
        the two wireframes.
    radius : float
        the prism radius (m).
    """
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
