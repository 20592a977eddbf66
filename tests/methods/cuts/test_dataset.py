"""Tests for semstruct.methods.cuts.dataset (edited corpus, detected cuts, clips of §6.4.1)."""

import numpy as np
import pytest

from semstruct.methods.cuts.clip_sampling import clip_length
from semstruct.methods.cuts.dataset import (
    THREE_WAY_CLASSES,
    cut_detection_scores,
    make_edited_corpus,
    prepare_video,
    split_by_video,
    task_clips,
    three_way_clips,
)


@pytest.fixture(scope="module")
def corpus():
    return make_edited_corpus(
        np.random.default_rng(0), 2, fps=16.0, size=32, take_seconds=24.0, takes_per_video=2,
        clip_seconds=(4.0, 8.0), n_clips=(3, 4), editor_noise=0.1, actor_scale=1.8, progress=False,
    )


@pytest.fixture(scope="module")
def videos(corpus, tmp_path_factory):
    d = tmp_path_factory.mktemp("mp4")
    return [prepare_video(f"v{i}", e.frames, e.fps, e.class_maps, true_cuts=e.cuts, mp4_dir=d) for i, (e, _) in enumerate(corpus)]


def test_mp4_round_trip_finds_the_planted_cuts(videos, corpus):
    for v, (e, _) in zip(videos, corpus):
        assert v.frames.shape == e.frames.shape and v.flow.shape == (*e.frames.shape[:3], 2)
        np.testing.assert_array_equal(v.cuts, e.cuts)
        # Labels are the class maps in the 81-class space: background stays 0, actors are non-zero.
        assert ((v.labels == 0) == (e.class_maps == 0)).all()
    scores = cut_detection_scores(videos)
    assert scores["precision"] == scores["recall"] == 1.0 and scores["n_true"] == sum(len(e.cuts) for e, _ in corpus)


def test_detection_scores_count_misses_and_false_alarms(videos):
    v = videos[0]
    moved = type(v)(**{**v.__dict__, "cuts": np.append(v.cuts[1:], len(v.frames) - 5)})
    scores = cut_detection_scores([moved])
    n = len(v.true_cuts)
    assert scores["recall"] == pytest.approx((n - 1) / n) and scores["precision"] == pytest.approx((n - 1) / n)
    missed = type(v)(**{**v.__dict__, "cuts": np.array([], np.int64)})
    scores = cut_detection_scores([missed])
    assert scores["recall"] == 0.0 and scores["precision"] == 1.0 and scores["n_detected"] == 0


def test_task_clips_positives_sit_at_cuts_and_negatives_keep_away(videos):
    v = videos[0]
    rng = np.random.default_rng(1)
    n_src = clip_length(v.fps)
    for task in ("start", "end"):
        clips = task_clips(v, task, rng, negatives_per_cut=1.0, min_distance_s=2.0, soft_per_cut=1)
        hard = [c["start"] for c in clips if c["target"] == 1.0]
        boundary = np.array(hard) if task == "start" else np.array(hard) + n_src
        assert set(boundary) <= set(v.cuts.tolist())
        soft = [c for c in clips if 0 < c["target"] < 1]
        assert len(soft) <= len(v.cuts) and all(c["target"] in (0.5, 0.25, 0.125) for c in soft)
        for c in (c for c in clips if c["target"] == 0):
            s, e = c["start"], c["start"] + n_src
            assert np.abs(v.cuts - s).min() >= 2.0 * v.fps and np.abs(v.cuts - e).min() >= 2.0 * v.fps
        assert all(c["rgb"].shape == (3, 16, 32, 32) and c["video"] == v.name for c in clips)


def test_task_clips_options(videos):
    v = videos[0]
    rng = np.random.default_rng(2)
    none_soft = task_clips(v, "start", rng, negatives_per_cut=1.0, soft_per_cut=0)
    assert all(c["target"] in (0.0, 1.0) for c in none_soft)
    negs = task_clips(v, "start", rng, negatives_per_cut=2.0, min_distance_s=0.25, only_negatives=True, keep_source=True)
    assert negs and all(c["target"] == 0 for c in negs)
    assert negs[0]["source"]["rgb"].shape[1] == clip_length(v.fps)
    with pytest.raises(ValueError, match="soft_per_cut"):
        task_clips(v, "start", rng, negatives_per_cut=1.0, soft_per_cut=4)


def test_three_way_targets_are_distributions():
    start = [{"target": 1.0, "x": 1}, {"target": 0.5}, {"target": 0.0}]
    end = [{"target": 1.0}, {"target": 0.0}]
    out = three_way_clips(start, end)
    targets = np.array([c["target"] for c in out])
    np.testing.assert_allclose(targets.sum(1), 1.0)
    np.testing.assert_array_equal(targets[0], [0, 1, 0])
    np.testing.assert_array_equal(targets[1], [0.5, 0.5, 0])
    np.testing.assert_array_equal(targets[3], [0, 0, 1])
    assert out[0]["x"] == 1 and len(THREE_WAY_CLASSES) == targets.shape[1]


def test_split_by_video_is_disjoint_and_covers():
    names = [f"v{i}" for i in range(10)]
    train, test = split_by_video(names, 0.2, np.random.default_rng(0))
    assert len(test) == 2 and sorted(train + test) == sorted(names)
    with pytest.raises(ValueError, match="test_fraction"):
        split_by_video(names, 1.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="at least 2"):
        split_by_video(["a"], 0.5, np.random.default_rng(0))
