"""Plane-labelled meshes carry explicit colours (rerun does not colour a mesh from class ids) and the ids for hover."""

import numpy as np
from rerun.chunk import RrdReader

from semstruct.viz.plane_recording import log_labelled_mesh, plane_palette
from semstruct.viz.recording import close_recording, open_recording


def test_labelled_mesh_has_palette_colours_and_class_ids(tmp_path):
    rec = open_recording(tmp_path, "m")
    log_labelled_mesh(rec, "room/mesh", np.eye(3), np.array([[0, 1, 2]]), np.array([2, -1, 1]), static=True)
    close_recording(rec)
    chunk = next(c for c in RrdReader(str(tmp_path / "m.rrd")).stream().collect().stream() if str(c.entity_path) == "/room/mesh")
    row = chunk.to_record_batch().to_pylist()[0]
    assert row["Mesh3D:class_ids"] == [2, 0, 1]
    colours = np.array(row["Mesh3D:vertex_colors"], dtype=np.uint32)
    rgb = np.stack([(colours >> s) & 255 for s in (24, 16, 8)], axis=1)
    assert (rgb == plane_palette(2)[[2, 0, 1]]).all()
