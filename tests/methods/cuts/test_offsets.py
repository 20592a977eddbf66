"""Tests for semstruct.methods.cuts.offsets (Fig. 6.6 scores against the offset from the cut)."""

import numpy as np
import pytest
import torch

from semstruct.methods.cuts.dataset import CutVideo
from semstruct.methods.cuts.features import collate, make_clip
from semstruct.methods.cuts.offsets import offset_scores
from semstruct.methods.cuts.training import CutModel


@pytest.fixture(scope="module")
def video():
    rng = np.random.default_rng(0)
    n = 120
    frames = rng.integers(0, 255, (n, 16, 16, 3), dtype=np.uint8)
    # Shots [0, 40), [40, 90), [90, 120) at 16 fps: 32-frame windows.
    return CutVideo("v", frames, 16.0, rng.normal(size=(n, 16, 16, 2)).astype(np.float32),
                    np.zeros((n, 16, 16), np.int64), np.array([40, 90]), np.array([40, 90]))


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return CutModel(("rgb", "flow"), width=0.125).eval()


def test_start_offsets_shift_after_the_cut_and_stay_in_the_shot(video, model):
    offsets, scores = offset_scores(model, [video], "start")
    np.testing.assert_array_equal(offsets, np.arange(16))
    assert scores.shape == (2, 16)
    # Cut 40: the window 40 + 2o … 72 + 2o must end by 90, so o <= 9; cut 90: 90 + 32 > 120, nothing fits.
    assert np.isfinite(scores[0, :10]).all() and np.isnan(scores[0, 10:]).all()
    assert np.isnan(scores[1]).all()
    with torch.no_grad():
        direct = torch.softmax(model(collate([make_clip(video.frames, video.flow, None, 46, 16.0, 0.0, channels=("rgb", "flow"))])), 1)[0, 1]
    assert scores[0, 3] == pytest.approx(float(direct), abs=1e-6)


def test_end_offsets_shift_before_the_cut(video, model):
    offsets, scores = offset_scores(model, [video], "end")
    np.testing.assert_array_equal(offsets, np.arange(-15, 1))
    # Cut 40: window end 40 + 2o, start 8 + 2o >= 0 → o >= -4; cut 90: start 58 + 2o >= 40 → o >= -9.
    assert np.isfinite(scores[0, 11:]).all() and np.isnan(scores[0, :11]).all()
    assert np.isfinite(scores[1, 6:]).all() and np.isnan(scores[1, :6]).all()
    with pytest.raises(ValueError, match="task"):
        offset_scores(model, [video], "middle")
