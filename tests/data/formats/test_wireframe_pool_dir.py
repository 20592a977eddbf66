import numpy as np
import pytest

from semstruct.data.formats.wireframe_pool_dir import read_pool_dir, write_pool_dir
from semstruct.data.synth.buildings import random_building
from semstruct.data.synth.wireframe_pools import corrupted_pool


def test_pool_dir_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    gts = {"b0": random_building(rng), "b1": random_building(rng)}
    pool = corrupted_pool(gts, ["delete_vertex", "add_wrong_edges"], [0.5], rng)
    write_pool_dir(pool, tmp_path / "pool")
    assert (tmp_path / "pool" / "b1" / "delete_vertex@0.5.obj").is_file()
    back = read_pool_dir(tmp_path / "pool")
    assert set(back.table.index) == set(pool.table.index)
    assert set(back.table["pool"]) == {"real"} and back.logs == {}
    for item in pool.table.index:
        np.testing.assert_allclose(back.wireframes[item].vertices, pool.wireframes[item].vertices, atol=1e-6)
        np.testing.assert_array_equal(back.wireframes[item].edges, pool.wireframes[item].edges)
        assert back.table.at[item, "building"] == pool.table.at[item, "building"]
    np.testing.assert_allclose(back.gts["b0"].vertices, gts["b0"].vertices, atol=1e-6)


def test_pool_dir_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="wireframe pool folder not found"):
        read_pool_dir(tmp_path / "missing")
    (tmp_path / "b0").mkdir()
    (tmp_path / "b0" / "wf1.obj").write_text("v 0 0 0\nv 1 0 0\nl 1 2\n")
    with pytest.raises(FileNotFoundError, match="gt.obj: every building folder needs its ground truth"):
        read_pool_dir(tmp_path)
    (tmp_path / "b0" / "wf1.obj").rename(tmp_path / "b0" / "gt.obj")
    with pytest.raises(ValueError, match="no <building>/<name>.obj wireframes"):
        read_pool_dir(tmp_path)
