"""The Chapter 6 notebook in the smoke profile, run through `dvc repro`: what it leaves in reports/."""

import json

import numpy as np
import pandas as pd
import pytest
from ledger import check_ledger

from semstruct.methods.cuts.scoring import load_cut_models
from semstruct.methods.cuts.table import TABLE_6_1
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
        "separate_beat_3way", "scores_peak_at_boundary", "peaks_agree_with_ground_truth",
    }
    # separate vs 3-way, recomputed from Table 6.1 and the clip counts: Agresti–Caffo interval of each task's
    # test-accuracy difference must lie above 0 on both tasks
    table = pd.read_csv(out / "tables" / "table_6_1.csv", index_col=0)
    clips = json.loads((out / "metrics.json").read_text())["clips"]
    parts = []
    for task in ("start", "end"):
        n = clips[f"{task}_test"]
        a, b = (table.loc[TABLE_6_1[i].name, f"{task} test"] for i in (0, 1))
        pa, pb = (a * n + 1) / (n + 2), (b * n + 1) / (n + 2)
        half = 1.96 * np.sqrt(pa * (1 - pa) / (n + 2) + pb * (1 - pb) / (n + 2))
        parts.append("reproduced" if pa - pb - half > 0 else "contradicted" if pa - pb + half < 0 else "inconclusive")
    expected = "reproduced" if parts == ["reproduced"] * 2 else "contradicted" if "contradicted" in parts else "inconclusive"
    assert claims["separate_beat_3way"]["verdict"] == expected
    assert "not people" in claims["peaks_agree_with_ground_truth"]["note"]


def test_fig_6_6_csv_and_figures(out):
    for task, offsets in (("start", np.arange(16)), ("end", np.arange(-15, 1))):
        df = pd.read_csv(out / "plots" / f"score_vs_offset_{task}.csv")
        np.testing.assert_array_equal(df["offset"], offsets)
        assert {"mean", "std"} <= set(df.columns)
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"fig_6_6_score_vs_offset.png", "fig_6_9_test_video.png", "fig_6_9_bikes.png"} <= figures
    agreement = pd.read_csv(out / "tables" / "table_6_2_agreement.csv", index_col=0)
    assert list(agreement.index) == ["GT (editor boundaries)", "model peaks vs valleys"]


def test_saved_tool_model_is_label_free_and_loads(out):
    models = load_cut_models(out / "cut_model.pt")
    assert "mask" not in models.channels
    metrics = json.loads((out / "metrics.json").read_text())
    tool_row = TABLE_6_1[metrics["tool_model_row"] - 1]
    assert "mask" not in tool_row.channels and tuple(models.channels) == tool_row.channels
    assert metrics["cut_detection"]["recall"] > 0.9


def test_recording_has_video_scores_and_cut_markers(out):
    paths = set(entity_paths(out / "ch6_cuts.rrd"))
    assert recorded_views(out / "ch6_cuts.rrd") and views_without_data(out / "ch6_cuts.rrd") == []  # the blueprint names only views with data
    videos = {p.split("/")[2] for p in paths if p.startswith("/cuts/")}
    assert "raw_000" in videos and any(v.startswith("video_") for v in videos)
    name = next(v for v in videos if v.startswith("video_"))
    for leaf in ("video", "scores/start", "scores/end", "cuts/detected", "cuts/start", "cuts/end", "events"):
        assert f"/cuts/{name}/{leaf}" in paths
