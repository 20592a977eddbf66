"""Chapter 6 recording: the video above its curves and cuts, one tab per video, nothing empty."""

import numpy as np

from semstruct.methods.cuts.recording import log_cut_video, video_layout
from semstruct.methods.cuts.scoring import CutCurves
from semstruct.viz.blueprint import recorded_views, send_layout, views_without_data
from semstruct.viz.recording import close_recording, open_recording


def test_video_layout_views_have_data_even_without_cuts(tmp_path):
    frames = np.zeros((6, 8, 8, 3), np.uint8)
    curves = CutCurves(np.linspace(0, 1, 6), np.linspace(1, 0, 6), 25.0)
    rec = open_recording(tmp_path, "ch6")
    log_cut_video(rec, "cuts/edit", frames, curves, detected_cuts=[3], start_points=[2], end_points=[4])
    log_cut_video(rec, "cuts/raw", frames, curves)
    send_layout(rec, video_layout(["cuts/edit", "cuts/raw"]), timeline="frame")
    close_recording(rec)
    path = tmp_path / "ch6.rrd"
    assert views_without_data(path) == []
    kinds = sorted((v.kind, v.origin) for v in recorded_views(path))
    assert kinds == sorted((k, f"/cuts/{video}{sub}") for video in ("edit", "raw") for k, sub in (("2D", "/video"), ("TimeSeries", ""), ("TextLog", "/events")))
