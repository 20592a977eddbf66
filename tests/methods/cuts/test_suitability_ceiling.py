"""Tests of semstruct.methods.cuts.suitability_ceiling: the hidden-suitability threshold reference of Table 6.1."""

import numpy as np
import pytest

from semstruct.methods.cuts.suitability_ceiling import best_threshold, boundary_suitability, suitability_ceiling

FPS = 4.0  # 2-second windows of 8 frames: the end task's boundary is start + 7


def _clip(video: str, start: int, target: float) -> dict:
    return {"video": video, "start": start, "target": target}


def test_the_boundary_is_the_first_frame_for_start_and_the_last_for_end():
    suitability = {"a": np.arange(20) / 20.0, "b": 1.0 - np.arange(12) / 12.0}
    clips = [_clip("a", 3, 1.0), _clip("b", 4, 0.0)]
    np.testing.assert_allclose(boundary_suitability(clips, suitability, "start", FPS), [3 / 20, 1 - 4 / 12])
    np.testing.assert_allclose(boundary_suitability(clips, suitability, "end", FPS), [10 / 20, 1 - 11 / 12])


def test_bad_clips_are_named():
    suitability = {"a": np.zeros(10)}
    with pytest.raises(KeyError, match="clip 0 comes from video 'x'"):
        boundary_suitability([_clip("x", 0, 1.0)], suitability, "start", FPS)
    with pytest.raises(ValueError, match="clip 1: boundary frame 10 lies outside video 'a' \\(10 frames\\)"):
        boundary_suitability([_clip("a", 0, 1.0), _clip("a", 3, 1.0)], suitability, "end", FPS)
    with pytest.raises(ValueError, match="task must be 'start' or 'end'"):
        boundary_suitability([], suitability, "middle", FPS)


def test_best_threshold_matches_a_brute_force_search():
    rng = np.random.default_rng(0)
    for _ in range(20):
        values = rng.integers(0, 6, 15) / 5.0  # ties on purpose
        positive = rng.random(15) < 0.3 + 0.5 * values
        t, acc = best_threshold(values, positive)
        candidates = list(np.unique(values)) + [np.nextafter(values.max(), np.inf)]
        accuracies = [np.mean((values >= c) == positive) for c in candidates]
        assert acc == pytest.approx(max(accuracies))
        assert t == candidates[int(np.argmax(accuracies))]
    assert best_threshold(np.array([0.2, 0.9]), np.array([False, False])) == (np.nextafter(0.9, 1.0), 1.0)
    with pytest.raises(ValueError, match="equal-length non-empty"):
        best_threshold(np.zeros(3), np.zeros(2, bool))


def test_a_label_that_follows_suitability_is_recovered_and_scored_on_every_split():
    rng = np.random.default_rng(1)
    suitability = {v: rng.random(60) for v in "abc"}
    def clips(video, n):  # positive exactly when the boundary frame is above 0.6
        out = []
        for start in rng.choice(50, n, replace=False):
            out.append(_clip(video, int(start), 1.0 if suitability[video][start] > 0.6 else 0.0))
        return out
    fit, test = clips("a", 40) + clips("b", 40), clips("c", 30)
    flipped = [dict(c, target=1.0 - c["target"]) for c in test]
    out = suitability_ceiling({"start": fit}, {"start": {"test": test, "flipped": flipped}}, suitability, FPS)
    assert out["start"]["fit"] == 1.0 and out["start"]["test"] == 1.0 and out["start"]["flipped"] == 0.0
    assert 0.6 < out["start"]["threshold"] <= min(suitability[c["video"]][c["start"]] for c in fit if c["target"])


def test_a_soft_target_of_one_half_is_positive_and_one_class_is_refused():
    suitability = {"a": np.linspace(0.0, 1.0, 30)}
    fit = [_clip("a", 25, 0.5), _clip("a", 2, 0.25), _clip("a", 20, 1.0), _clip("a", 5, 0.125)]
    out = suitability_ceiling({"start": fit}, {"start": {"train": fit}}, suitability, FPS)
    assert out["start"]["train"] == 1.0
    with pytest.raises(ValueError, match="the end fit clips hold one class only"):
        suitability_ceiling({"end": fit[1::2]}, {"end": {}}, suitability, FPS)
