"""Chapter 4 recording blueprint: per prompt one column per method, the optimisation on `step`."""

import numpy as np
import rerun as rr

from semstruct.chapters.ch4_orientdream import recording_layout, scene_slug
from semstruct.viz.blueprint import recorded_views, send_layout, views_without_data
from semstruct.viz.plane_recording import log_camera
from semstruct.viz.recording import close_recording, open_recording


def test_recording_layout_views_have_data(tmp_path):
    methods, prompts, ring = ["DreamFusion", "OrientDream-SDS"], ["a chair"], 2
    rec = open_recording(tmp_path, "ch4")
    K = np.array([[4.0, 0, 2], [0, 4.0, 2], [0, 0, 1]])
    for method in methods:
        base = f"orientdream/{scene_slug(method, 0)}"
        rec.log(f"{base}/prompt", rr.TextDocument(prompts[0]), static=True)
        for v in range(ring):
            log_camera(rec, f"{base}/ring/view{v}", K, np.eye(4), np.zeros((4, 4, 3), np.uint8), static=True)
        rec.set_time("step", sequence=0)
        rec.log(f"orientdream/progress/{method.lower().replace('-', '_')}/render", rr.Image(np.zeros((4, 4, 3), np.uint8)))
    send_layout(rec, recording_layout(methods, prompts, ring), timeline="step")
    close_recording(rec)
    path = tmp_path / "ch4.rrd"
    assert scene_slug("OrientDream-SDS", 3) == "orientdream_sds_3"
    assert views_without_data(path) == []
    views = recorded_views(path)
    assert sum(v.kind == "3D" for v in views) == 2 and sum(v.kind == "2D" for v in views) == 2 * ring + 2
