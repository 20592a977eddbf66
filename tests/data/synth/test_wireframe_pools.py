import numpy as np
import pytest

from semstruct.data.synth.buildings import random_building
from semstruct.data.synth.wireframe_pools import corrupted_pool, fig7_6_pool, mixed_pool


@pytest.fixture(scope="module")
def gts():
    rng = np.random.default_rng(0)
    return {f"b{k}": random_building(rng) for k in range(3)}


def _bookkeeping_holds(pool, item):
    gt, log, wf = pool.gt_of(item), pool.logs[item], pool.wireframes[item]
    assert wf.n_vertices == gt.n_vertices + log.split_vertices_added + log.vertices_duplicated - log.vertices_deleted
    assert wf.n_edges == gt.n_edges + log.split_vertices_added + log.edges_added - log.edges_deleted


def test_corrupted_pool_has_every_corruption_at_every_severity(gts):
    pool = corrupted_pool(gts, ["delete_vertex", "add_wrong_edges"], [0.5, 1.0], np.random.default_rng(1))
    assert len(pool.table) == 3 * 2 * 2
    assert "b1/add_wrong_edges@0.5" in pool.table.index
    assert set(pool.table["pool"]) == {"corrupted"}
    for item in pool.table.index:
        _bookkeeping_holds(pool, item)
    log, added = pool.logs["b1/add_wrong_edges@1"], pool.wireframes["b1/add_wrong_edges@1"]
    assert log.edges_added > 0 and added.n_edges == gts["b1"].n_edges + log.edges_added


def test_mixed_pool_chains_corruptions_and_sums_their_logs(gts):
    pool = mixed_pool(gts, ["delete_vertex", "split_edges", "add_wrong_edges", "move_vertices"], 4, np.random.default_rng(2))
    assert len(pool.table) == 12
    for item, row in pool.table.iterrows():
        assert 2 <= len(row["corruption"].split("+")) <= 3
        _bookkeeping_holds(pool, item)


def test_fig7_6_pool_subset_and_concat(gts):
    fig = fig7_6_pool(gts, np.random.default_rng(3))
    assert list(fig.table.loc[fig.table["building"] == "b0", "corruption"]) == ["WF1", "WF2", "WF3", "WF4"]
    part = fig.subset(["b2/WF3", "b0/WF1"])
    assert list(part.table.index) == ["b2/WF3", "b0/WF1"] and set(part.wireframes) == set(part.logs) == {"b2/WF3", "b0/WF1"}
    with pytest.raises(ValueError, match="pools share item ids"):
        fig.concat(part)
