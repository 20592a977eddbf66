"""§7.1 recording blueprint: per setup the GT planes beside each method's, never the closed room mesh."""

import numpy as np
import rerun as rr

from semstruct.methods.ominiplane.recording import chapter_layout
from semstruct.viz.blueprint import recorded_views, send_layout, views_without_data
from semstruct.viz.plane_recording import log_camera, log_labelled_points
from semstruct.viz.recording import close_recording, log_scalar_curve, open_recording


def test_chapter_layout_views_have_data_and_hide_the_room_mesh(tmp_path):
    rec = open_recording(tmp_path, "ch7o")
    points, labels = np.random.default_rng(0).random((30, 3)), np.arange(30) % 4
    K = np.array([[4.0, 0, 2], [0, 4.0, 2], [0, 0, 1]])
    setups = {"ominiplane/room0/single_view": ["camera_3"], "ominiplane/room0/monocular_video": ["camera"]}
    rec.log("ominiplane/room0/gt/mesh", rr.Mesh3D(vertex_positions=np.eye(3), triangle_indices=[[0, 1, 2]]), static=True)
    for setup, cameras in setups.items():
        for sub in ("gt", "ominiplane", "seq_ransac"):
            log_labelled_points(rec, f"{setup}/{sub}/points", points, labels)
        for cam in cameras:
            log_camera(rec, f"{setup}/{cam}", K, np.eye(4), np.zeros((4, 4, 3), np.uint8))
    log_scalar_curve(rec, "training/loss", np.linspace(1, 0, 5))
    send_layout(rec, chapter_layout(setups), timeline="frame")
    close_recording(rec)
    path = tmp_path / "ch7o.rrd"
    assert views_without_data(path) == []
    views = recorded_views(path)
    assert {v.name for v in views if v.kind == "3D"} == {"GT planes", "OminiPlane", "Seq-RANSAC"}
    assert not any("gt/mesh" in c for v in views for c in v.contents)
    assert [v.origin for v in views if v.kind == "TimeSeries"] == ["/training/loss"]
