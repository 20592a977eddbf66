"""The Chapter 6 notebook in the smoke profile, run through `dvc repro`: what it leaves in reports/."""

import json

import numpy as np
import pandas as pd
import pytest
from ledger import check_ledger

from semstruct.methods.cuts.scoring import load_cut_models
from semstruct.methods.cuts.table import TABLE_6_1
from semstruct.stats import combine, paired
from semstruct.viz.blueprint import recorded_views, views_without_data
from semstruct.viz.recording import entity_paths

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def out(smoke_repo):
    return smoke_repo / "reports" / "ch6_cuts"


def test_table_6_1_has_all_ten_rows_with_accuracies(out):
    table = pd.read_csv(out / "tables" / "table_6_1.csv", index_col=0)
    assert list(table.index) == [s.name for s in TABLE_6_1]
    cols = ["start train", "start test", "end train", "end test"]
    assert set(cols) <= set(table.columns)
    assert ((table[cols] >= 0) & (table[cols] <= 1)).all().all()


def test_claims_are_decided_by_the_measured_numbers(out):
    claims = check_ledger(json.loads((out / "claims.json").read_text()))
    assert set(claims) == {
        "contrastive_generalizes", "temporal_augmentation_helps", "flow_and_labels_help",
        "separate_beat_3way", "proposed_beats_baseline", "scores_peak_at_boundary", "peaks_agree_with_ground_truth",
    }
    # Rows are compared paired on the same test clips: recompute two claims from the per-clip correctness
    # and Table 6.1, through the one significance module.
    # Every row once per seed: the table is the mean of the trainings, each compared on its own.
    table = pd.read_csv(out / "tables" / "table_6_1.csv", index_col=0)
    per_seed = pd.read_csv(out / "tables" / "table_6_1_per_seed.csv", index_col=[0, 1])
    correct = pd.read_csv(out / "tables" / "test_clip_correct.csv", index_col=[0, 1, 2]).sort_index()
    clips = json.loads((out / "metrics.json").read_text())["clips"]
    names = [s.name for s in TABLE_6_1]
    seeds = sorted(set(correct.index.get_level_values("seed")))
    assert seeds == sorted(set(per_seed.index.get_level_values("seed")))
    for task in ("start", "end"):
        for name in names:
            per_training = [correct.loc[(s, task), name] for s in seeds]
            assert all(len(c) == clips[f"{task}_test"] for c in per_training)
            for s, c in zip(seeds, per_training):
                assert c.mean() == pytest.approx(per_seed.loc[(s, name), f"{task} test"])
            assert np.mean([c.mean() for c in per_training]) == pytest.approx(table.loc[name, f"{task} test"])
    for claim, (row, reference) in (("separate_beat_3way", (0, 1)), ("proposed_beats_baseline", (9, 0))):
        verdicts = [combine([paired(correct.loc[(s, t), names[row]].to_numpy(float), correct.loc[(s, t), names[reference]].to_numpy(float),
                                    "higher") for t in ("start", "end")]) for s in seeds]
        assert claims[claim]["verdict"] == combine(verdicts, require="unanimous"), claim
        assert set(claims[claim]["measured"]["effect"]) == {f"seed {s}" for s in seeds}
    assert claims["proposed_beats_baseline"]["paper"] == {"start": {"RGB XE (baseline)": 58.97, "proposed": 87.51},
                                                          "end": {"RGB XE (baseline)": 58.85, "proposed": 79.84}}
    peaks = claims["peaks_agree_with_ground_truth"]
    assert "not people" in peaks["note"]
    if any(v["pairs"] == 0 for v in peaks["measured"].values() if isinstance(v, dict) and "pairs" in v):
        # No peak/valley pairs: the run could not test the claim (undecided), not a failure to reproduce it.
        assert peaks["reproduced"] is None and peaks["verdict"] == "inconclusive"


def test_fig_6_6_csv_and_figures(out):
    for task, offsets in (("start", np.arange(16)), ("end", np.arange(-15, 1))):
        df = pd.read_csv(out / "plots" / f"score_vs_offset_{task}.csv")
        np.testing.assert_array_equal(df["offset"], offsets)
        assert {"mean", "std"} <= set(df.columns)
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"fig_6_6_score_vs_offset.png", "fig_6_9_test_video.png", "fig_6_9_bikes.png", "table_6_1_accuracy.png"} <= figures
    agreement = pd.read_csv(out / "tables" / "table_6_2_agreement.csv", index_col=0)
    assert list(agreement.index) == ["GT (editor boundaries)", "model peaks vs valleys"]


def test_saved_tool_model_is_label_free_and_loads(out):
    models = load_cut_models(out / "cut_model.pt")
    assert "mask" not in models.channels
    metrics = json.loads((out / "metrics.json").read_text())
    tool_row = TABLE_6_1[metrics["tool_model_row"] - 1]
    assert "mask" not in tool_row.channels and tuple(models.channels) == tool_row.channels
    assert models.rgb_input == "differences" and models.mask_input == "differences"  # the smoke profile keeps the CPU defaults
    assert metrics["cut_detection"]["recall"] > 0.9


def test_the_ceiling_is_a_fitted_threshold_on_hidden_suitability(out):
    ceiling = json.loads((out / "metrics.json").read_text())["suitability_ceiling"]
    assert set(ceiling) == {"start", "end"}
    for values in ceiling.values():
        assert set(values) == {"threshold", "fit", "train", "test"}
        assert 0.0 <= values["threshold"] <= 1.0 + 1e-9  # at most just above the largest suitability
        assert all(0.0 <= values[k] <= 1.0 for k in ("fit", "train", "test"))


def test_recording_has_video_scores_and_cut_markers(out):
    paths = set(entity_paths(out / "ch6_cuts.rrd"))
    assert recorded_views(out / "ch6_cuts.rrd") and views_without_data(out / "ch6_cuts.rrd") == []  # the blueprint names only views with data
    videos = {p.split("/")[2] for p in paths if p.startswith("/cuts/")}
    assert "raw_000" in videos and any(v.startswith("video_") for v in videos)
    name = next(v for v in videos if v.startswith("video_"))
    for leaf in ("video", "scores/start", "scores/end", "cuts/detected", "cuts/start", "cuts/end", "events"):
        assert f"/cuts/{name}/{leaf}" in paths
