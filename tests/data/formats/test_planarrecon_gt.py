"""Tests for semstruct.data.formats.planarrecon_gt (PlanarRecon's released GT layout)."""

import pickle

import numpy as np
import pytest

from semstruct.data.formats.planarrecon_gt import (
    PlanarReconFormatError,
    read_fragments,
    read_planarrecon_annotation,
    read_voxel_indices,
    write_fragments,
    write_planarrecon_annotation,
    write_voxel_indices,
)


def _planes():
    normals = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 0.6, 0.8]])
    offsets = np.array([2.0, 0.5, 1.0])
    rng = np.random.default_rng(0)
    points = [rng.normal(size=(n, 3)) for n in (5, 7, 3)]
    return normals, offsets, points


def test_round_trip_and_planarrecon_parameters(tmp_path):
    normals, offsets, points = _planes()
    folder = write_planarrecon_annotation(tmp_path / "scene0000_00", normals, offsets, points)
    # PlanarRecon's p with p·x = 1: a point n·d on the plane satisfies it.
    p = np.load(folder / "planes.npy")
    np.testing.assert_allclose(np.einsum("ij,ij->i", p, normals * offsets[:, None]), 1.0)
    ann = read_planarrecon_annotation(tmp_path / "scene0000_00")
    np.testing.assert_allclose(ann.normals, normals)
    np.testing.assert_allclose(ann.offsets, offsets)
    np.testing.assert_allclose(ann.params, p)
    assert [q.shape for q in ann.points] == [q.shape for q in points]


def test_reads_a_file_written_like_generate_gt(tmp_path):
    """np.save of a list of equal-sized arrays gives a (K, N, 3) array, of a ragged list an object array."""
    folder = tmp_path / "s" / "annotation"
    folder.mkdir(parents=True)
    np.save(folder / "planes.npy", np.array([[0, 0, 0.5], [0.25, 0, 0]]))
    np.save(folder / "plane_points.npy", np.zeros((2, 4, 3)))
    ann = read_planarrecon_annotation(tmp_path / "s")
    np.testing.assert_allclose(ann.offsets, [2.0, 4.0])
    assert len(ann.points) == 2 and ann.points[0].shape == (4, 3)


def test_errors_name_the_file(tmp_path):
    with pytest.raises(PlanarReconFormatError, match="missing file.*planes.npy"):
        read_planarrecon_annotation(tmp_path)
    folder = tmp_path / "annotation"
    folder.mkdir()
    np.save(folder / "planes.npy", np.zeros((2, 4)))
    with pytest.raises(PlanarReconFormatError, match=r"planes.npy: expected \(K, 3\)"):
        read_planarrecon_annotation(tmp_path)
    np.save(folder / "planes.npy", np.array([[0, 0, 1.0], [0, 0, 0]]))
    np.save(folder / "plane_points.npy", np.zeros((2, 3, 3)))
    with pytest.raises(PlanarReconFormatError, match=r"planes \[1\] have zero parameters"):
        read_planarrecon_annotation(tmp_path)
    np.save(folder / "planes.npy", np.array([[0, 0, 1.0]]))
    with pytest.raises(PlanarReconFormatError, match="2 point sets for 1 planes"):
        read_planarrecon_annotation(tmp_path)
    with pytest.raises(ValueError, match="through the origin"):
        write_planarrecon_annotation(tmp_path / "x", [[0, 0, 1]], [0.0], [np.zeros((1, 3))])


def test_voxel_indices_and_fragments_round_trip(tmp_path):
    indices = np.full((4, 5, 6), -1)
    indices[1, 2, 3] = 7
    write_voxel_indices(tmp_path, indices)
    np.testing.assert_array_equal(read_voxel_indices(tmp_path), indices)
    frags = [{"scene": "scene0000_00", "fragment_id": 0, "image_ids": list(range(9)),
              "vol_origin": np.zeros(3, np.float32), "vol_dim": np.array([4, 5, 6]), "voxel_size": 0.04}]
    write_fragments(tmp_path, frags)
    back = read_fragments(tmp_path)
    assert back[0]["image_ids"] == list(range(9)) and back[0]["voxel_size"] == 0.04
    with (tmp_path / "fragments.pkl").open("wb") as f:
        pickle.dump([{"scene": "s"}], f)
    with pytest.raises(PlanarReconFormatError, match="fragment 0 lacks"):
        read_fragments(tmp_path)
    with pytest.raises(PlanarReconFormatError, match="missing file"):
        read_voxel_indices(tmp_path / "nowhere")
