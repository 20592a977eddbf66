"""The §7.1 query network as a model file: written, read back with ``weights_only``, refused when it is not one."""

import numpy as np
import pytest
import torch

from semstruct.core.checkpoint import CheckpointError, load_checkpoint
from semstruct.methods.ominiplane.artifacts import FORMAT, load_query_net, save_query_net
from semstruct.methods.ominiplane.model import PlaneQueryNet, RansacSettings, predict_masks
from semstruct.types.point_cloud import PointCloud

RANSAC = RansacSettings(threshold=0.03, max_iterations=50, class_thresh=0.4, mask_thresh=0.6, min_points=12)
N_SEMANTIC = 5


def _net(seed=0, in_dim=7 + N_SEMANTIC):
    torch.manual_seed(seed)
    return PlaneQueryNet(in_dim, n_queries=6, width=16).eval()


def _cloud(n=200, seed=1):
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    zeros = np.zeros(n, np.int64)
    return PointCloud(points=rng.normal(size=(n, 3)), normals=normals, semantics=rng.integers(0, N_SEMANTIC, n), plane_ids=zeros, frame=zeros, pixel=zeros)


def _save(path, net, **overrides):
    kwargs = dict(n_semantic=N_SEMANTIC, use_normals=True, pixel_stride=3, max_points=999, ransac=RANSAC, trained_on="2 synthetic rooms")
    return save_query_net(path, net, **(kwargs | overrides))


def test_round_trip_gives_the_same_network_and_settings(tmp_path):
    net = _net()
    path = _save(tmp_path / "models" / "ominiplane.pt", net)
    assert sorted(p.name for p in path.parent.iterdir()) == ["ominiplane.pt"]  # no partial file left
    blob = load_checkpoint(path, "test", fmt=FORMAT)
    assert blob["config"] == {"in_dim": 7 + N_SEMANTIC, "n_queries": 6, "width": 16}
    saved = load_query_net(path)
    assert (saved.n_semantic, saved.use_normals, saved.pixel_stride, saved.max_points) == (N_SEMANTIC, True, 3, 999)
    assert saved.ransac == RANSAC and saved.trained_on == "2 synthetic rooms" and not saved.net.training
    cloud = _cloud()
    for a, b in zip(predict_masks(net, cloud, N_SEMANTIC), predict_masks(saved.net, cloud, N_SEMANTIC)):
        np.testing.assert_array_equal(a, b)
    # a different network gives different masks: the weights, not only the shapes, came back
    assert not np.allclose(predict_masks(_net(seed=5), cloud, N_SEMANTIC)[0], predict_masks(saved.net, cloud, N_SEMANTIC)[0])


def test_files_that_are_not_a_query_network_are_refused_naming_them(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        load_query_net(tmp_path / "missing.pt")
    other = tmp_path / "other.pt"
    torch.save({"format": "something else", "state_dict": {}}, other)
    with pytest.raises(CheckpointError, match=r"other\.pt is not a OminiPlane query network file.*expected format"):
        load_query_net(other)
    # features of 7 + 5 columns cannot come from a network told it saw 9 semantic classes
    wrong = _save(tmp_path / "wrong.pt", _net(), n_semantic=9)
    with pytest.raises(CheckpointError, match=r"wrong\.pt.*in_dim 12 does not fit 9 semantic classes"):
        load_query_net(wrong)
    blob = torch.load(_save(tmp_path / "cut.pt", _net()), weights_only=True)
    blob["config"]["width"] = 32
    torch.save(blob, tmp_path / "cut.pt")
    with pytest.raises(CheckpointError, match=r"cut\.pt.*do not fit"):
        load_query_net(tmp_path / "cut.pt")
