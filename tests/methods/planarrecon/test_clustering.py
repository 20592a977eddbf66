"""Tests of semstruct.methods.planarrecon.clustering (PlanarRecon's mean-shift grouping)."""

import numpy as np
import pytest

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.methods.planarrecon.clustering import mean_shift, mean_shift_planes
from semstruct.metrics.segmentation import plane_segmentation_metrics
from semstruct.types.fragments import FragmentSettings


@pytest.fixture(scope="module")
def room():
    return make_fragment_scene(0, np.random.default_rng(0), FragmentSettings(max_fragments=1))


def _three_plane_votes(room, rng, noise=(0.02, 0.02, 0.05)):
    frag = room.fragments[0]
    lab = frag.labels.reshape(-1)
    centers = frag.centers()
    ids, counts = np.unique(lab[lab > 0], return_counts=True)
    planes = room.scene.planes
    # Three big planes with pairwise different normals.
    chosen = []
    for k in ids[np.argsort(-counts)]:
        if all(abs(planes[k - 1, :3] @ planes[j - 1, :3]) < 0.9 for j in chosen):
            chosen.append(int(k))
        if len(chosen) == 3:
            break
    keep = np.isin(lab, chosen)
    c, gt = centers[keep], lab[keep]
    n = planes[gt - 1, :3] + rng.normal(0, noise[0], (len(gt), 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = planes[gt - 1, 3] + rng.normal(0, noise[1], len(gt))
    means = {k: c[gt == k].mean(0) for k in chosen}
    pc = np.array([means[k] for k in gt]) + rng.normal(0, noise[2], (len(gt), 3))
    return c, n, d, pc, gt, planes[np.array(chosen) - 1]


def test_recovers_three_planes(room):
    rng = np.random.default_rng(1)
    c, n, d, pc, gt, gt_planes = _three_plane_votes(room, rng)
    out = mean_shift_planes(c, n, d, pc, voxel_size=0.16)
    assert len(out.planes) == 3
    m = plane_segmentation_metrics(gt, out.labels)
    assert m["voi"] < 0.3 and m["ri"] > 0.95
    assert (out.labels > 0).mean() > 0.9
    for k in range(1, 4):
        truth = gt_planes[np.argmax(np.abs(gt_planes[:, :3] @ out.planes[k - 1, :3]))]
        sign = np.sign(truth[:3] @ out.planes[k - 1, :3])
        assert abs(truth[:3] @ out.planes[k - 1, :3]) > 0.99
        assert abs(sign * out.planes[k - 1, 3] - truth[3]) < 0.05


def test_noisier_votes_leave_voxels_unassigned(room):
    # PlanarRecon's 1/(dist + 0.01) >= 7 rule rejects votes far from every mode.
    c, n, d, pc, gt, _ = _three_plane_votes(room, np.random.default_rng(1), noise=(0.05, 0.02, 0.1))
    out = mean_shift_planes(c, n, d, pc, voxel_size=0.16)
    assert len(out.planes) == 3
    assert 0.4 < (out.labels > 0).mean() < 0.95
    loose = mean_shift_planes(c, n, d, pc, voxel_size=0.16, assign_inv_threshold=0.0)
    assert (loose.labels > 0).all()


def test_refit_and_min_voxels(room):
    rng = np.random.default_rng(2)
    c, n, d, pc, gt, _ = _three_plane_votes(room, rng)
    out = mean_shift_planes(c, n, d, pc, voxel_size=0.16, refit=True)
    assert len(out.planes) == 3
    none = mean_shift_planes(c, n, d, pc, voxel_size=0.16, min_voxels=10**6)
    assert len(none.planes) == 0 and (none.labels == 0).all()


def test_planarrecon_grid_seeds_agree(room):
    c, n, d, pc, gt, _ = _three_plane_votes(room, np.random.default_rng(4))
    grid = mean_shift_planes(c, n, d, pc, voxel_size=0.16, seeding="grid")
    bins = mean_shift_planes(c, n, d, pc, voxel_size=0.16)
    assert len(grid.planes) == len(bins.planes) == 3
    assert plane_segmentation_metrics(grid.labels, bins.labels)["voi"] < 0.1


def test_cluster_count_matches_sklearn():
    sklearn_cluster = pytest.importorskip("sklearn.cluster")
    rng = np.random.default_rng(3)
    centres = rng.uniform(0, 1, (4, 6)) * 3
    x = np.vstack([cc + rng.normal(0, 0.05, (150, 6)) for cc in centres])
    ours = mean_shift(x, bandwidth=0.4, kernel="flat", min_count_init=0, min_count_final=0)
    ref = sklearn_cluster.MeanShift(bandwidth=0.4, bin_seeding=True).fit(x)
    assert len(ours) == len(ref.cluster_centers_) == 4
    # Same modes up to order.
    dist = np.linalg.norm(ours[:, None] - ref.cluster_centers_[None], axis=2)
    assert dist.min(1).max() < 0.05


def test_empty_and_validation():
    out = mean_shift_planes(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), voxel_size=0.1)
    assert len(out.planes) == 0
    with pytest.raises(ValueError):
        mean_shift_planes(np.zeros((3, 3)), np.zeros((2, 3)), np.zeros(3), np.zeros((3, 3)), voxel_size=0.1)
    with pytest.raises(ValueError):
        mean_shift(np.zeros((3, 2)), kernel="box")
