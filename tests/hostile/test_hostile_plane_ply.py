"""Hostile plane-mesh PLY files: truncated bodies, face indices past the vertices, non-finite vertices, no faces."""

import numpy as np
import pytest

from semstruct.data.formats.plane_ply import PlaneMeshFormatError, read_plane_mesh_ply, write_plane_mesh_ply

HEADER = (
    "ply\nformat ascii 1.0\nelement vertex 3\n"
    "property float x\nproperty float y\nproperty float z\n"
    "property uchar red\nproperty uchar green\nproperty uchar blue\n"
    "element face {faces}\nproperty list uchar int vertex_indices\nend_header\n"
)
VERTICES = "0 0 0 0 0 100\n1 0 0 0 0 100\n0 1 0 0 0 100\n"


def _ascii(tmp_path, body, faces=1):
    path = tmp_path / "mesh.ply"
    path.write_text(HEADER.format(faces=faces) + body)
    return path


@pytest.mark.parametrize(
    ("body", "faces", "message"),
    [
        (VERTICES + "3 0 1 7\n", 1, r"face 0 has vertex indices \[0, 1, 7\], outside 0\.\.2"),
        (VERTICES + "3 0 1 2\n3 0 1 -1\n", 2, r"face 1 has vertex indices \[0, 1, -1\], outside 0\.\.2"),
        ("0 0 0 0 0 100\n1 0 nan 0 0 100\n0 1 0 0 0 100\n3 0 1 2\n", 1, r"vertex 1 has a non-finite coordinate"),
        (VERTICES, 0, r"expected a PLY mesh with faces, got a PointCloud"),
        (VERTICES[:20], 1, r"truncated: the header declares 3 vertex, 1 face \(4 lines\), the file holds 2"),
        (VERTICES, 1, r"truncated: the header declares 3 vertex, 1 face \(4 lines\), the file holds 3"),
        ("", 1, r"truncated"),
    ],
)
def test_nonsense_is_refused_naming_file_and_entry(tmp_path, body, faces, message):
    path = _ascii(tmp_path, body, faces)
    with pytest.raises(PlaneMeshFormatError, match=rf"^{path}: {message}"):
        read_plane_mesh_ply(path)


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.99])
def test_truncated_binary_file_says_so(tmp_path, keep):
    path = write_plane_mesh_ply(tmp_path / "mesh.ply", np.random.default_rng(0).random((9, 3)), np.arange(9).reshape(3, 3), np.arange(9) % 3)
    data = path.read_bytes()
    body = data.index(b"end_header\n") + 11
    path.write_bytes(data[: body + int((len(data) - body) * keep)])
    with pytest.raises(PlaneMeshFormatError, match=rf"^{path}: unreadable PLY \(PLY is unexpected length"):
        read_plane_mesh_ply(path)


@pytest.mark.parametrize("content", [b"", b"solid stl\n", b"ply\nformat ascii 1.0\n"])
def test_not_a_ply(tmp_path, content):
    path = tmp_path / "mesh.ply"
    path.write_bytes(content)
    with pytest.raises(PlaneMeshFormatError, match=rf"^{path}: not a PLY file"):
        read_plane_mesh_ply(path)


def test_an_empty_mesh_is_refused(tmp_path):
    path = tmp_path / "mesh.ply"
    path.write_text(HEADER.replace("element vertex 3", "element vertex 0").format(faces=0))
    with pytest.raises(PlaneMeshFormatError, match=rf"^{path}: expected a PLY mesh with faces"):
        read_plane_mesh_ply(path)


def test_a_complete_file_still_reads(tmp_path):
    vertices, faces, ids = read_plane_mesh_ply(_ascii(tmp_path, VERTICES + "3 0 1 2\n"))
    assert vertices.shape == (3, 3) and faces.tolist() == [[0, 1, 2]] and ids.tolist() == [1, 1, 1]
