import numpy as np
import pandas as pd
import pytest

from semstruct.methods.wireframes.effort import EFFORT_TERMS, EffortCosts, effort_terms, latent_quality, rebuild_effort
from semstruct.types.wireframe import Wireframe
from semstruct.types.wireframe_pool import EditLog

SQUARE = Wireframe([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1], [1, 2], [2, 3], [3, 0]])


def test_effort_terms_follow_the_costs():
    log = EditLog(vertices_deleted=2, edges_deleted=3, edges_added=1, split_vertices_added=4,
                  split_displacement_sum=0.5, vertices_duplicated=1, displacement_sum=0.25)
    costs = EffortCosts(vertex=1.0, edge=0.5, split_vertex=0.1, duplicate=0.5, per_metre=2.0)
    terms = effort_terms(log, costs)
    assert list(terms) == list(EFFORT_TERMS)
    assert terms == pytest.approx({
        "missing_vertices": 2.0, "missing_edges": 1.5, "wrong_edges": 0.5,
        "split_vertices": 0.4 + 1.0, "duplicate_vertices": 0.5, "displacement": 0.5,
    })


def test_rebuild_effort_counts_every_vertex_and_edge():
    assert rebuild_effort(SQUARE) == 4 * 1.0 + 4 * 0.5


def test_latent_quality_is_minus_effort_fraction_capped_at_rejection():
    logs = pd.Series({"perfect": EditLog(), "one_edge": EditLog(edges_deleted=1), "wrecked": EditLog(vertices_deleted=40)})
    gts = pd.Series({k: SQUARE for k in logs.index})
    quality, features = latent_quality(logs, gts)
    assert quality["perfect"] == 0.0
    assert quality["one_edge"] == pytest.approx(-0.5 / 6.0)
    assert quality["wrecked"] == -1.0
    assert features.loc["one_edge", "missing_edges"] == pytest.approx(0.5 / 6.0)
    assert np.allclose(features.loc["perfect"], 0.0)
