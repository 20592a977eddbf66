"""Correction effort: the latent quality behind the simulated rater panel of §7.2.4.

§7.2.2 frames wireframe quality through semi-automatic modelling: an expert receives the
reconstruction and approves it, corrects it, or rejects it and models from scratch. The
simulated raters therefore judge a wireframe by the work needed to turn it into the ground
truth, counted from the exact :class:`~semstruct.types.wireframe_pool.EditLog` of the edits
that produced it (never from any metric, so that the metric–human alignment of the chapter
is not circular). A wireframe whose correction costs more than modelling from scratch is
rejected: its effort is the rebuild cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from semstruct.types.wireframe import Wireframe
from semstruct.types.wireframe_pool import EditLog

EFFORT_TERMS = (
    "missing_vertices",
    "missing_edges",
    "wrong_edges",
    "split_vertices",
    "duplicate_vertices",
    "displacement",
)


@dataclass(frozen=True)
class EffortCosts:
    """Cost of each correction, in units of one vertex placement.

    Defaults: re-placing a vertex is the unit; drawing or deleting an edge is a click between
    existing vertices (half a unit); an extra collinear split vertex is cosmetic for a
    modeller (the geometry is right, Fig. 7.6 WF1); merging a duplicate is half a unit;
    dragging a misplaced vertex costs per metre moved.
    """

    vertex: float = 1.0
    edge: float = 0.5
    split_vertex: float = 0.1
    duplicate: float = 0.5
    per_metre: float = 1.0


def effort_terms(log: EditLog, costs: EffortCosts = EffortCosts()) -> dict[str, float]:
    """Effort of each kind of correction that undoes the edits in ``log`` (keys :data:`EFFORT_TERMS`)."""
    return {
        "missing_vertices": costs.vertex * log.vertices_deleted,
        # an edge deleted together with its vertex is redrawn when the vertex is re-placed
        "missing_edges": costs.edge * log.edges_deleted,
        "wrong_edges": costs.edge * log.edges_added,
        "split_vertices": costs.split_vertex * log.split_vertices_added + costs.per_metre * log.split_displacement_sum,
        "duplicate_vertices": costs.duplicate * log.vertices_duplicated,
        "displacement": costs.per_metre * log.displacement_sum,
    }


def rebuild_effort(gt: Wireframe, costs: EffortCosts = EffortCosts()) -> float:
    """Effort of modelling ``gt`` from scratch: place every vertex, draw every edge."""
    return costs.vertex * gt.n_vertices + costs.edge * gt.n_edges


def latent_quality(logs: pd.Series, gts: pd.Series, costs: EffortCosts = EffortCosts()) -> tuple[pd.Series, pd.DataFrame]:
    """Quality of each item as minus its correction effort, as a fraction of rebuilding.

    Parameters
    ----------
    logs : pd.Series
        item id → :class:`EditLog` of the edits from its ground truth.
    gts : pd.Series
        item id → its ground-truth :class:`Wireframe`.
    costs : EffortCosts, optional
        correction costs.

    Returns
    -------
    tuple[pd.Series, pd.DataFrame]
        ``(quality, features)``: quality in [−1, 0] per item (0 = perfect, −1 = rejected:
        correcting costs at least as much as rebuilding), and the per-term effort
        fractions (columns :data:`EFFORT_TERMS`) that per-rater biases act on.
    """
    rows = {}
    for item, log in logs.items():
        rows[item] = {k: v / rebuild_effort(gts[item], costs) for k, v in effort_terms(log, costs).items()}
    features = pd.DataFrame.from_dict(rows, orient="index", columns=list(EFFORT_TERMS))
    quality = -np.minimum(features.sum(axis=1), 1.0)
    return quality.rename("quality"), features
