"""Chapter 3 recording blueprint: the online run's views and each room's final planes name logged entities."""

import numpy as np
import rerun as rr

from semstruct.methods.planarnerf.recording import chapter_layout
from semstruct.viz.blueprint import recorded_views, send_layout, views_without_data
from semstruct.viz.plane_recording import log_camera
from semstruct.viz.recording import close_recording, open_recording


def _log_room(rec, base, online):
    points = np.random.default_rng(0).random((20, 3))
    rec.log(f"{base}/gt/points", rr.Points3D(points, class_ids=np.arange(20) % 3), static=True)
    for mode in ("planarnerf_ss", "planarnerf_s"):
        rec.log(f"{base}/final/{mode}", rr.Mesh3D(vertex_positions=points[:3], triangle_indices=[[0, 1, 2]]), static=True)
    if online:
        rec.set_time("frame", sequence=0)
        log_camera(rec, f"{base}/camera", np.array([[4.0, 0, 2], [0, 4.0, 2], [0, 0, 1]]), np.eye(4), np.zeros((4, 4, 3), np.uint8))
        rec.log(f"{base}/rendered/depth", rr.DepthImage(np.ones((4, 4)), meter=1.0))
        rec.log(f"{base}/rendered/planes", rr.SegmentationImage(np.ones((4, 4), np.uint8)))
        rec.log(f"{base}/memory_bank/labelled_points", rr.Points3D(points))
        rec.log(f"{base}/memory_bank/size", rr.Scalars(3.0))
        rec.log(f"{base}/mesh", rr.Mesh3D(vertex_positions=points[:3], triangle_indices=[[0, 1, 2]]))


def test_chapter_layout_views_have_data(tmp_path):
    rec = open_recording(tmp_path, "ch3")
    rooms = ["planarnerf/set_A/room0", "planarnerf/set_B/room0"]
    for room in rooms:
        _log_room(rec, room, online=room == rooms[0])
    rec.log("planarnerf/replica/mesh", rr.Mesh3D(vertex_positions=np.eye(3), triangle_indices=[[0, 1, 2]]), static=True)
    send_layout(rec, chapter_layout(rooms, rooms[0], ["planarnerf/replica"]), timeline="frame")
    close_recording(rec)
    path = tmp_path / "ch3.rrd"
    assert views_without_data(path) == []
    views = recorded_views(path)
    kinds = sorted(v.kind for v in views if v.origin.startswith("/planarnerf/set_A/room0"))
    assert kinds == ["2D", "2D", "2D", "3D", "3D", "3D", "3D", "TimeSeries"]
    assert sum(v.origin == "/planarnerf/set_B/room0" for v in views) == 3
