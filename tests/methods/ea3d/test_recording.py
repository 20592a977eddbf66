"""Chapter 5 recording: part names in the annotation context, and a blueprint whose views all have data."""

import numpy as np
import rerun as rr
from rerun.chunk import RrdReader

from semstruct.methods.ea3d.recording import chapter_layout, log_part_names
from semstruct.viz.blueprint import recorded_views, send_layout, views_without_data
from semstruct.viz.plane_recording import log_camera
from semstruct.viz.recording import close_recording, open_recording


def test_chapter_layout_and_part_names(tmp_path):
    rec = open_recording(tmp_path, "ch5")
    base, edit = "ea3d/leaf_mug", "ea3d/edits/leaf_mug_moved"
    tri = dict(vertex_positions=np.eye(3), triangle_indices=[[0, 1, 2]])
    log_part_names(rec, base, ["leaf", "mug"])
    rec.log(f"{base}/gt/mesh", rr.Mesh3D(**tri), static=True)
    for v in range(2):
        log_camera(rec, f"{base}/views/view{v}", np.array([[4.0, 0, 2], [0, 4.0, 2], [0, 0, 1]]), np.eye(4), np.zeros((4, 4, 3), np.uint8), static=True)
        rec.log(f"{base}/views/view{v}/masks", rr.SegmentationImage(np.ones((4, 4), np.uint8)), static=True)
    rec.log(f"{base}/occupancy/leaf", rr.Points3D(np.zeros((2, 3))), static=True)
    rec.log(f"{base}/dmtet/leaf", rr.Mesh3D(**tri), static=True)
    for step in (0, 1):
        rec.set_time("step", sequence=step)
        rec.log(f"{edit}/render", rr.Image(np.zeros((4, 4, 3), np.uint8)))
        rec.log(f"{edit}/mesh", rr.Mesh3D(**tri))
    send_layout(rec, chapter_layout({base: 2}, [edit]), timeline="step")
    close_recording(rec)
    path = tmp_path / "ch5.rrd"
    assert views_without_data(path) == []
    assert len(recorded_views(path)) == 3 + 2 + 2
    batches = [c.to_record_batch() for c in RrdReader(str(path)).stream().collect().stream() if str(c.entity_path) == f"/{base}"]
    context = str([b.to_pylist() for b in batches])
    assert "leaf" in context and "mug" in context and "background" in context
