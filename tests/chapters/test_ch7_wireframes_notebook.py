"""The §7.2 notebook in the smoke profile, run through `dvc repro` (`semstruct run`): what it leaves in reports/."""

import json

import nbformat
import pandas as pd
import pytest
from ledger import check_ledger

from semstruct.data.formats.obj_wireframe import read_obj_wireframe
from semstruct.viz.blueprint import recorded_views, views_without_data
from semstruct.viz.recording import entity_paths

pytestmark = pytest.mark.slow

CLAIMS = {
    "fig7_6_popular_metrics_disagree",
    "svd_rank1",
    "bt_svd_agree",
    "raters_low_positive_agreement",
    "iou_beats_wed_on_corrupted",
    "fig7_6_iou_keeps_order",
    "iou_beats_wed_on_mixed",
    "iou_aligns_with_experts",
}
METRICS = ["corner_f1", "edge_f1", "wed", "edge_chamfer_nn", "edge_chamfer_mutual", "edge_chamfer_hungarian",
           "spectral", "hausdorff", "sap", "edge_iou", "hss"]


@pytest.fixture(scope="module")
def out(smoke_repo):
    return smoke_repo / "reports" / "ch7_wireframes"


def test_claims_ledger_is_complete_and_decided_by_code(out):
    claims = json.loads((out / "claims.json").read_text())
    assert {c["id"] for c in claims} == CLAIMS
    by_id = check_ledger(claims)
    assert all(isinstance(c["reproduced"], bool) for c in claims)
    rank1 = by_id["svd_rank1"]
    v1 = rank1["measured"]["v1"]
    assert rank1["verdict"] != ("contradicted" if v1 > 0.85 else "reproduced")  # the interval is around v1 - 0.85
    assert 0.0 <= rank1["measured"]["v1 of the zero-filled SVD (for comparison)"] <= 1.0
    assert "observed" in rank1["note"] and "simulated" in rank1["note"]
    assert rank1["sizing"][""]["paper_effect"] == pytest.approx(0.05)
    for pool in ("corrupted", "mixed"):
        iou = by_id[f"iou_beats_wed_on_{pool}"]["measured"]
        if by_id[f"iou_beats_wed_on_{pool}"]["verdict"] == "reproduced":
            assert iou["edge_iou"] > iou["wed"]
    assert set(by_id["iou_aligns_with_experts"]["measured"]["effect"]) == {"corrupted", "mixed"}
    assert by_id["fig7_6_iou_keeps_order"]["paper"]["sampled edge point IoU"]["WF2"] == 0.81


def test_metrics_json_has_every_section_and_metric(out):
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) >= {"fig7_6_intended_order", "properties_pass_rate", "consistency", "alignment_corrupted", "alignment_mixed"}
    assert set(metrics["alignment_corrupted"]) == set(METRICS)
    assert 0.0 <= metrics["consistency"]["variance_factor1"] <= 1.0
    assert all(0.0 <= v <= 1.0 for v in metrics["properties_pass_rate"].values())


def test_figures_tables_and_wireframes(out):
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert figures == {"fig7_6_example.png", "fig7_8_corruptions.png", "metric_properties.png", "rater_consistency.png", "alignment.png"}
    assert all((out / "figures" / f).stat().st_size > 10_000 for f in figures)
    properties = pd.read_csv(out / "tables" / "metric_properties.csv", index_col=0)
    assert set(properties.index) == set(METRICS) and properties.shape[1] == 10
    example = pd.read_csv(out / "tables" / "fig7_6_metrics.csv", index_col=0)
    assert list(example.columns) == ["GT", "WF1", "WF2", "WF3", "WF4"]
    gt = read_obj_wireframe(out / "wireframes" / "b00" / "gt.obj")
    assert gt.n_edges >= 15
    rankings = pd.read_csv(out / "tables" / "rankings.csv")
    assert list(rankings.columns) == ["rater", "item_a", "item_b", "item_c", "ranking"]


def test_recording_holds_pools_and_iou_cylinders(out):
    paths = set(entity_paths(out / "ch7_wireframes.rrd"))
    assert recorded_views(out / "ch7_wireframes.rrd") and views_without_data(out / "ch7_wireframes.rrd") == []  # the blueprint names only views with data
    assert "/fig7_6/b00/gt/edges" in paths
    assert {f"/fig7_6/b00/WF{k}/edges" for k in range(1, 5)} <= paths
    assert any(p.startswith("/corrupted/b00/delete_vertex_s") for p in paths)
    assert any(p.startswith("/mixed/b00/mixed") for p in paths)
    assert {"/fig7_6/b00/iou_cylinders/gt", "/fig7_6/b00/iou_cylinders/pred"} <= paths


def test_executed_notebook_shows_injected_smoke_parameters(out):
    nb = nbformat.read(out / "ch7_wireframes.ipynb", as_version=4)
    assert nb.metadata.papermill.parameters["profile"] == "smoke"
    assert all(not c.get("outputs") or all(o.get("output_type") != "error" for o in c.outputs) for c in nb.cells if c.cell_type == "code")
    run = json.loads((out / "run.json").read_text())
    assert run["profile"] == "smoke" and run["seconds"] > 0


def test_real_data_path_reads_rankings_csv_and_wireframes_dir(smoke_repo, tmp_path):
    """The exported pool and rankings, fed back as a user's own study, go through the same analysis."""
    import shutil

    import yaml
    from repo_tools import REPO_ROOT, copy_repo, run_tool

    data = tmp_path / "study"
    shutil.copytree(smoke_repo / "reports" / "ch7_wireframes" / "wireframes", data / "wireframes")
    shutil.copy(smoke_repo / "reports" / "ch7_wireframes" / "tables" / "rankings.csv", data / "rankings.csv")
    repo = copy_repo(REPO_ROOT, tmp_path / "repo")
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["ch7_wireframes"].update(rankings_csv=str(data / "rankings.csv"), wireframes_dir=str(data / "wireframes"))
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    result = run_tool("semstruct", "run", "ch7_wireframes", "--profile", "smoke", cwd=repo)
    assert result.returncode == 0, result.stderr
    out = repo / "reports" / "ch7_wireframes"
    claims = {c["id"]: c for c in json.loads((out / "claims.json").read_text())}
    assert "real rankings from" in claims["bt_svd_agree"]["note"]
    for untested in ("iou_beats_wed_on_corrupted", "iou_beats_wed_on_mixed", "iou_aligns_with_experts"):
        assert claims[untested]["reproduced"] is None
        assert claims[untested]["verdict"] == "inconclusive"
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["alignment_real"]) == set(METRICS)
    # the same rankings give the same consensus as the simulated run they came from
    simulated = json.loads((smoke_repo / "reports" / "ch7_wireframes" / "metrics.json").read_text())
    assert metrics["consistency"]["omega_bt_svd"] == pytest.approx(simulated["consistency"]["omega_bt_svd"])
