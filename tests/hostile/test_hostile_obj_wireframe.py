"""Hostile OBJ wireframes: every refusal names the file and the line (or byte) of the bad entry."""

import pytest

from semstruct.data.formats.obj_wireframe import ObjWireframeError, read_obj_wireframe
from semstruct.data.formats.wireframe_pool_dir import read_pool_dir


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"v 0 0 0\nv 1 1 1\nl 1 3\n", r":3: vertex index 3 out of range, the file defines 2 vertices"),
        (b"v 0 0 0\nl 1 -2\n", r":2: relative vertex index -2 out of range"),
        (b"v 0 0 0\nl 0 1\n", r":2: vertex index 0 is invalid"),
        (b"v 0 0 nan\n", r":1: non-finite coordinate in '0 0 nan'"),
        (b"v 0 0 inf\n", r":1: non-finite coordinate"),
        (b"v 0 0\n", r":1: 'v' record needs 3 coordinates, got 2"),
        (b"v 0 0 0\nl 1\n", r":2: 'l' record needs at least 2 vertex indices"),
        (b"v 0 0 0\nl 1 x\n", r":2: non-numeric vertex index 'x'"),
        (b"v 0 0 0\n# caf\xe9\n", r": not UTF-8 text: byte 0xe9 at position 13 \(line 2\)"),
    ],
)
def test_bad_entries_name_file_and_line(tmp_path, content, message):
    path = tmp_path / "w.obj"
    path.write_bytes(content)
    with pytest.raises(ObjWireframeError, match=rf"^{path}{message}"):
        read_obj_wireframe(path)


def test_a_pool_folder_names_the_bad_file(tmp_path):
    (tmp_path / "b1").mkdir()
    (tmp_path / "b1" / "gt.obj").write_text("v 0 0 0\nv 1 0 0\nl 1 2\n")
    (tmp_path / "b1" / "pred.obj").write_bytes(b"\xff\xfe")
    with pytest.raises(ObjWireframeError, match=r"b1/pred\.obj: not UTF-8 text: byte 0xff at position 0"):
        read_pool_dir(tmp_path)
