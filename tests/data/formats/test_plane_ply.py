import numpy as np
import pytest
import trimesh

from semstruct.data.formats.plane_ply import (
    MAX_PLANE_ID,
    PlaneMeshFormatError,
    decode_plane_colors,
    encode_plane_colors,
    read_plane_mesh_ply,
    write_plane_mesh_ply,
)


def test_encoding_matches_planarrecon_formula_by_hand():
    # project id p is PlanarRecon id p - 1, code v = (p - 1 + 1) * 100 = 100 p
    # p=1: v=100 -> (0, 0, 100); p=2: v=200 -> (0, 0, 200);
    # p=655: v=65500 -> R=0, G=65500 // 256 = 255, B=65500 % 256 = 220; p=0: white
    rgb = encode_plane_colors(np.array([1, 2, 655, 0]))
    assert rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb, [[0, 0, 100], [0, 0, 200], [0, 255, 220], [255, 255, 255]])
    # PlanarRecon's decoding: (R * 65536 + G * 256 + B) // 100 - 1, then + 1 for project ids
    np.testing.assert_array_equal(decode_plane_colors(rgb), [1, 2, 655, 0])
    planarrecon_ids = (rgb[:3].astype(int) @ [65536, 256, 1]) // 100 - 1
    np.testing.assert_array_equal(planarrecon_ids, [0, 1, 654])


def test_encoding_reaches_three_bytes_and_rejects_overflow():
    rgb = encode_plane_colors(np.array([MAX_PLANE_ID, 1000]))
    # 100 * 167772 = 16777200 = (255, 255, 240), distinct from white; 100000 = (1, 134, 160)
    np.testing.assert_array_equal(rgb, [[255, 255, 240], [1, 134, 160]])
    np.testing.assert_array_equal(decode_plane_colors(rgb), [MAX_PLANE_ID, 1000])
    with pytest.raises(ValueError, match="0..167772"):
        encode_plane_colors(np.array([MAX_PLANE_ID + 1]))
    with pytest.raises(ValueError):
        encode_plane_colors(np.array([-1]))
    with pytest.raises(ValueError, match="integer"):
        encode_plane_colors(np.array([1.5]))


def test_decode_rejects_colours_outside_the_encoding():
    assert decode_plane_colors(np.array([[0, 0, 0]]))[0] == 0  # PlanarRecon id -1: no plane
    with pytest.raises(ValueError, match=r"RGB \(12, 34, 56\)"):
        decode_plane_colors(np.array([[0, 0, 100], [12, 34, 56]]))


def _mixed_mesh():
    rng = np.random.default_rng(0)
    vertices = rng.normal(size=(9, 3)).astype(np.float32).astype(np.float64)
    faces = np.array([[0, 1, 2], [2, 1, 3], [4, 5, 6], [6, 7, 8], [8, 0, 4]])
    ids = np.array([0, 3, 3, 1, 655, 0, 2, MAX_PLANE_ID, 1])
    return vertices, faces, ids


def test_round_trip_is_exact_and_keeps_vertex_order(tmp_path):
    vertices, faces, ids = _mixed_mesh()
    # vertex 8 duplicates vertex 0's position: a processing reader would merge them
    vertices[8] = vertices[0]
    path = write_plane_mesh_ply(tmp_path / "planes.ply", vertices, faces, ids)
    header = path.read_bytes().split(b"end_header\n")[0].decode()
    assert "format binary_little_endian 1.0" in header
    assert "property uchar red" in header and "alpha" not in header
    assert "property list uchar int vertex_indices" in header

    v, f, p = read_plane_mesh_ply(path)
    assert v.dtype == np.float64 and f.dtype == np.int64 and p.dtype == np.int64
    np.testing.assert_array_equal(v, vertices)
    np.testing.assert_array_equal(f, faces)
    np.testing.assert_array_equal(p, ids)


def test_reads_planarrecon_style_file_written_by_trimesh(tmp_path):
    # trimesh's exporter (used by PlanarRecon's generate_gt) adds an alpha channel
    vertices, faces, ids = _mixed_mesh()
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.visual.vertex_colors = np.column_stack([encode_plane_colors(ids), np.full(len(ids), 255)])
    mesh.export(tmp_path / "gt.ply")
    _, _, p = read_plane_mesh_ply(tmp_path / "gt.ply")
    np.testing.assert_array_equal(p, ids)


def test_mesh_without_vertex_colours_names_the_file(tmp_path):
    vertices, faces, _ = _mixed_mesh()
    trimesh.Trimesh(vertices, faces, process=False).export(tmp_path / "plain.ply")
    with pytest.raises(PlaneMeshFormatError, match=r"plain\.ply.*no vertex colours"):
        read_plane_mesh_ply(tmp_path / "plain.ply")


def test_rgb_coloured_mesh_and_bad_files_name_the_file(tmp_path):
    vertices, faces, _ = _mixed_mesh()
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.visual.vertex_colors = np.tile([[12, 34, 56, 255]], (len(vertices), 1))
    mesh.export(tmp_path / "rgb.ply")
    with pytest.raises(PlaneMeshFormatError, match=r"rgb\.ply.*not PlanarRecon plane codes"):
        read_plane_mesh_ply(tmp_path / "rgb.ply")
    (tmp_path / "junk.ply").write_bytes(b"not a ply at all")
    with pytest.raises(PlaneMeshFormatError, match=r"junk\.ply"):
        read_plane_mesh_ply(tmp_path / "junk.ply")
    with pytest.raises(FileNotFoundError, match=r"absent\.ply"):
        read_plane_mesh_ply(tmp_path / "absent.ply")


def test_write_validates_inputs(tmp_path):
    vertices, faces, ids = _mixed_mesh()
    with pytest.raises(ValueError, match="face indices"):
        write_plane_mesh_ply(tmp_path / "a.ply", vertices, faces + 5, ids)
    with pytest.raises(ValueError, match="vertex_plane_ids"):
        write_plane_mesh_ply(tmp_path / "a.ply", vertices, faces, ids[:-1])
    with pytest.raises(ValueError, match="0..167772"):
        write_plane_mesh_ply(tmp_path / "a.ply", vertices, faces, ids + MAX_PLANE_ID)
