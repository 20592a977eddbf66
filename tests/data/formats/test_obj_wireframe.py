import numpy as np
import pytest

from semstruct.data.formats.obj_wireframe import ObjWireframeError, read_obj_wireframe, write_obj_wireframe
from semstruct.data.synth.buildings import random_building, random_scene
from semstruct.types.wireframe import Wireframe


def write(tmp_path, text, name="wf.obj"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("seed", range(3))
def test_round_trip(tmp_path, seed):
    wf = random_building(np.random.default_rng(seed))
    path = tmp_path / "house.obj"
    write_obj_wireframe(path, wf, comment=f"house\nseed {seed}")
    back = read_obj_wireframe(path)
    np.testing.assert_allclose(back.vertices, wf.vertices, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(back.edges, wf.edges)
    text = path.read_text()
    assert text.startswith("# house\n# seed")
    assert text.count("\nl ") == wf.n_edges


def test_round_trip_large_coordinates(tmp_path):
    # UTM-sized coordinates still keep micrometre precision
    wf = random_scene(np.random.default_rng(0), 50)
    wf = Wireframe(wf.vertices + [6.5e5, 6.6e6, 30.0], wf.edges)
    write_obj_wireframe(tmp_path / "s.obj", wf)
    back = read_obj_wireframe(tmp_path / "s.obj")
    np.testing.assert_allclose(back.vertices, wf.vertices, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(back.edges, wf.edges)


def test_empty_wireframe_round_trip(tmp_path):
    write_obj_wireframe(tmp_path / "e.obj", Wireframe(np.zeros((0, 3)), np.zeros((0, 2))))
    back = read_obj_wireframe(tmp_path / "e.obj")
    assert back.vertices.shape == (0, 3) and back.edges.shape == (0, 2)


def test_polylines_comments_and_other_records(tmp_path):
    text = """# Building3D style
o roof
v 0 0 0
v 1 0 0  # inline comment
v 1 1 0 1.0
vn 0 0 1
vt 0.5 0.5

v 0 1 0 0.2 0.3 0.4
f 1 2 3
l 1 2 3 4 1
g walls
l 1/1 3/2
s off
"""
    wf = read_obj_wireframe(write(tmp_path, text))
    np.testing.assert_array_equal(wf.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    np.testing.assert_array_equal(wf.edges, [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]])


def test_negative_indices_are_relative_to_vertices_so_far(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nl -2 -1\nv 2 0 0\nl -1 -2 1\n"
    wf = read_obj_wireframe(write(tmp_path, text))
    np.testing.assert_array_equal(wf.edges, [[0, 1], [2, 1], [1, 0]])


def test_forward_positive_reference(tmp_path):
    wf = read_obj_wireframe(write(tmp_path, "v 0 0 0\nl 1 2\nv 1 0 0\n"))
    np.testing.assert_array_equal(wf.edges, [[0, 1]])


def test_missing_file_names_it(tmp_path):
    path = tmp_path / "nope.obj"
    with pytest.raises(FileNotFoundError, match="nope.obj"):
        read_obj_wireframe(path)


@pytest.mark.parametrize(
    "text, line, message",
    [
        ("v 0 0 0\nv 1 0\n", 2, "needs 3 coordinates"),
        ("v 0 0 0\n\nv 1 a 0\n", 3, "non-numeric coordinate"),
        ("v 0 0 0\nv 1 0 0\nl 1 x\n", 3, "non-numeric vertex index"),
        ("v 0 0 0\nv 1 0 0\n# c\nl 1 3\n", 4, "index 3 out of range"),
        ("v 0 0 0\nv 1 0 0\nl 1 -3\n", 3, "relative vertex index -3 out of range"),
        ("v 0 0 0\nv 1 0 0\nl 0 1\n", 3, "index 0 is invalid"),
        ("v 0 0 0\nl 1\n", 2, "at least 2 vertex indices"),
        ("v 0 0 nan\n", 1, "non-finite"),
    ],
)
def test_errors_name_file_and_line(tmp_path, text, line, message):
    path = write(tmp_path, text, name="bad.obj")
    with pytest.raises(ObjWireframeError, match=message) as info:
        read_obj_wireframe(path)
    assert str(info.value).startswith(f"{path}:{line}: ")
    assert isinstance(info.value, ValueError)
