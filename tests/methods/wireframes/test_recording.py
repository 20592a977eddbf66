"""§7.2 recording: every pool item gets its own view over its GT, and each view has data."""

import numpy as np

from semstruct.data.synth.buildings import random_building
from semstruct.data.synth.wireframe_pools import corrupted_pool, fig7_6_pool
from semstruct.methods.wireframes.recording import log_iou_cylinders, log_pool, pool_entities, pool_layout
from semstruct.viz.blueprint import recorded_views, send_layout, views_without_data
from semstruct.viz.recording import close_recording, open_recording


def test_pool_layout_gives_each_item_a_view_beside_the_gt(tmp_path):
    rng = np.random.default_rng(0)
    gts = {"b00": random_building(rng, "gable"), "b01": random_building(rng, "hip")}
    pool = corrupted_pool(gts, ["move_vertices", "delete_vertex"], [0.5], rng).concat(fig7_6_pool(gts, rng))
    rec = open_recording(tmp_path, "ch7w")
    log_pool(rec, pool, ["b00"], 0.25)
    log_iou_cylinders(rec, "fig7_6/b00/iou_cylinders", pool.wireframes["b00/WF2"], gts["b00"], 0.1)
    entities = pool_entities(pool, ["b00"])
    send_layout(rec, pool_layout(entities, 0.25, iou_origin="fig7_6/b00/iou_cylinders"))
    close_recording(rec)

    path = tmp_path / "ch7w.rrd"
    views = recorded_views(path)
    assert views_without_data(path) == []
    assert set(entities) == {"corrupted", "fig7_6"} and set(entities["fig7_6"]["b00"].values()) == {"WF1", "WF2", "WF3", "WF4"}
    n_items = sum(len(names) for per in entities.values() for names in per.values())
    item_views = [v for v in views if v.kind == "3D" and v.name != "b00 GT" and "iou" not in v.origin]
    assert len(item_views) == n_items and len([v for v in views if v.name == "b00 GT"]) == len(entities)
    # each item view shows the GT and exactly one item, the one it is named after
    for v in item_views:
        assert v.contents == (f"{v.origin}/gt/**", f"{v.origin}/{v.name}/**")
    assert any(v.origin == "/fig7_6/b00/iou_cylinders" for v in views)
