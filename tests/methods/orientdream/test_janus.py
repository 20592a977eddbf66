"""Tests of semstruct.methods.orientdream.janus (counting Janus scenes from view-classifier predictions)."""

import numpy as np
import pytest

from semstruct.methods.orientdream.janus import JanusSettings, count_janus

CAMERAS = np.arange(0.0, 360.0, 22.5)  # a ring of 16 cameras


def _wrap(x):
    return np.mod(x + 180.0, 360.0) - 180.0


def _front_prob(pred):
    """What a classifier whose 45° front bin is centred on 0 would say: high within ~±20° of the front."""
    return np.exp(-((_wrap(pred) / 25.0) ** 2))


def _count(preds, cameras=CAMERAS, settings=JanusSettings()):
    preds = np.asarray(preds, dtype=float)
    return count_janus(preds, cameras, _front_prob(preds), settings)


def test_normal_object_is_not_janus_whatever_its_own_rotation():
    result = _count([CAMERAS, CAMERAS + 100.0, np.mod(CAMERAS - 30.0, 360.0)])
    assert not result.is_janus.any() and result.count == 0 and result.percent == 0.0
    assert result.reasons == ((), (), ())
    assert result.n_front_ranges.tolist() == [1, 1, 1]
    np.testing.assert_allclose(result.turn_consistency, 1.0)
    np.testing.assert_allclose(result.facing_offset_deg, [0.0, 100.0, -30.0], atol=1e-9)


def test_two_faced_object_is_janus_with_multiple_fronts():
    # A face on both sides: the classifier reads "front" near camera 0 and again near camera 180.
    pred = _wrap(CAMERAS)
    pred = np.where(np.abs(pred) > 90.0, _wrap(pred + 180.0), pred)
    result = _count([pred])
    assert result.is_janus.tolist() == [True]
    assert "multiple_fronts" in result.reasons[0]
    assert result.n_front_ranges.tolist() == [2]
    assert result.turn_consistency[0] < 0.2  # offsets 0 and 180° in (nearly) equal numbers


def test_object_that_looks_the_same_from_every_side_does_not_turn():
    rng = np.random.default_rng(0)
    result = _count([np.full(16, 90.0), 90.0 + rng.normal(0.0, 10.0, 16)])  # always the side, never the front
    assert result.is_janus.tolist() == [True, True]
    assert result.reasons == (("does_not_turn",), ("does_not_turn",))
    assert result.n_front_ranges.tolist() == [0, 0]
    np.testing.assert_allclose(result.turn_consistency[0], 0.0, atol=1e-12)  # offsets −a spread evenly
    assert result.turn_consistency[1] < 0.3


def test_front_seen_from_every_camera_is_one_range_that_does_not_turn():
    result = _count([np.zeros(16)])
    assert result.n_front_ranges.tolist() == [1]
    assert result.reasons == (("does_not_turn",),)


def test_winding_twice_does_not_turn_with_the_camera():
    result = _count([np.mod(2.0 * CAMERAS, 360.0)])
    assert result.turn_consistency[0] == pytest.approx(0.0, abs=1e-12)
    assert result.reasons == (("multiple_fronts", "does_not_turn"),)


def test_turn_consistency_degrades_gracefully_with_views_read_back_to_front():
    flipped = [CAMERAS.copy() for _ in range(5)]
    for k, pred in enumerate(flipped):
        pred[8 : 8 + k] += 180.0  # k back views read as front views: offsets 0 (16 − k times) and 180° (k times)
    result = count_janus(np.stack(flipped), CAMERAS, np.zeros((5, 16)))
    np.testing.assert_allclose(result.turn_consistency, 1.0 - 2.0 * np.arange(5) / 16.0, atol=1e-12)
    assert result.is_janus.tolist() == [False] * 5  # R ≥ 0.5 for up to a quarter of the views
    result = count_janus(np.stack(flipped), CAMERAS, np.zeros((5, 16)), JanusSettings(min_turn_consistency=0.8))
    assert result.is_janus.tolist() == [False, False, True, True, True]


def test_one_missed_front_view_does_not_split_a_range():
    pred = CAMERAS.copy()
    wide = np.abs(_wrap(CAMERAS)) <= 45.0  # a wide front range: cameras 315 … 45
    front = np.where(wide, 0.9, 0.1)
    front[CAMERAS == 0.0] = 0.2  # missed in the middle: a 45° gap
    result = count_janus(pred[None], CAMERAS, front[None])
    assert result.n_front_ranges.tolist() == [1] and not result.is_janus[0]
    strict = count_janus(pred[None], CAMERAS, front[None], JanusSettings(min_gap_deg=30.0))
    assert strict.n_front_ranges.tolist() == [2] and strict.reasons == (("multiple_fronts",),)


def test_camera_order_and_counts():
    rng = np.random.default_rng(1)
    preds = np.stack([CAMERAS, np.full(16, 10.0), CAMERAS + 5.0, np.mod(2 * CAMERAS, 360.0)])
    result = _count(preds)
    order = rng.permutation(16)
    shuffled = _count(preds[:, order], cameras=CAMERAS[order])
    assert result.is_janus.tolist() == shuffled.is_janus.tolist() == [False, True, False, True]
    np.testing.assert_allclose(result.turn_consistency, shuffled.turn_consistency, atol=1e-12)
    assert result.count == 2 and result.percent == pytest.approx(50.0)
    table = result.table()
    assert list(table.columns) == ["scene", "is_janus", "reasons", "n_front_ranges", "turn_consistency", "facing_offset_deg"]
    assert table["reasons"].tolist()[1] == "does_not_turn"


def test_validation_names_the_argument():
    with pytest.raises(ValueError, match="front_threshold"):
        JanusSettings(front_threshold=0.0)
    with pytest.raises(ValueError, match="min_turn_consistency"):
        JanusSettings(min_turn_consistency=0.0)
    with pytest.raises(ValueError, match="camera_azimuth_deg"):
        count_janus(np.zeros((1, 2)), [0.0, 90.0], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="distinct"):
        count_janus(np.zeros((1, 3)), [0.0, 360.0, 90.0], np.zeros((1, 3)))
    with pytest.raises(ValueError, match="front_prob"):
        count_janus(np.zeros((1, 3)), [0.0, 120.0, 240.0], np.full((1, 3), 2.0))
    with pytest.raises(ValueError, match=r"\(S, 3\)"):
        count_janus(np.zeros((1, 4)), [0.0, 120.0, 240.0], np.zeros((1, 4)))
