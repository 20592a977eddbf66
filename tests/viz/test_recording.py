import numpy as np
from rerun.chunk import RrdReader

from semstruct.viz.recording import close_recording, entity_paths, log_scalar_curve, log_wireframe, open_recording


def test_recording_holds_logged_entities(tmp_path):
    rec = open_recording(tmp_path, "chx")
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], float)
    log_wireframe(rec, "pool/scene0/gt", vertices, [[0, 1], [1, 2]], colors=[0, 255, 0])
    log_scalar_curve(rec, "curves/loss", np.linspace(1, 0, 5))
    close_recording(rec)
    path = tmp_path / "chx.rrd"
    assert path.is_file()
    paths = entity_paths(path)
    assert {"/pool/scene0/gt/edges", "/pool/scene0/gt/vertices", "/curves/loss"} <= set(paths)
    batches = [c.to_record_batch() for c in RrdReader(str(path)).stream().collect().stream() if str(c.entity_path) == "/pool/scene0/gt/edges"]
    assert batches, "edges chunk missing"
    names = " ".join(batches[0].schema.names)
    assert "LineStrips3D" in names or "strips" in names
