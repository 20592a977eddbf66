"""semstruct.chapters.ch6_cuts: every parameter reaches its library setting, and only from there."""


from dataclasses import replace

import numpy as np
from builder_checks import constructed_fields, fields_with_library_defaults

from semstruct.chapters.ch6_cuts import Ch6CutsParams, clip_sets, clips, cut_train_settings, seed_settings
from semstruct.methods.cuts.table import ClipSets, CutTrainSettings
from semstruct.methods.cuts.training import MIN_DISTANCE_S

SETTINGS_CLASSES = ("semstruct.methods.cuts.table:CutTrainSettings",)

#: Every value differs from its default, so a parameter that does not arrive shows.
CHANGED = Ch6CutsParams(
    seed=5, width=0.5, epochs=3, lr=0.05, momentum=0.8, batch_size=12, patience=2, temperature=0.1, projection_dim=32,
    curriculum=[2, 3], negatives_per_cut=2.0, negative_distance_s=1.5, soft_per_cut=2, rgb_input="pixels", mask_input="labels", seeds=3,
)


def test_changed_values_differ_from_the_defaults():
    defaults = Ch6CutsParams()
    assert not [k for k in CHANGED.model_fields_set if getattr(CHANGED, k) == getattr(defaults, k)]


def test_cut_train_settings_take_every_parameter():
    s = cut_train_settings(CHANGED)
    assert isinstance(s, CutTrainSettings)
    for name in ("width", "rgb_input", "mask_input", "epochs", "lr", "momentum", "batch_size", "patience", "temperature", "projection_dim", "seed"):
        assert getattr(s, name) == getattr(CHANGED, name), name
    assert s.curriculum == (2, 3)


def test_seed_settings_differ_in_the_seed_alone():
    first, *others = seed_settings(CHANGED)
    assert first == cut_train_settings(CHANGED) and [s.seed for s in others] == [6, 7]
    assert all(replace(s, seed=first.seed) == first for s in others)


def test_clips_and_clip_sets_pass_the_sampling_parameters(monkeypatch):
    import semstruct.methods.cuts.dataset as dataset

    calls = []

    def fake(video, task, rng, **kw):
        calls.append((video, task, kw))
        return [{"video": video, "task": task, "draw": int(rng.integers(1 << 30))}]

    monkeypatch.setattr(dataset, "task_clips", fake)
    videos = {"a": "A", "b": "B", "c": "C"}
    got = clips(CHANGED, videos, ["a", "b"], "start", np.random.default_rng(0), min_distance_s=1.0)
    assert [c["video"] for c in got] == ["A", "B"]
    assert [kw for *_, kw in calls] == [{"negatives_per_cut": 2.0, "min_distance_s": 1.0}] * 2

    calls.clear()
    sets = clip_sets(CHANGED, videos, ["a"], ["b"], ["c"], np.random.default_rng(0))
    assert isinstance(sets, ClipSets) and set(sets.fit) == {"start", "end"}
    assert set(sets.negatives["end"]) == set(MIN_DISTANCE_S)
    fit_kw = next(kw for video, task, kw in calls if video == "A" and kw.get("soft_per_cut") is not None)
    assert fit_kw == {"negatives_per_cut": 2.0, "min_distance_s": 1.5, "soft_per_cut": 2, "keep_source": True}
    assert {kw["min_distance_s"] for video, _, kw in calls if video in ("B", "C")} == {1.5}


def test_no_field_a_builder_sets_has_a_library_default():
    seen = constructed_fields(lambda: cut_train_settings(CHANGED), SETTINGS_CLASSES)
    assert set(seen) == {CutTrainSettings}
    assert fields_with_library_defaults(seen) == []
