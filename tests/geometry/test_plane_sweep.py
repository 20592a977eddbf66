"""Tests of semstruct.geometry.plane_sweep (plane-sweep stereo, the ESTDepth stand-in)."""

import numpy as np
import pytest

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.geometry.plane_sweep import plane_sweep_depth, select_neighbours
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
