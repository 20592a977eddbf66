import dataclasses
import itertools

import numpy as np
import pytest
import torch

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.methods.uniplane import (
    QueryOutput,
    UniPlaneConfig,
    UniPlaneNet,
    UniPlaneTrainSettings,
    assign_voxels,
    fragment_loss,
    fragment_targets,
    hungarian_match,
    local_planes,
    mask_classification_loss,
    matching_cost,
    merge_tracked,
    predict_fragment,
    query_track,
    track_match,
    train_uniplane,
    world_planes,
)
from semstruct.types.fragments import FragmentSettings
from semstruct.types.plane_set import PlaneSet

pytestmark = pytest.mark.trains

SMALL = UniPlaneConfig(alpha=0.5, feature_channels=16, width=16, trunk_layers=2, embed_dim=8, n_queries=12, decoder_layers=1)


@pytest.fixture(scope="module")
def room():
    return make_fragment_scene(0, np.random.default_rng(3), FragmentSettings(width=48, height=36, max_fragments=2))


def _constructed(seed: int = 0, q: int = 4, g: int = 3, m: int = 12):
    gen = torch.Generator().manual_seed(seed)
    class_logits = torch.randn(q, 2, generator=gen)
    mask_logits = 3 * torch.randn(m, q, generator=gen)
    labels = torch.arange(m) % g
    masks = (labels[:, None] == torch.arange(g)[None]).float()
    return class_logits, mask_logits, masks


def test_hungarian_matches_brute_force_over_permutations():
    for seed in range(5):
        class_logits, mask_logits, masks = _constructed(seed)
        cost = matching_cost(class_logits, mask_logits, masks).numpy()
        rows, cols = hungarian_match(class_logits, mask_logits, masks)
        best = min(sum(cost[p[j], j] for j in range(3)) for p in itertools.permutations(range(4), 3))
        assert len(rows) == 3 and sorted(cols) == [0, 1, 2]
        assert np.isclose(cost[rows, cols].sum(), best)


def test_mask_classification_loss_matches_hand_computation():
    class_logits = torch.tensor([[2.0, 0.0], [0.0, 1.0]])
    mask_logits = torch.tensor([[1.0, -1.0], [-2.0, 0.5]])  # (M=2, Q=2)
    masks = torch.tensor([[1.0], [0.0]])  # one GT plane holding voxel 0
    pred_planes, gt_planes = torch.tensor([[0.0, 0.0, 1.0, 0.5], [1.0, 0, 0, 0]]), torch.tensor([[0.0, 0.6, 0.8, 0.25]])
    out = mask_classification_loss(
        QueryOutput(class_logits, mask_logits, pred_planes, torch.zeros(2, 4)), masks, gt_planes, (np.array([0]), np.array([0]))
    )
    # query 0 → plane (weight 1), query 1 → no-object (weight 0.1); weighted mean of −log p
    nll0 = -np.log(np.exp(2) / (np.exp(2) + 1))
    nll1 = -np.log(np.e / (1 + np.e))
    assert np.isclose(out["cls"].item(), (nll0 + 0.1 * nll1) / 1.1, atol=1e-6)
    sig = 1 / (1 + np.exp(-np.array([1.0, -2.0])))
    bce = -(np.log(sig[0]) + np.log(1 - sig[1])) / 2
    dice = 1 - (2 * sig[0] + 1) / (sig.sum() + 1 + 1)
    assert np.isclose(out["bce"].item(), bce, atol=1e-6)
    assert np.isclose(out["dice"].item(), dice, atol=1e-6)
    assert np.isclose(out["plane"].item(), 0.6 + 0.2 + 0.25, atol=1e-6)


def test_mask_classification_loss_without_gt_is_all_no_object():
    class_logits, mask_logits, _ = _constructed()
    out = mask_classification_loss(
        QueryOutput(class_logits, mask_logits, torch.zeros(4, 4), torch.zeros(4, 4)), torch.zeros(12, 0), torch.zeros(0, 4), (np.zeros(0), np.zeros(0))
    )
    assert torch.isclose(out["cls"], torch.nn.functional.cross_entropy(class_logits, torch.ones(4, dtype=torch.long)))
    assert out["bce"] == 0 and out["plane"] == 0


def test_track_queries_are_matched_by_identity():
    class_logits, mask_logits, masks = _constructed(q=6)
    plane_ids = np.array([4, 7, 9])  # scene ids of the 3 GT masks
    queries, gts = track_match(class_logits, mask_logits, masks, plane_ids, track_ids=np.array([9, 5]))
    pairs = dict(zip(queries.tolist(), gts.tolist()))
    assert pairs[0] == 2 and 1 not in pairs  # track 0 keeps plane 9, track 1 (plane 5 gone) → no-object
    assert sorted(pairs.values()) == [0, 1, 2] and all(q >= 2 for q in pairs if q != 0)


def test_assign_voxels_keeps_confident_queries_and_masks():
    plane_prob = np.array([0.9, 0.2, 0.6, 0.8])
    mask_prob = np.array([[0.9, 0.99, 0.1, 0.2], [0.3, 0.99, 0.8, 0.1], [0.2, 0.99, 0.3, 0.4]])
    queries, labels = assign_voxels(plane_prob, mask_prob, 0.5, 0.5)
    np.testing.assert_array_equal(queries, [0, 2])  # query 1 is not a plane, query 3 wins no voxel
    np.testing.assert_array_equal(labels, [1, 2, 0])


def test_merge_tracked_two_fragments_one_tracked_one_new():
    n0 = np.array([0.0, 0.0, 1.0, 1.0])
    frag0 = PlaneSet(n0[None], np.zeros((3, 3)), np.array([1, 1, 1]), 0.1, np.ones((1, 2), np.float32))
    scene, ids = merge_tracked(PlaneSet.empty(0.1, 2), np.zeros(0, np.int64), frag0, np.array([-1]))
    np.testing.assert_array_equal(ids, [0])
    # fragment 1: plane 1 continues track 0 (flipped sign, d = 2), plane 2 is new
    planes1 = np.array([[0.0, 0.0, -1.0, -2.0], [1.0, 0.0, 0.0, 0.5]])
    frag1 = PlaneSet(planes1, np.ones((4, 3)), np.array([1, 2, 2, 0]), 0.1, np.full((2, 2), 5, np.float32))
    scene, ids = merge_tracked(scene, ids, frag1, np.array([0, -1]))
    assert len(scene.planes) == 2
    np.testing.assert_array_equal(ids, [0, 1])
    np.testing.assert_allclose(scene.planes[0], [0, 0, 1, (3 * 1 + 1 * 2) / 4])  # weighted by 3 and 1 voxels
    np.testing.assert_allclose(scene.planes[1], planes1[1])
    np.testing.assert_array_equal(scene.labels, [1, 1, 1, 1, 2, 2, 0])
    assert len(scene.points) == 7 and np.all(scene.embeddings == 5)


def test_local_world_planes_round_trip_and_targets(room):
    fragment = room.fragments[0]
    planes = room.scene.planes
    back = world_planes(local_planes(planes, fragment), fragment)
    same = np.isclose(np.abs(np.sum(back[:, :3] * planes[:, :3], 1)), 1)
    assert same.all() and np.allclose(np.abs(back[:, 3]), np.abs(planes[:, 3]))
    t = fragment_targets(fragment, planes)
    labels = fragment.labels.reshape(-1)[t.planar.numpy()]
    centres = fragment.centers()[t.planar.numpy()] + t.center.numpy()
    k = labels[0]
    assert np.allclose(centres[labels == k], fragment.centers()[fragment.labels.reshape(-1) == k].mean(0), atol=1e-5)
    assert t.masks.shape == (len(t.occupied), len(t.plane_ids)) and torch.all(t.masks.sum(1) <= 1)


def test_train_predict_and_track_end_to_end(room):
    settings = UniPlaneTrainSettings(config=SMALL, epochs=2, lr=3e-3, backbone_weights=None)
    net, history = train_uniplane([room], settings, seed=0, progress=False)
    assert list(history.epoch) == [0, 1] and {"loss", "cls", "dice", "occupancy", "s_per_step"} <= set(history.columns)
    assert np.isfinite(history.loss).all()
    fragment = room.fragments[0]
    pred = predict_fragment(net, fragment, occupancy_threshold=0.0, class_threshold=0.0, mask_threshold=0.0)
    # at threshold 0 every voxel inside some view frustum is occupied, none outside
    seen = int((pred.occupancy_prob > 0).sum())
    m = len(pred.voxel_index)
    assert pred.occupancy_prob.shape == fragment.dims and m == seen and 0.3 * np.prod(fragment.dims) < m < np.prod(fragment.dims)
    assert pred.normals.shape == (m, 3) and pred.voxel_embeddings.shape == (m, SMALL.embed_dim)
    assert pred.planes.embeddings.shape == (len(pred.planes.planes), SMALL.width) and np.all(pred.track_source == -1)
    tracked = predict_fragment(net, room.fragments[1], track_queries=pred.planes.embeddings, occupancy_threshold=0.0, class_threshold=0.0, mask_threshold=0.0)
    assert np.all(tracked.track_source < len(pred.planes.planes))
    scene = query_track(net, room.fragments, occupancy_threshold=0.0, class_threshold=0.0, mask_threshold=0.0)
    assert isinstance(scene, PlaneSet) and len(scene.points) == m + len(tracked.voxel_index)


def test_training_is_deterministic_and_voxel_only_model_runs(room):
    settings = UniPlaneTrainSettings(config=dataclasses.replace(SMALL, use_queries=False, use_std=False), epochs=1, lr=1e-3, backbone_weights=None)
    net_a, hist_a = train_uniplane([room], settings, seed=1, progress=False)
    _, hist_b = train_uniplane([room], settings, seed=1, progress=False)
    assert np.allclose(hist_a.loss, hist_b.loss) and "cls" not in hist_a
    pred = predict_fragment(net_a, room.fragments[0])
    assert pred.planes is None and pred.track_source is None
    with pytest.raises(ValueError, match="use_queries"):
        query_track(net_a, room.fragments)


def test_fragment_loss_hands_matched_queries_on_as_tracks(room):
    settings = UniPlaneTrainSettings(config=SMALL, epochs=10, lr=1e-3, backbone_weights=None)
    torch.manual_seed(0)
    net = UniPlaneNet(SMALL)
    first, second = (fragment_targets(f, room.scene.planes) for f in room.fragments[:2])
    losses, track = fragment_loss(net, room.fragments[0], first, settings)
    embeddings, ids = track
    assert embeddings.shape == (min(SMALL.n_queries, len(first.plane_ids)), SMALL.width) and not embeddings.requires_grad
    assert set(ids.tolist()) <= set(first.plane_ids.tolist())
    losses, track = fragment_loss(net, room.fragments[1], second, settings, track)
    assert all(torch.isfinite(v) for v in losses.values())
    assert set(track[1].tolist()) <= set(second.plane_ids.tolist())
