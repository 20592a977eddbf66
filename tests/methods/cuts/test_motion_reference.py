"""Tests of semstruct.methods.cuts.motion_reference: motion statistics and their logistic-regression reference."""

import numpy as np
import pytest
import torch

from semstruct.methods.cuts.motion_reference import FEATURES, motion_reference, motion_statistics


def _clip(rng, moving: bool, target: float, T: int = 6) -> dict:
    rgb = np.full((3, T, 8, 8), 0.5)
    flow = np.zeros((2, T, 8, 8))
    if moving:
        rgb[:, :, :4] += 0.2 * rng.random((3, T, 4, 8))
        flow[0] = 1.0 + rng.random((T, 8, 8))
    rgb += 0.001 * rng.random(rgb.shape)
    return {"rgb": torch.tensor(rgb, dtype=torch.float32), "flow": torch.tensor(flow, dtype=torch.float32), "target": target}


def test_statistics_are_the_log_mean_frame_difference_and_flow_length():
    rgb = np.zeros((3, 3, 2, 2))
    rgb[:, 1] = 0.3  # frame 1 brighter by 0.3 everywhere: |Δ| = 0.3 into it and out of it
    flow = np.zeros((2, 3, 2, 2))
    flow[0, 2], flow[1, 2] = 3.0, 4.0  # length 5 on frame 2
    stats = motion_statistics([{"rgb": torch.tensor(rgb), "flow": torch.tensor(flow), "target": 1.0}])
    np.testing.assert_allclose(stats["rgb differences"], np.log([[0.3 + 1e-4, 0.3 + 1e-4]]))
    np.testing.assert_allclose(stats["flow magnitude"], np.log([[1e-4, 1e-4, 5 + 1e-4]]))
    assert stats["both"].shape == (1, 5)


def test_still_positives_and_moving_negatives_are_told_apart_on_every_feature_set():
    rng = np.random.default_rng(0)
    make = lambda n: [_clip(rng, moving=k % 2 == 1, target=1.0 if k % 2 == 0 else 0.0) for k in range(n)]  # noqa: E731
    fit, test = make(20), make(10)
    out = motion_reference({"start": fit}, {"start": {"train": fit, "test": test}})
    assert set(out) == {("start", name) for name in FEATURES}
    assert all(v == {"train": 1.0, "test": 1.0} for v in out.values())


def test_a_soft_target_of_one_half_counts_as_positive_and_one_class_is_refused():
    rng = np.random.default_rng(1)
    fit = [_clip(rng, False, 0.5), _clip(rng, True, 0.25), _clip(rng, False, 0.5), _clip(rng, True, 0.0)]
    out = motion_reference({"end": fit}, {"end": {"train": fit}})
    assert out[("end", "both")]["train"] == 1.0
    with pytest.raises(ValueError, match="the end fit clips hold one class only"):
        motion_reference({"end": fit[1::2]}, {"end": {"train": fit}})
    with pytest.raises(ValueError, match="no clips"):
        motion_statistics([])
