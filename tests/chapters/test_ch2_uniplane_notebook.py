"""The Chapter 2 notebook in the smoke profile, run through `dvc repro`: what it leaves in reports/."""

import json

import pandas as pd
import pytest
import torch
from ledger import check_ledger
from scipy.stats import sem
from scipy.stats import t as t_dist

from semstruct.data.formats.planarrecon_gt import read_planarrecon_annotation
from semstruct.data.formats.scannet import read_scannet_scene
from semstruct.methods.uniplane import UniPlaneConfig, UniPlaneNet
from semstruct.methods.uniplane.comparison import METHODS
from semstruct.viz.blueprint import recorded_views, views_without_data
from semstruct.viz.recording import entity_paths

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def out(smoke_repo):
    return smoke_repo / "reports" / "ch2_uniplane"


def test_tables_cover_every_row_on_both_sets(out):
    table21 = pd.read_csv(out / "tables" / "table2_1_geometry.csv", index_col=[0, 1])
    assert set(table21.index.get_level_values(0)) == {"A", "B"}
    assert list(dict.fromkeys(table21.index.get_level_values(1))) == ["TSDF + Seq-RANSAC", "Plane sweep + PEAC", "PlanarRecon", "UniPlane"]
    assert {"Comp ↓", "Acc ↓", "Recall ↑", "Prec ↑", "F-score ↑", "Max Mem. (MB) ↓", "Time (ms/keyframe) ↓"} == set(table21.columns)
    table22 = pd.read_csv(out / "tables" / "table2_2_segmentation.csv", index_col=[0, 1])
    assert list(table22.columns) == ["VOI ↓", "RI ↑", "SC ↑"] and (table22["RI ↑"].between(0, 1)).all()
    assert list(pd.read_csv(out / "tables" / "table2_3_std.csv", index_col=0).index) == ["PlanarRecon", "PlanarRecon w/ std", "UniPlane w/o std", "UniPlane"]
    assert list(pd.read_csv(out / "tables" / "table2_4_tracking.csv", index_col=0).index) == ["UniPlane w/ heuristic tracking", "UniPlane"]
    per_room = pd.read_csv(out / "plots" / "per_room_results.csv")
    assert set(per_room.method) == set(METHODS) and (per_room.ms_per_keyframe > 0).all()


def test_claims_are_decided_from_the_tables(out):
    claims = check_ledger(json.loads((out / "claims.json").read_text()))
    assert {
        "fscore_vs_planarrecon", "comp_acc_vs_planarrecon", "segmentation_vs_planarrecon", "ri_vs_planarrecon", "uniplane_best_fscore",
        "memory_highest", "time_per_keyframe", "fewer_parameters_than_planarrecon", "fig2_4_normal_errors", "fig2_4_more_planes", "std_helps_both",
        "std_helps_uniplane_more", "query_tracking_beats_heuristic", "tracking_recall_gain_larger", "rendering_loss_fits_images",
    } == set(claims)
    summary = pd.read_csv(out / "tables" / "all_metrics.csv", index_col=[0, 1])
    for s in ("A", "B"):
        measured = claims["fscore_vs_planarrecon"]["measured"][f"set {s}"]
        assert measured["UniPlane"] == pytest.approx(summary.loc[(s, "UniPlane"), "fscore"], abs=1e-3)
    # the tracking verdict, recomputed from the per-room results of each seed: paired F1 gain beyond its 95 % Student-t
    # margin, decided where every seed decides it alike, or untested when neither tracking gave a plane anywhere in a seed
    per_room = pd.read_csv(out / "plots" / "per_room_results.csv")
    seeds = sorted(per_room.seed.unique())
    params = json.loads((out / "run.json").read_text())["params"]
    assert seeds == list(range(params["seed"], params["seed"] + params["seeds"]))
    tracking = claims["query_tracking_beats_heuristic"]
    verdicts = []
    for s in seeds:
        rows = per_room[per_room.seed == s]
        planes = rows.groupby("method").planes.sum()
        if planes["UniPlane"] == 0 and planes["UniPlane w/ heuristic tracking"] == 0:
            verdicts.append(None)
            continue
        rooms = rows.pivot_table(index=["set", "room"], columns="method", values="fscore")
        gain = rooms["UniPlane"] - rooms["UniPlane w/ heuristic tracking"]
        margin = t_dist.ppf(0.975, len(gain) - 1) * sem(gain) if len(gain) > 1 else float("inf")
        verdicts.append("reproduced" if gain.mean() > margin else "contradicted" if gain.mean() < -margin else "inconclusive")
        assert f"{gain.mean():+.3f}" in tracking["measured"]["effect"][f"seed {s}"]
    if None in verdicts:
        assert tracking["reproduced"] is None and tracking["verdict"] == "inconclusive"
    else:
        assert tracking["verdict"] == (verdicts[0] if len(set(verdicts)) == 1 else "inconclusive")
    # the plane-sweep row learns nothing: its one reconstruction stands for every seed
    peac = per_room[per_room.method == "Plane sweep + PEAC"].set_index(["seed", "set", "room"]).fscore
    assert all((peac.loc[s] == peac.loc[seeds[0]]).all() for s in seeds)
    # a claim whose table gives the effect in these units records, per seed, whether these rooms could detect it
    sizing = claims["fscore_vs_planarrecon"]["sizing"]
    assert sizing["seed 0 set A"]["paper_effect"] == pytest.approx(0.046) and sizing["seed 0 set B"]["paper_effect"] == pytest.approx(0.040)
    # the rendering loss is scored on keyframes the charts were not fitted to
    textured = pd.read_csv(out / "tables" / "textured_planes.csv") if (out / "tables" / "textured_planes.csv").exists() else None
    if textured is not None and len(textured):
        assert (textured["held-out keyframes"] > 0).all()
    if claims["rendering_loss_fits_images"]["reproduced"] is not None:
        assert "held-out" in claims["rendering_loss_fits_images"]["note"]


def test_figures_models_and_export(out):
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"data_example.png", "training_curves.png", "fig2_1_planes.png", "fig2_4_set_A.png", "fig2_4_set_B.png"} <= figures
    for name in ("planarrecon", "planarrecon_std", "uniplane_nostd", "uniplane"):
        saved = torch.load(out / "models" / f"{name}.pt", weights_only=True)
        net = UniPlaneNet(UniPlaneConfig(**saved["config"]))
        net.load_state_dict(saved["state_dict"])
    assert len(read_scannet_scene(out / "scannet" / "scene0000_00")) >= 9
    assert len(read_planarrecon_annotation(out / "scannet" / "planes_9" / "scene0000_00").normals) > 5


def test_recording_has_fragments_occupancy_and_every_method(out):
    paths = set(entity_paths(out / "ch2_uniplane.rrd"))
    assert recorded_views(out / "ch2_uniplane.rrd") and views_without_data(out / "ch2_uniplane.rrd") == []  # the blueprint names only views with data
    room = "/uniplane/set_A/room0"
    assert {f"{room}/gt/mesh", f"{room}/gt/points", f"{room}/camera/image"} <= paths
    assert f"{room}/occupancy" in paths
    assert any(p.startswith(f"{room}/plane_sweep_peac") or p.startswith(f"{room}/planarrecon/") for p in paths)
