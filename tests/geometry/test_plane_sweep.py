"""Tests of semstruct.geometry.plane_sweep (plane-sweep stereo, the ESTDepth stand-in)."""

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.geometry.plane_sweep import bilinear_sample, plane_sweep_depth, select_neighbours
from semstruct.types.fragments import FragmentSettings


@pytest.fixture(scope="module")
def fragment():
    return make_fragment_scene(0, np.random.default_rng(0), FragmentSettings(max_fragments=1)).fragments[0]


def test_depth_close_to_ground_truth(fragment):
    f = fragment
    for ref in (0, 4, 8):
        depth, conf = plane_sweep_depth(ref, f.colors, f.K, f.poses)
        assert depth.shape == conf.shape == f.depths.shape[1:] and depth.dtype == np.float32
        gt = f.depths[ref]
        valid = (depth > 0) & (gt > 0)
        # Measured on this room: 3–8 % median error on 70–90 % of the pixels.
        assert valid.mean() > 0.5
        assert np.median(np.abs(depth[valid] - gt[valid]) / gt[valid]) < 0.10
        assert ((conf > 0) == (depth > 0)).all()


def test_more_hypotheses_than_one_box_filter_takes(fragment):
    """OpenCV's binding filters at most 128 channels at once: 300 depth planes go through in three chunks."""
    f = fragment
    depth, _ = plane_sweep_depth(4, f.colors, f.K, f.poses, n_depths=300)
    gt = f.depths[4]
    valid = (depth > 0) & (gt > 0)
    assert valid.mean() > 0.5
    assert np.median(np.abs(depth[valid] - gt[valid]) / gt[valid]) < 0.10


def test_bilinear_sample_matches_scipy_inside_and_clamps_outside():
    rng = np.random.default_rng(3)
    image = rng.random((7, 11)).astype(np.float32)
    u = rng.uniform(-2.0, 12.0, (5, 40)).astype(np.float32)
    v = rng.uniform(-2.0, 8.0, (5, 40)).astype(np.float32)
    expected = map_coordinates(image.astype(np.float64), [v.ravel(), u.ravel()], order=1, mode="nearest").reshape(u.shape)
    got = bilinear_sample(image, u, v)
    assert got.shape == u.shape and got.dtype == np.float32
    np.testing.assert_allclose(got, expected, atol=1e-5)
    # grid points are the pixels themselves
    vv, uu = np.mgrid[0:7, 0:11].astype(np.float32)
    np.testing.assert_allclose(bilinear_sample(image, uu, vv), image, atol=1e-6)


def test_textureless_views_are_invalid(fragment):
    f = fragment
    flat = np.full_like(f.colors, 128)
    depth, conf = plane_sweep_depth(0, flat, f.K, f.poses)
    assert (depth == 0).all() and (conf == 0).all()


def test_neighbours_and_validation(fragment):
    assert select_neighbours(0, 9, 2).tolist() == [1, 2]
    assert select_neighbours(4, 9, 4).tolist() == [2, 3, 5, 6]
    assert select_neighbours(8, 9, 3).tolist() == [5, 6, 7]
    f = fragment
    with pytest.raises(ValueError):
        plane_sweep_depth(0, f.colors, f.K, f.poses[:3])
    with pytest.raises(ValueError):
        plane_sweep_depth(0, f.colors, f.K, f.poses, window=4)
    with pytest.raises(ValueError):
        plane_sweep_depth(0, f.colors, f.K, f.poses, depth_range=(2.0, 1.0))
