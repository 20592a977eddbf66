"""Tests for semstruct.data.synth.footage (procedural raw footage, Chapter 6)."""

import numpy as np
import pytest

from semstruct.data.synth.footage import (
    CLASS_NAMES,
    MOTION_STATES,
    RawFootage,
    generate_footage,
    suitability_from_motion,
)


@pytest.fixture(scope="module")
def footages():
    return [generate_footage(np.random.default_rng(seed)) for seed in range(4)]


def test_deterministic_per_seed():
    a = generate_footage(np.random.default_rng(7), n_frames=40)
    b = generate_footage(np.random.default_rng(7), n_frames=40)
    c = generate_footage(np.random.default_rng(8), n_frames=40)
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_array_equal(a.class_maps, b.class_maps)
    np.testing.assert_array_equal(a.suitability, b.suitability)
    assert not np.array_equal(a.frames, c.frames)


def test_shapes_and_dtypes():
    f = generate_footage(np.random.default_rng(0), n_frames=50, width=96, height=64, fps=10.0)
    assert isinstance(f, RawFootage)
    assert f.frames.shape == (50, 64, 96, 3) and f.frames.dtype == np.uint8
    assert f.class_maps.shape == (50, 64, 96) and f.class_maps.dtype == np.uint8
    assert f.suitability.shape == (50,) and f.motion_state.shape == (50,)
    assert f.fps == 10.0
    assert set(np.unique(f.motion_state)) <= set(range(len(MOTION_STATES)))
    assert f.class_maps.max() < len(CLASS_NAMES)


def test_suitability_range_and_ordering(footages):
    by_state = {k: [] for k in range(len(MOTION_STATES))}
    for f in footages:
        assert f.suitability.min() >= 0.0 and f.suitability.max() <= 1.0
        for k in by_state:
            by_state[k].extend(f.suitability[f.motion_state == k])
    mean = {MOTION_STATES[k]: np.mean(v) for k, v in by_state.items() if v}
    assert mean["static"] > 0.7
    assert mean["action"] < 0.3
    assert mean["camera_motion"] < 0.3
    assert mean["between_actions"] > mean["action"] + 0.2


def test_suitability_rule_is_smooth_and_motion_only():
    fps = 8.0
    state = np.array([0] * 40 + [1] * 40 + [0] * 40, np.int8)
    s = suitability_from_motion(state, fps)
    assert s[:20].mean() > 0.85 and s[50:70].mean() < 0.15
    # Smooth: no jump between neighbouring frames larger than a Gaussian ramp allows.
    assert np.abs(np.diff(s)).max() < 0.4
    # Static moments next to camera motion are the best moments of all.
    cam = np.array([0] * 40 + [2] * 20 + [0] * 60, np.int8)
    sc = suitability_from_motion(cam, fps)
    assert sc[100:].mean() < sc[60 + 2 : 60 + 8].max()


def test_motion_states_match_pixels(footages):
    for f in footages:
        still = np.isin(f.motion_state, (MOTION_STATES.index("static"), MOTION_STATES.index("between_actions")))
        same_state = f.motion_state[1:] == f.motion_state[:-1]
        changed = (f.class_maps[1:] != f.class_maps[:-1]).mean(axis=(1, 2))
        # Nothing moves within a static run; actions and pans move labelled pixels.
        assert changed[still[1:] & same_state].max() == 0.0
        moving = ~still[1:] & same_state
        assert changed[moving].mean() > 0.001


def test_class_maps_mark_drawn_actors():
    for seed in range(3):
        f = generate_footage(np.random.default_rng(seed), n_frames=60, n_actors=(1, 1))
        present = (f.class_maps > 0).any(axis=(1, 2))
        assert present.mean() > 0.9
        assert np.isin(np.unique(f.class_maps), np.arange(len(CLASS_NAMES))).all()
        # One actor and its object are flat-coloured shapes: pixels under one label look
        # alike, unlike the textured background.
        t = int(np.argmax((f.class_maps > 0).sum(axis=(1, 2))))
        frame, labels = f.frames[t].astype(float), f.class_maps[t]
        bg_std = frame[labels == 0].std(axis=0).mean()
        for k in np.unique(labels[labels > 0]):
            if (labels == k).sum() >= 20:
                assert frame[labels == k].std(axis=0).mean() < 0.6 * bg_std
