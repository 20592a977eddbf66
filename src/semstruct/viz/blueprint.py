"""Blueprints of the chapter recordings: the layout a recording opens on, and a read-back check.

A chapter builds its ``rerun.blueprint.Blueprint`` from the views its story needs (its own
module says which) and sends it into the ``.rrd`` with :func:`send_layout`. The helpers here
are the parts every chapter uses: one 3D view per method over the same scene origin, so
methods that share a world frame sit side by side instead of on top of each other
(:func:`side_by_side`), and a read-back of the views a file's blueprint names, with the
views whose origin holds no data (:func:`recorded_views`, :func:`views_without_data`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

__all__ = ["RecordedView", "side_by_side", "scene_tabs", "send_layout", "recorded_views", "views_without_data"]


def side_by_side(origin: str, parts: Mapping[str, Sequence[str]], *, grid_columns: int | None = None) -> rrb.Container:
    """One 3D view per entry of ``parts``, all over ``origin``, each showing only its own subtrees.

    Parameters
    ----------
    origin : str
        the scene's entity path (its world frame); every view's origin.
    parts : Mapping[str, Sequence[str]]
        view name → the subtrees of ``origin`` it shows (``{"GT": ["gt/points"],
        "UniPlane": ["uniplane"]}``).
    grid_columns : int, optional
        lay the views out in a grid with this many columns instead of one row.

    Returns
    -------
    rerun.blueprint.Container
        a ``Horizontal`` row (or a ``Grid``) of ``Spatial3DView``.
    """
    views = [
        rrb.Spatial3DView(name=name, origin=origin, contents=[f"$origin/{sub}/**" for sub in subtrees])
        for name, subtrees in parts.items()
    ]
    return rrb.Grid(*views, grid_columns=grid_columns) if grid_columns else rrb.Horizontal(*views)


def scene_tabs(
    scenes: Mapping[str, Mapping[str, Sequence[str]]],
    *,
    images: Mapping[str, Mapping[str, str]] | None = None,
    grid_columns: int = 4,
    names: Mapping[str, str] | None = None,
) -> rrb.Tabs:
    """One tab per scene: its 3D views side by side (:func:`side_by_side`) above its 2D image views.

    Parameters
    ----------
    scenes : Mapping[str, Mapping[str, Sequence[str]]]
        scene origin → (view name → subtrees), as ``parts`` of :func:`side_by_side`.
    images : Mapping[str, Mapping[str, str]], optional
        scene origin → (view name → entity below the origin holding an image or a camera
        with its image); each becomes a ``Spatial2DView``.
    grid_columns : int, optional
        columns of the 3D grid.
    names : Mapping[str, str], optional
        scene origin → tab title (default: the origin).

    Returns
    -------
    rerun.blueprint.Tabs
        the tabs, first scene active.
    """
    tabs = []
    for origin, parts in scenes.items():
        grid = side_by_side(origin, parts, grid_columns=grid_columns)
        flat = [rrb.Spatial2DView(name=name, origin=f"{origin}/{sub}") for name, sub in (images or {}).get(origin, {}).items()]
        tab_name = (names or {}).get(origin, origin)
        tabs.append(rrb.Vertical(grid, rrb.Horizontal(*flat), row_shares=[3, 1], name=tab_name) if flat else rrb.Vertical(grid, name=tab_name))
    return rrb.Tabs(*tabs)


def send_layout(rec: rr.RecordingStream, root: rrb.Container | rrb.View, *, timeline: str | None = None) -> None:
    """Send ``root`` as the recording's blueprint, side panels collapsed so the views get the window.

    Parameters
    ----------
    rec : rerun.RecordingStream
        the chapter recording.
    root : rerun.blueprint.Container or rerun.blueprint.View
        the layout.
    timeline : str, optional
        the timeline the time panel opens on (``"frame"``, ``"step"``); without one the
        time panel is collapsed.
    """
    time_panel = rrb.TimePanel(state="collapsed") if timeline is None else rrb.TimePanel(state="expanded", timeline=timeline)
    rec.send_blueprint(
        rrb.Blueprint(root, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"), time_panel)
    )


@dataclass(frozen=True)
class RecordedView:
    """A view named by a recording's blueprint.

    Attributes
    ----------
    kind : str
        the view class (``"3D"``, ``"2D"``, ``"TimeSeries"``, ``"TextDocument"``…).
    name : str
        its title.
    origin : str
        its origin entity path.
    contents : tuple[str, ...]
        the entity paths its content rules include, ``$origin`` resolved, each ending in
        ``/**`` for a subtree.
    """

    kind: str
    name: str
    origin: str
    contents: tuple[str, ...] = ()


def _blueprint_rows(path: str | Path) -> dict[str, dict]:
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    rows: dict[str, dict] = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).collect().stream():
            for row in chunk.to_record_batch().to_pylist():
                rows.setdefault(str(chunk.entity_path), {}).update({k: v for k, v in row.items() if v is not None})
    return rows


def recorded_views(path: str | Path) -> list[RecordedView]:
    """The views of the blueprint stored in a ``.rrd`` file, read back with ``rerun.chunk.RrdReader``.

    Parameters
    ----------
    path : str or Path
        the recording file.

    Returns
    -------
    list[RecordedView]
        one per view, sorted by name and origin; empty when the file holds no blueprint.
    """
    rows = _blueprint_rows(path)
    views = []
    for entity, row in rows.items():
        if "ViewBlueprint:class_identifier" not in row:
            continue
        origin = "/" + (row.get("ViewBlueprint:space_origin") or ["/"])[0].strip("/")
        queries = rows.get(f"{entity}/ViewContents", {}).get("ViewContents:query") or ["$origin/**"]
        contents = tuple(
            "/" + q.lstrip("+ ").replace("$origin", origin).strip("/") for q in queries if not q.lstrip().startswith("-")
        )
        name = (row.get("ViewBlueprint:display_name") or [""])[0]
        views.append(RecordedView(row["ViewBlueprint:class_identifier"][0], name, origin, contents))
    return sorted(views, key=lambda v: (v.name, v.origin))


def views_without_data(path: str | Path) -> list[RecordedView]:
    """The views of a recording's blueprint that would be empty: no data under their origin or a content rule.

    Parameters
    ----------
    path : str or Path
        the recording file.

    Returns
    -------
    list[RecordedView]
        the views whose origin, or one of whose included content rules, matches no entity
        path of the recording; empty when every view shows all it names.
    """
    from rerun.chunk import RrdReader

    paths = {"/" + str(p).strip("/") for p in RrdReader(str(path)).store().schema().entity_paths()}

    def matches(rule: str) -> bool:
        if rule.endswith("/**"):
            root = rule[: -len("/**")] or "/"
            return root in paths or any(p.startswith(root.rstrip("/") + "/") for p in paths)
        return rule in paths

    return [v for v in recorded_views(path) if not matches(v.origin + "/**") or not all(matches(c) for c in v.contents)]
