"""Tests for semstruct.methods.cuts.clip_sampling (Fig. 6.1, §6.4.1, §6.4.3, Fig. 6.4)."""

import numpy as np
import pytest

from semstruct.methods.cuts.clip_sampling import (
    clip_frame_indices,
    clip_length,
    random_frame_rate,
    sample_clips,
    soft_labels,
)

CUTS = np.array([60, 130, 150, 260])


@pytest.mark.parametrize("fps", [8.0, 24.0, 25.0, 29.97, 30.0])
def test_clip_frame_indices_span_two_seconds(fps):
    idx = clip_frame_indices(100, fps)
    assert idx.shape == (16,) and idx[0] == 100
    assert np.all(np.diff(idx) > 0)
    # The last of 16 frames at 8 fps is shown 1.875 s after the start, inside the 2 s window.
    assert idx[-1] == 100 + int(np.floor(15 / 8 * fps + 1e-9))
    assert idx[-1] < 100 + clip_length(fps)
    with pytest.raises(ValueError):
        clip_frame_indices(0, fps, n=10)


@pytest.mark.parametrize("task", ["start", "end"])
def test_positives_align_with_cuts(task):
    fps, n_frames = 25.0, 400
    n_src = clip_length(fps)
    starts, labels = sample_clips(n_frames, CUTS, fps, np.random.default_rng(0), n_negative=10, task=task)
    pos = starts[labels == 1]
    # Cut 130 is followed by a 20-frame shot, too short for a 50-frame clip after it and
    # for a clip ending at 150; every other cut gives one positive.
    if task == "start":
        np.testing.assert_array_equal(pos, [60, 150, 260])
    else:
        np.testing.assert_array_equal(pos + n_src, [60, 130, 260])
    for s in pos:
        assert 0 <= s and s + n_src <= n_frames
        assert not np.any((CUTS > s) & (CUTS < s + n_src))


@pytest.mark.parametrize("task", ["start", "end"])
def test_negatives_respect_distance(task):
    fps, n_frames, min_distance_s = 25.0, 400, 1.5
    n_src = clip_length(fps)
    rng = np.random.default_rng(1)
    starts, labels = sample_clips(
        n_frames, CUTS, fps, rng, n_negative=20, min_distance_s=min_distance_s, task=task
    )
    neg = starts[labels == 0]
    assert len(neg) == 20 and len(np.unique(neg)) == 20
    for s in neg:
        for boundary in (s, s + n_src):
            assert np.abs(CUTS - boundary).min() >= min_distance_s * fps
        assert 0 <= s and s + n_src <= n_frames


def test_negatives_capped_and_deterministic():
    a = sample_clips(200, [100], 8.0, np.random.default_rng(3), n_negative=1000, task="start")
    b = sample_clips(200, [100], 8.0, np.random.default_rng(3), n_negative=1000, task="start")
    np.testing.assert_array_equal(a[0], b[0])
    neg = a[0][a[1] == 0]
    # Windows of 16 frames whose start and end are >= 16 frames from the cut at 100.
    valid = [s for s in range(200 - 16 + 1) if abs(s - 100) >= 16 and abs(s + 16 - 100) >= 16]
    assert sorted(neg.tolist()) == valid


def test_soft_labels_values():
    off = np.arange(-4, 5)
    np.testing.assert_array_equal(soft_labels(off, task="start"), [0, 0, 0, 0, 1, 0.5, 0.25, 0.125, 0])
    np.testing.assert_array_equal(soft_labels(off, task="end"), [0, 0.125, 0.25, 0.5, 1, 0, 0, 0, 0])
    assert soft_labels(2) == 0.25
    with pytest.raises(ValueError):
        soft_labels(0, task="middle")


@pytest.mark.parametrize("task", ["start", "end"])
def test_soft_positives_use_soft_labels(task):
    fps = 8.0
    n_src = clip_length(fps)
    rng = np.random.default_rng(0)
    starts, labels = sample_clips(300, [100], fps, rng, n_negative=0, task=task, soft=True)
    boundary = starts if task == "start" else starts + n_src
    np.testing.assert_array_equal(labels, soft_labels(boundary - 100, task=task))
    np.testing.assert_array_equal(np.sort(labels), [0.125, 0.25, 0.5, 1.0])


def test_random_frame_rate():
    rng = np.random.default_rng(0)
    seen = set()
    for n_src in (16, 17, 48, 50, 60):
        for _ in range(20):
            idx = random_frame_rate(n_src, rng=rng)
            assert idx.shape == (16,) and idx[0] == 0 and idx[-1] == n_src - 1
            assert np.all(np.diff(idx) > 0)
            seen.add(tuple(idx))
    assert len(seen) > 50  # it is random, not a fixed pattern
    np.testing.assert_array_equal(random_frame_rate(16, rng=rng), np.arange(16))
    with pytest.raises(ValueError):
        random_frame_rate(10, rng=rng)
