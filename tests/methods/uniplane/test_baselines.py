"""Tests of semstruct.methods.uniplane.baselines (the Table 2.1 baseline pipelines)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.methods.uniplane.baselines import (
    depth_peac_planes,
    fragment_mesh,
    planarrecon_planes,
    scaled_min_inliers,
    tsdf_ransac_planes,
)
from semstruct.types.fragments import FragmentSettings
from semstruct.types.plane_set import PlaneSet


@pytest.fixture(scope="module")
def room():
    return make_fragment_scene(0, np.random.default_rng(0), FragmentSettings())


def _big_planes(room, min_points=150):
    ids, counts = np.unique(room.gt_labels, return_counts=True)
    return ids[counts >= min_points]


def _recall(room, ps: PlaneSet, angle_deg=10.0, offset=0.1):
    """Fraction of the big GT planes with a predicted plane within ``angle_deg`` and ``offset``."""
    found = []
    for g in _big_planes(room):
        t = room.scene.planes[g - 1]
        cos = ps.planes[:, :3] @ t[:3]
        close = (np.abs(cos) > np.cos(np.radians(angle_deg))) & (np.abs(np.sign(cos) * ps.planes[:, 3] - t[3]) < offset)
        found.append(bool(close.any()))
    return float(np.mean(found))


def _gt_attributes(room, rng, noise=(0.02, 0.02, 0.05)):
    planes = room.scene.planes
    preds = []
    for f in room.fragments:
        lab = f.labels.reshape(-1)
        keep = lab > 0
        c, g = f.centers()[keep], lab[keep]
        n = planes[g - 1, :3] + rng.normal(0, noise[0], (len(g), 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        d = planes[g - 1, 3] + rng.normal(0, noise[1], len(g))
        means = {k: c[g == k].mean(0) for k in np.unique(g)}
        pc = np.array([means[k] for k in g]) + rng.normal(0, noise[2], (len(g), 3))
        preds.append((c, n, d, pc))
    return preds


def test_fragment_mesh_keeps_band_crossings(room):
    f = room.fragments[0]
    v, faces, n = fragment_mesh(f.tsdf, f.origin, f.voxel_size)
    assert len(v) > 100 and faces.max() < len(v)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # Kept vertices lie on the observed surface (the phantom back side is dropped).
    dist, _ = cKDTree(np.vstack([f2.centers()[f2.occupancy.reshape(-1)] for f2 in room.fragments])).query(v)
    assert np.percentile(dist, 95) < f.voxel_size
    assert len(fragment_mesh(np.ones((4, 4, 4)), np.zeros(3), 0.1)[0]) == 0
    assert scaled_min_inliers(0.04) == 200 and scaled_min_inliers(0.16) == 13


def test_tsdf_ransac_on_ground_truth_tsdf(room):
    ps = tsdf_ransac_planes(room.fragments, [f.tsdf for f in room.fragments])
    assert isinstance(ps, PlaneSet) and len(ps.planes) >= 5
    # Measured: 17 planes, 88 % of the vertices labelled, 6 of the 10 big planes.
    assert (ps.labels > 0).mean() > 0.7
    assert _recall(room, ps) >= 0.5
    pts, lab = ps.points[ps.labels > 0], ps.labels[ps.labels > 0]
    residual = np.abs(np.einsum("ij,ij->i", pts, ps.planes[lab - 1, :3]) - ps.planes[lab - 1, 3])
    assert residual.max() < 0.25
    with pytest.raises(ValueError):
        tsdf_ransac_planes(room.fragments, [room.fragments[0].tsdf])


def test_planarrecon_on_noisy_ground_truth_attributes(room):
    preds = _gt_attributes(room, np.random.default_rng(0))
    ps = planarrecon_planes(preds, voxel_size=room.settings.voxel_size)
    # Measured: 14 planes, every big plane recovered.
    assert _recall(room, ps) >= 0.9
    as_dicts = [dict(centers=c, normals=n, offsets=d, plane_centers=pc, weights=np.ones(len(d))) for c, n, d, pc in preds]
    ps2 = planarrecon_planes(as_dicts, voxel_size=room.settings.voxel_size)
    assert len(ps2.planes) == len(ps.planes)
    with pytest.raises(ValueError):
        planarrecon_planes([preds[0][:2]], voxel_size=0.16)


def test_depth_peac_with_perfect_and_stereo_depth(room):
    perfect = depth_peac_planes(room.fragments, lambda f, v: f.depths[v])
    # Measured: 16 planes, 8 of the 10 big planes.
    assert _recall(room, perfect) >= 0.6
    stereo = depth_peac_planes(room.fragments[:1])
    assert len(stereo.planes) >= 1
    dist, _ = cKDTree(room.gt_points).query(stereo.points)
    assert np.median(dist) < 0.15
