"""Tests for semstruct.data.synth.editor (simulated editor, §6.3.1)."""

import numpy as np
import pytest

from semstruct.data.synth.editor import EditedVideo, boundary_probabilities, edited_suitability, simulate_edit
from semstruct.data.synth.footage import generate_footage


@pytest.fixture(scope="module")
def footages():
    rng = np.random.default_rng(0)
    return [generate_footage(rng, n_frames=160) for _ in range(3)]


def test_cuts_are_where_sources_change(footages):
    v = simulate_edit(footages, np.random.default_rng(1))
    assert isinstance(v, EditedVideo)
    lengths = [e - s for _, s, e in v.sources]
    np.testing.assert_array_equal(v.cuts, np.cumsum(lengths)[:-1])
    assert len(v.frames) == sum(lengths) == len(v.class_maps)
    off = 0
    for fi, s, e in v.sources:
        np.testing.assert_array_equal(v.frames[off : off + e - s], footages[fi].frames[s:e])
        off += e - s
    # Consecutive clips come from different footages.
    assert all(a[0] != b[0] for a, b in zip(v.sources, v.sources[1:]))


def test_lengths_within_range(footages):
    for seed in range(5):
        v = simulate_edit(footages, np.random.default_rng(seed), n_clips=(3, 5), clip_seconds=(1.5, 4.0))
        assert 3 <= len(v.sources) <= 5
        for fi, s, e in v.sources:
            assert round(1.5 * v.fps) <= e - s <= round(4.0 * v.fps)
            assert 0 <= s < e <= len(footages[fi].frames)


def test_boundaries_are_better_than_random(footages):
    boundary, random = [], []
    rng = np.random.default_rng(2)
    for seed in range(10):
        v = simulate_edit(footages, np.random.default_rng(seed), editor_noise=0.0)
        for fi, s, e in v.sources:
            suit = footages[fi].suitability
            boundary += [suit[s], suit[e - 1]]
            random += list(suit[rng.integers(0, len(suit), 2)])
    assert np.mean(boundary) > np.mean(random) + 0.2


def test_single_footage_clips_are_far_apart(footages):
    v = simulate_edit(footages[:1], np.random.default_rng(3), n_clips=(4, 4), clip_seconds=(1.5, 3.0))
    for (_, _, prev_end), (_, start, _) in zip(v.sources, v.sources[1:]):
        assert abs(start - prev_end) >= round(3.0 * v.fps)


def test_boundary_probabilities():
    p = boundary_probabilities(np.array([0.0, 0.5, 1.0]), sharpness=1.0, noise=0.3)
    np.testing.assert_allclose(p.sum(), 1.0)
    np.testing.assert_allclose(p, 0.7 * np.array([0, 1, 2]) / 3 + 0.1)


def test_rejects_mismatched_footage(footages):
    other = generate_footage(np.random.default_rng(9), n_frames=40, width=64)
    with pytest.raises(ValueError, match="footage 1"):
        simulate_edit([footages[0], other], np.random.default_rng(0))


def test_edited_suitability_follows_each_frame_back_to_its_take(footages):
    v = simulate_edit(footages, np.random.default_rng(4))
    suit = edited_suitability(v, footages)
    assert suit.shape == (len(v.frames),)
    shot_starts = np.concatenate([[0], v.cuts])
    for f in range(len(v.frames)):
        j = int(np.searchsorted(shot_starts, f, side="right")) - 1
        fi, start, _ = v.sources[j]
        source_frame = start + f - shot_starts[j]
        np.testing.assert_array_equal(v.frames[f], footages[fi].frames[source_frame])
        assert suit[f] == footages[fi].suitability[source_frame]
    one_shot_of_take_2 = EditedVideo(v.frames[:10], v.fps, v.class_maps[:10], np.zeros(0, np.int64), [(2, 0, 10)])
    with pytest.raises(ValueError, match="index 3 footages, got 2"):
        edited_suitability(one_shot_of_take_2, footages[:2])
