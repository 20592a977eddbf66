"""The Chapter 3 notebook in the smoke profile, run through `dvc repro`: what it leaves in reports/."""

import json

import pandas as pd
import pytest
from ledger import check_ledger

from semstruct.data.formats.neural_rgbd import read_neural_rgbd_scene
from semstruct.data.formats.replica import read_replica_scene
from semstruct.viz.blueprint import recorded_views, views_without_data
from semstruct.viz.recording import entity_paths

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def out(smoke_repo):
    return smoke_repo / "reports" / "ch3_planarnerf"


def test_tables_3_1_and_3_2_hold_planarnerf_and_the_chapter2_rows_on_both_sets(out):
    table31 = pd.read_csv(out / "tables" / "table3_1_geometry.csv", index_col=[0, 1])
    assert set(table31.index.get_level_values(0)) == {"A", "B"}
    assert list(dict.fromkeys(table31.index.get_level_values(1))) == ["TSDF + Seq-RANSAC", "Plane sweep + PEAC", "PlanarRecon", "UniPlane", "PlanarNeRF-SS"]
    nerf = table31.xs("PlanarNeRF-SS", level=1)
    split = nerf["SDF + colour (ms/it)"] + nerf["plane labels + plane MLP (ms/it)"]
    assert ((split - nerf["Time (ms/iteration) ↓"]).abs() < 1e-3).all() and (nerf["Mem. (MB) ↓"] > 0).all()
    table32 = pd.read_csv(out / "tables" / "table3_2_segmentation.csv", index_col=[0, 1])
    assert {"PlanarNeRF-S", "PlanarNeRF-SS"} <= set(table32.index.get_level_values(1))
    assert table32["RI ↑"].between(0, 1).all() and (table32["VOI ↓"] >= 0).all()


def test_ablation_tables_follow_the_smoke_grid(out):
    t34 = pd.read_csv(out / "tables" / "table3_4_tau_dist.csv", index_col=0)
    assert list(t34.index) == [0.1, 0.3]
    assert list(pd.read_csv(out / "tables" / "table3_5_psi.csv", index_col=0).index) == [0.9, 0.999]
    assert len(pd.read_csv(out / "tables" / "table3_3_similarity.csv")) == 2
    samples = pd.read_csv(out / "plots" / "samples_ablation.csv")
    assert list(samples.rays) == [256, 512] and (samples.fps > 0).all()
    fitter = pd.read_csv(out / "plots" / "fitter_ablation.csv")
    assert sorted(fitter.value) == [0.02, 0.05] and set(fitter.parameter) == {"epsilon"}
    blocking = pd.read_csv(out / "tables" / "fig3_9_blocking.csv", index_col=0)
    assert len(blocking) == 2


def test_claims_are_decided_from_the_tables(out):
    claims = check_ledger(json.loads((out / "claims.json").read_text()))
    assert {
        "ss_beats_baselines", "planarrecon_best_baseline", "ss_best_every_geometry_metric", "s_best_segmentation", "ss_segmentation_ri_sc", "s_beats_ss", "ss_memory_lowest",
        "ss_time_vs_baselines", "time_split", "points_to_plane_best", "tau_dist_best", "psi_best", "fig3_6_samples_tradeoff",
        "fig3_8_fitter_choice", "blocking_lowers_geometry_error", "fig3_7_without_annotations",
    } == set(claims)
    # an ablation on one room has no spread: undecided, never decided by the sign of one difference
    for name in ("tau_dist_best", "psi_best", "fig3_8_fitter_choice"):
        if claims[name]["measured"].get("rooms") == 1:
            assert claims[name]["verdict"] == "inconclusive", name
    assert claims["fig3_7_without_annotations"]["reproduced"] is None
    blocking = pd.read_csv(out / "tables" / "fig3_9_blocking.csv", index_col=0)
    error = (blocking.acc + blocking.comp).to_dict()
    measured = claims["blocking_lowers_geometry_error"]["measured"]["acc + comp (m)"]
    assert measured["blocking"] == pytest.approx(error[True], abs=1e-3)
    if claims["blocking_lowers_geometry_error"]["measured"]["rooms"] < 2:  # one room: no spread, so no verdict either way
        assert claims["blocking_lowers_geometry_error"]["verdict"] == "inconclusive"
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["claims"] == len(claims) and 0 < metrics["planarnerf_plane_share"] < 1


def test_figures_and_scenes_in_the_other_layouts(out):
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"fig3_1_progress.png", "fig3_6_samples.png", "fig3_7_scenes.png", "fig3_8_epsilon.png", "fig3_9_error_maps.png"} <= figures
    params = json.loads((out / "run.json").read_text())["params"]
    size = (params["extra_width"], params["extra_height"])
    replica = read_replica_scene(out / "scenes" / "replica" / "room0", K=[[1, 0, 0], [0, 1, 0], [0, 0, 1]], image_size=size)
    assert len(replica) == params["extra_frames"] == len(read_neural_rgbd_scene(out / "scenes" / "neural_rgbd" / "room0"))
    scenes = pd.read_csv(out / "tables" / "fig3_7_scenes.csv", index_col=0)
    assert scenes.loc["replica", "poses"] == "tracked" and scenes.loc["replica_gt_poses", "ATE (m)"] == 0.0
    assert 0 < scenes.loc["replica", "ATE (m)"] < 1.0


def test_recording_has_the_online_run_and_the_meshes(out):
    paths = set(entity_paths(out / "ch3_planarnerf.rrd"))
    assert recorded_views(out / "ch3_planarnerf.rrd") and views_without_data(out / "ch3_planarnerf.rrd") == []  # the blueprint names only views with data
    room = "/planarnerf/set_A/room0"
    assert {f"{room}/camera/image", f"{room}/rendered/depth", f"{room}/rendered/planes", f"{room}/memory_bank/labelled_points", f"{room}/mesh"} <= paths
    assert {f"{room}/final/planarnerf_ss", f"{room}/final/planarnerf_s", f"{room}/gt/points"} <= paths
    assert {"/planarnerf/replica/mesh", "/planarnerf/replica/trajectory/estimated", "/planarnerf/neural_rgbd/mesh"} <= paths
