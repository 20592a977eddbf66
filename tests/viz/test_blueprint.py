"""The blueprint helpers: what a recording's blueprint names is read back, and empty views are found."""

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from semstruct.viz.blueprint import recorded_views, scene_tabs, send_layout, side_by_side, views_without_data
from semstruct.viz.recording import close_recording, open_recording


def _recording(tmp_path, layout, timeline=None):
    rec = open_recording(tmp_path, "bp")
    rec.log("scene/gt/points", rr.Points3D(np.zeros((4, 3))), static=True)
    rec.log("scene/method_a/planes", rr.Points3D(np.ones((4, 3))), static=True)
    rec.log("scene/camera/image", rr.Image(np.zeros((4, 4, 3), np.uint8)), static=True)
    send_layout(rec, layout, timeline=timeline)
    close_recording(rec)
    return tmp_path / "bp.rrd"


def test_side_by_side_views_are_read_back_with_their_contents(tmp_path):
    path = _recording(tmp_path, side_by_side("scene", {"GT": ["gt/points"], "A": ["method_a"]}))
    views = {v.name: v for v in recorded_views(path)}
    assert set(views) == {"GT", "A"}
    assert views["GT"].kind == "3D" and views["GT"].origin == "/scene" and views["GT"].contents == ("/scene/gt/points/**",)
    assert views["A"].contents == ("/scene/method_a/**",)
    assert views_without_data(path) == []


def test_views_without_data_names_a_missing_method_and_a_missing_origin(tmp_path):
    layout = rrb.Vertical(
        side_by_side("scene", {"GT": ["gt"], "B": ["method_b"]}), rrb.TimeSeriesView(name="loss", origin="training/loss")
    )
    empty = {v.name for v in views_without_data(_recording(tmp_path, layout, timeline="step"))}
    assert empty == {"B", "loss"}


def test_scene_tabs_put_images_in_2d_views(tmp_path):
    layout = scene_tabs({"scene": {"GT": ["gt"], "A": ["method_a"]}}, images={"scene": {"input": "camera"}})
    views = recorded_views(_recording(tmp_path, layout, timeline="frame"))
    assert [(v.kind, v.name, v.origin) for v in views] == [("3D", "A", "/scene"), ("3D", "GT", "/scene"), ("2D", "input", "/scene/camera")]


def test_a_recording_without_blueprint_names_no_view(tmp_path):
    rec = open_recording(tmp_path, "plain")
    rec.log("x", rr.Points3D(np.zeros((1, 3))), static=True)
    close_recording(rec)
    assert recorded_views(tmp_path / "plain.rrd") == []
