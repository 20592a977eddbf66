"""Chapter 2 data: fragments, voxel ground truth, evaluation reference, ScanNet/PlanarRecon export."""

import numpy as np
import pytest

from semstruct.data.formats.planarrecon_gt import read_fragments, read_planarrecon_annotation, read_voxel_indices
from semstruct.data.formats.scannet import read_scannet_scene
from semstruct.data.synth.plane_fragments import make_fragment_scene, make_fragment_set, write_fragment_scene
from semstruct.geometry.camera import backproject
from semstruct.types.fragments import FragmentSettings


@pytest.fixture(scope="module")
def room():
    return make_fragment_scene(0, np.random.default_rng(3), FragmentSettings(max_fragments=2))


def test_fragments_have_nine_keyframes_and_consistent_shapes(room):
    assert 1 <= len(room.fragments) <= 2
    for frag in room.fragments:
        assert frag.colors.shape == (9, 60, 80, 3) and frag.depths.shape == (9, 60, 80)
        assert frag.labels.shape == frag.occupancy.shape == frag.tsdf.shape
        assert np.all(np.diff(frag.frame_ids) > 0)


def test_labels_only_on_occupied_voxels_and_near_their_plane(room):
    s = room.settings
    for frag in room.fragments:
        labels = frag.labels.reshape(-1)
        assert np.all(labels[~frag.occupancy.reshape(-1)] == 0)
        planar = labels > 0
        assert planar.sum() > 0.5 * frag.occupancy.sum()
        plane = room.scene.planes[labels[planar] - 1]
        distance = np.abs(np.sum(frag.centers()[planar] * plane[:, :3], axis=1) - plane[:, 3])
        # the nearest plane sample lies within the cut-off, so the plane itself is no farther
        assert distance.max() <= s.label_cutoff + 1e-9


def test_occupied_voxels_lie_near_the_observed_surface(room):
    frag = room.fragments[0]
    surface = np.vstack([backproject(d, frag.K, p)[0] for d, p in zip(frag.depths, frag.poses)])
    from scipy.spatial import cKDTree

    dist = cKDTree(surface).query(frag.centers()[frag.occupancy.reshape(-1)])[0]
    assert np.quantile(dist, 0.95) < room.settings.trunc_voxels * frag.voxel_size + frag.voxel_size


def test_gt_points_carry_plane_ids_and_lie_on_their_planes(room):
    assert room.gt_labels.min() >= 1
    plane = room.scene.planes[room.gt_labels - 1]
    residual = np.abs(np.sum(room.gt_points * plane[:, :3], axis=1) - plane[:, 3])
    assert np.quantile(residual, 0.99) < 1e-3


def test_export_reads_back_in_both_layouts(room, tmp_path):
    folder = write_fragment_scene(room, tmp_path, "scene0000_00")
    scan = read_scannet_scene(folder)
    assert len(scan) == 9 * len(room.fragments)
    gt_dir = tmp_path / "planes_9" / "scene0000_00"
    offset = np.loadtxt(gt_dir / "world_offset.txt")
    np.testing.assert_allclose(scan.poses[0][:3, 3] - offset, room.fragments[0].poses[0][:3, 3], atol=1e-9)
    ann = read_planarrecon_annotation(gt_dir)
    assert len(ann.normals) == len(room.scene.planes) and np.all(ann.offsets > 0)
    # the exported planes are the scene's, moved by the offset
    pts = [p - offset for p in ann.points]
    for k in range(len(ann.normals)):
        assert np.abs(pts[k] @ ann.normals[k] - (ann.offsets[k] - ann.normals[k] @ offset)).max() < 1e-6
    frags = read_fragments(gt_dir)
    assert [f["image_ids"] for f in frags] == [f.frame_ids.tolist() for f in room.fragments]
    np.testing.assert_array_equal(read_voxel_indices(gt_dir), room.fragments[0].labels - 1)


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="voxel_size"):
        FragmentSettings(voxel_size=0)
    with pytest.raises(ValueError, match="n_rooms"):
        make_fragment_set(0, 0, FragmentSettings())
