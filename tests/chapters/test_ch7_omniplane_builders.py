"""semstruct.chapters.ch7_omniplane: every parameter reaches its library setting, and only from there."""


import numpy as np
import pytest
from builder_checks import constructed_fields, fields_with_library_defaults

from semstruct.chapters.ch7_omniplane import (
    Ch7OminiplaneParams,
    ablation_row,
    evaluate,
    plane_eval_settings,
    ransac_settings,
    setups,
    train_settings,
)
from semstruct.methods.ominiplane.evaluation import PlaneEvalSettings
from semstruct.methods.ominiplane.model import RansacSettings, TrainSettings

SETTINGS_CLASSES = (
    "semstruct.methods.ominiplane.model:RansacSettings",
    "semstruct.methods.ominiplane.model:TrainSettings",
    "semstruct.methods.ominiplane.evaluation:PlaneEvalSettings",
)

#: Every value differs from its default, so a parameter that does not arrive shows.
CHANGED = Ch7OminiplaneParams(
    seed=3, epochs=7, lr=0.01, min_plane_points=12, n_queries=9, query_width=40, ransac_threshold=0.02, ransac_iterations=77,
    class_thresh=0.6, mask_thresh=0.4, iou_thresh=0.6, normal_deg=15.0, offset_thresh=0.2, geometry_threshold=0.08, sparse_views=[3],
)


def test_changed_values_differ_from_the_defaults():
    defaults = Ch7OminiplaneParams()
    assert not [k for k in CHANGED.model_fields_set if getattr(CHANGED, k) == getattr(defaults, k)]


def test_ransac_settings_take_the_thresholds():
    r = ransac_settings(CHANGED)
    assert isinstance(r, RansacSettings)
    assert (r.threshold, r.max_iterations, r.class_thresh, r.mask_thresh, r.min_points) == (0.02, 77, 0.6, 0.4, 12)
    assert r.max_overlap == 0.5


def test_plane_eval_settings_take_the_tp_rule_and_the_fscore_threshold():
    e = plane_eval_settings(CHANGED)
    assert isinstance(e, PlaneEvalSettings)
    assert (e.iou_thresh, e.normal_deg, e.offset, e.geometry_threshold) == (0.6, 15.0, 0.2, 0.08)


def test_train_settings_take_the_optimisation_and_the_queries():
    t = train_settings(CHANGED)
    assert isinstance(t, TrainSettings)
    assert (t.epochs, t.lr, t.min_points, t.n_queries, t.width, t.use_normals) == (7, 0.01, 12, 9, 40, True)
    assert train_settings(CHANGED, use_normals=False).use_normals is False


def test_setups_are_single_each_sparse_count_and_video():
    assert setups(CHANGED) == [("single view", "single", 1), ("sparse view (3)", "sparse", 3), ("monocular video", "video", 0)]
    assert [s[0] for s in setups(Ch7OminiplaneParams())] == ["single view", "sparse view (2)", "sparse view (5)", "monocular video"]


def test_the_library_classes_are_keyword_only():
    with pytest.raises(TypeError):
        RansacSettings(0.04, 200, 0.5, 0.5, 30)  # the notebook's old positional call
    with pytest.raises(TypeError):
        PlaneEvalSettings(0.5, 10.0, 0.1, 0.05)


def test_evaluate_keeps_predictions_and_ablation_row_averages(monkeypatch):
    """The evaluation loop moved from the notebook: seed and thresholds come from the parameters."""
    import pandas as pd

    import semstruct.methods.ominiplane.evaluation as evaluation

    calls = []

    def fake(items, gt_planes, predict, seed, settings):
        calls.append((seed, settings))
        preds = [predict(it["cloud"], np.random.default_rng((seed, i))) for i, it in enumerate(items)]
        return pd.DataFrame([{"setup": it["setup"], "scene": it["scene"], "planes": 1, "ri": float(i)} for i, it in enumerate(items)]), preds

    monkeypatch.setattr(evaluation, "evaluate_items", fake)
    items = [{"setup": "single view", "scene": 0, "cloud": "a"}, {"setup": "single view", "scene": 0, "cloud": "b"}]
    table = evaluate(CHANGED, items, [None], lambda cloud, rng: (cloud, cloud), "m")
    assert list(table["method"]) == ["m", "m"] and [it["pred"]["m"] for it in items] == [("a", "a"), ("b", "b")]
    assert ablation_row(CHANGED, "v", items, [None], lambda cloud, rng: (cloud, cloud)) == {"variant": "v", "ri": 0.5}
    assert calls == [(3, plane_eval_settings(CHANGED))] * 2


def test_no_field_a_builder_sets_has_a_library_default():
    seen = constructed_fields(
        lambda: (ransac_settings(CHANGED), plane_eval_settings(CHANGED), train_settings(CHANGED)), SETTINGS_CLASSES
    )
    assert set(seen) == {RansacSettings, TrainSettings, PlaneEvalSettings}
    assert fields_with_library_defaults(seen) == []
