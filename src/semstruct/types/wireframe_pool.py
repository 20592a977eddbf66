"""Pools of wireframes to rank against their ground truth (§7.2.2), and the edit logs of generated items."""

from __future__ import annotations

from dataclasses import dataclass, fields

import pandas as pd

from semstruct.types.wireframe import Wireframe


@dataclass(frozen=True)
class EditLog:
    """Exact counts of what a corruption did (see the module docstring for conventions).

    ``displacement_sum`` is the total distance (metres) by which vertices not created by
    splits were moved; ``split_displacement_sum`` the total distance (metres) of split
    vertices from the line of the edge they split. Logs add field-wise.
    """

    vertices_deleted: int = 0
    edges_deleted: int = 0
    edges_added: int = 0
    edges_split: int = 0
    split_vertices_added: int = 0
    vertices_duplicated: int = 0
    vertices_moved: int = 0
    displacement_sum: float = 0.0
    split_displacement_sum: float = 0.0

    def __add__(self, other: EditLog) -> EditLog:
        if not isinstance(other, EditLog):
            return NotImplemented
        return EditLog(**{f.name: getattr(self, f.name) + getattr(other, f.name) for f in fields(self)})


@dataclass(frozen=True)
class WireframePool:
    """Items to be ranked, each a reconstruction of one ground-truth building.

    Attributes
    ----------
    table : pd.DataFrame
        one row per item (index = item id ``<building>/<name>``) with columns
        ``pool, building, corruption, severity`` (for generated items ``corruption``
        joins the names of combined operations with ``+`` and severity is their mean;
        items read from disk have neither).
    wireframes : dict[str, Wireframe]
        item id → its wireframe.
    gts : dict[str, Wireframe]
        building id → ground-truth wireframe.
    logs : dict[str, EditLog]
        item id → the exact :class:`EditLog` that produced it from its ground truth
        (generated items only; empty for pools read from disk).
    """

    table: pd.DataFrame
    wireframes: dict[str, Wireframe]
    gts: dict[str, Wireframe]
    logs: dict[str, EditLog]

    def gt_of(self, item: str) -> Wireframe:
        return self.gts[self.table.at[item, "building"]]

    def subset(self, items) -> WireframePool:
        """The pool restricted to ``items`` (ids of this pool), in their given order."""
        table = self.table.loc[list(items)]
        keep = list(table.index)
        return WireframePool(
            table, {i: self.wireframes[i] for i in keep}, self.gts, {i: self.logs[i] for i in keep if i in self.logs}
        )

    def concat(self, other: WireframePool) -> WireframePool:
        clash = set(self.table.index) & set(other.table.index)
        if clash:
            raise ValueError(f"pools share item ids: {sorted(clash)[:5]}")
        return WireframePool(
            pd.concat([self.table, other.table]),
            {**self.wireframes, **other.wireframes},
            {**self.gts, **other.gts},
            {**self.logs, **other.logs},
        )
