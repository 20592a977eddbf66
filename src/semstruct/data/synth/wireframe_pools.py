"""Pools of wireframes to rank against their ground truth (§7.2.2).

The dissertation ranks three pools: S23DR challenge entries (Pool 1), Building3D entries
(Pool 2) and corrupted ground truth (Pool 3). Challenge entries are not available here, so
the workspace builds Pool 3 exactly as described (one corruption of a ground truth at a
time) and, as a stand-in for algorithmic reconstructions, a ``mixed`` pool in which every
item combines several corruptions, as a reconstruction method's output combines missing,
extra, split and misplaced parts.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from semstruct.data.synth.corruptions import Corrupted, corrupt, fig7_6_wireframes
from semstruct.types.wireframe import Wireframe
from semstruct.types.wireframe_pool import EditLog, WireframePool


def _pool(rows: list[dict], items: dict[str, Corrupted], gts: dict[str, Wireframe]) -> WireframePool:
    table = pd.DataFrame(rows).set_index("item")
    return WireframePool(
        table, {i: c.wireframe for i, c in items.items()}, gts, {i: c.log for i, c in items.items()}
    )


def corrupted_pool(
    gts: dict[str, Wireframe], corruptions: list[str], severities: list[float], rng: np.random.Generator
) -> WireframePool:
    """Pool 3: every ground truth under every corruption at every severity.

    Item ids are ``<building>/<corruption>@<severity>``.
    """
    rows, items = [], {}
    for building, gt in gts.items():
        for name in corruptions:
            for severity in severities:
                item = f"{building}/{name}@{severity:g}"
                items[item] = corrupt(gt, rng, name, severity)
                rows.append({"item": item, "pool": "corrupted", "building": building, "corruption": name, "severity": severity})
    return _pool(rows, items, gts)


def mixed_pool(
    gts: dict[str, Wireframe],
    corruptions: list[str],
    per_building: int,
    rng: np.random.Generator,
    *,
    max_operations: int = 3,
) -> WireframePool:
    """Stand-in for reconstruction entries: each item chains 2..``max_operations`` random corruptions.

    Severities are uniform in [0.1, 1]; the edit logs of the chained corruptions add up.
    Item ids are ``<building>/mixed<k>``.
    """
    rows, items = [], {}
    for building, gt in gts.items():
        for k in range(per_building):
            n_ops = int(rng.integers(2, max_operations + 1))
            names = list(rng.choice(corruptions, size=n_ops, replace=True))
            severities = rng.uniform(0.1, 1.0, size=n_ops)
            result = Corrupted(gt, EditLog())
            for name, severity in zip(names, severities):
                step = corrupt(result.wireframe, rng, name, float(severity))
                result = Corrupted(step.wireframe, result.log + step.log)
            item = f"{building}/mixed{k}"
            items[item] = result
            rows.append(
                {"item": item, "pool": "mixed", "building": building, "corruption": "+".join(names), "severity": float(severities.mean())}
            )
    return _pool(rows, items, gts)


def fig7_6_pool(gts: dict[str, Wireframe], rng: np.random.Generator) -> WireframePool:
    """The four wireframes of Fig. 7.6 (intended order WF1 best … WF4 worst) for every ground truth."""
    rows, items = [], {}
    for building, gt in gts.items():
        for name, corrupted in fig7_6_wireframes(gt, rng).items():
            item = f"{building}/{name}"
            items[item] = corrupted
            rows.append({"item": item, "pool": "fig7_6", "building": building, "corruption": name, "severity": np.nan})
    return _pool(rows, items, gts)
