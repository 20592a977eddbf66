"""The Chapter 5 recording's part names and blueprint.

Under ``ea3d/<scene>/``: ``gt/mesh``, ``views/view<v>`` (camera, image and the part masks as a
``SegmentationImage``), ``occupancy/<part>`` (the localisation networks' occupied points) and
``dmtet/<part>`` (the decomposed part meshes); under ``ea3d/edits/<edit>/``, ``render`` and
``mesh`` before (``step`` 0) and after (``step`` 1) the edit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import rerun as rr
import rerun.blueprint as rrb

from semstruct.viz.blueprint import side_by_side

__all__ = ["PART_COLOURS", "log_part_names", "chapter_layout"]

PART_COLOURS = ((230, 80, 60), (60, 120, 230), (160, 160, 160))


def log_part_names(rec: rr.RecordingStream, base: str, parts: Sequence[str]) -> None:
    """An ``AnnotationContext`` under ``base`` naming mask id ``k + 1`` after ``parts[k]`` (0 = background).

    Parameters
    ----------
    rec : rerun.RecordingStream
        the chapter recording.
    base : str
        the scene's entity path.
    parts : Sequence[str]
        the composite's items, in mask order.
    """
    infos = [rr.AnnotationInfo(id=0, label="background", color=(0, 0, 0))]
    infos += [rr.AnnotationInfo(id=k + 1, label=name, color=PART_COLOURS[min(k, len(PART_COLOURS) - 1)]) for k, name in enumerate(parts)]
    rec.log(base, rr.AnnotationContext(infos), static=True)


def chapter_layout(scenes: Mapping[str, int], edits: Sequence[str]) -> rrb.Tabs:
    """Tabs per scene (GT, localisation, decomposition side by side; each view's image with its part masks below) and per edit.

    Parameters
    ----------
    scenes : Mapping[str, int]
        scene entity path → the number of views logged under ``views/``.
    edits : Sequence[str]
        the edits' entity paths (``ea3d/edits/<edit>``).

    Returns
    -------
    rerun.blueprint.Tabs
        for :func:`semstruct.viz.blueprint.send_layout` on the ``step`` timeline (an edit's
        before is step 0, its after step 1).
    """
    tabs = []
    for base, n_views in scenes.items():
        grid = side_by_side(base, {"GT object and cameras": ["gt", "views"], "localisation: occupancy per part": ["occupancy"],
                                   "decomposition: DMTet part meshes": ["dmtet"]})
        images = [rrb.Spatial2DView(name=f"view {v}: image and part masks", origin=f"{base}/views/view{v}") for v in range(n_views)]
        tabs.append(rrb.Vertical(grid, rrb.Horizontal(*images), row_shares=[3, 2], name=base.split("/", 1)[-1]))
    for edit in edits:
        tabs.append(
            rrb.Horizontal(
                rrb.Spatial2DView(name="render (step 0 before, 1 after)", origin=f"{edit}/render"),
                rrb.Spatial3DView(name="part meshes (step 0 before, 1 after)", origin=f"{edit}/mesh"),
                name=f"edit: {edit.rsplit('/', 1)[-1]}",
            )
        )
    return rrb.Tabs(*tabs)
