"""The Chapter 5 notebook in the smoke profile, run through `dvc repro`: what it leaves in reports/."""

import json

import pandas as pd
import pytest
import trimesh
from ledger import check_ledger

from semstruct.methods.ea3d.segmenter import load_segmenter
from semstruct.viz.blueprint import recorded_views, views_without_data
from semstruct.viz.recording import entity_paths

pytestmark = pytest.mark.slow

METHODS = ["DreamFusion w/o NP", "DreamFusion w/ NP", "EA3D (SDS)", "EA3D (replace)"]


@pytest.fixture(scope="module")
def out(smoke_repo):
    return smoke_repo / "reports" / "ch5_ea3d"


def test_tables_cover_every_method_scene_and_resolution(out):
    table51 = pd.read_csv(out / "tables" / "table5_1_content_editing.csv", index_col=0)
    assert list(table51.index) == METHODS
    assert table51["UP-CLIP ↑"].between(-1, 1).all() and table51["CLIP ↑"].between(-1, 1).all()
    masks = pd.read_csv(out / "tables" / "fig5_5_mask_quality.csv")
    # the smoke scene has two items: one row each
    assert list(masks["item"]) == ["ladybug", "mug"]
    assert masks[["iou_raw", "iou_occupancy", "consistency_raw", "consistency_occupancy", "iou_3d"]].stack().between(0, 1).all()
    prompts = pd.read_csv(out / "tables" / "prompt_kinds.csv")
    assert set(prompts["prompt"]) == {"text", "point", "box"}
    resolution = pd.read_csv(out / "tables" / "fig5_6_resolution.csv", index_col=0)
    assert list(resolution.index) == [16, 32]
    dmtet = pd.read_csv(out / "tables" / "dmtet_distillation.csv")
    assert set(dmtet["init"]) == {"mask", "sphere"}
    cost = pd.read_csv(out / "tables" / "compute_cost.csv", index_col=0)
    assert list(cost.index) == ["occupancy network", "segmenter"] and (cost["GFLOPs per query"] > 0).all()
    sequence = pd.read_csv(out / "tables" / "sequential_edits.csv")
    assert list(sequence["step"]) == [0, 1, 2] and (sequence["networks"] == 3).all()


def test_claims_metrics_meshes_models_and_recording(out):
    claims = check_ledger(json.loads((out / "claims.json").read_text()))
    assert set(claims) == {"ea3d_beats_dreamfusion_editing", "negative_prompt_strengthens_dreamfusion", "transform_leaves_rest_untouched",
                           "occupancy_cheaper_than_segmenter", "occupancy_more_consistent_than_raw_masks",
                           "native_resolution_segmentation_suffices", "mask_initialisation_needed"}
    # one run of each DMTet initialisation: no spread, so the claim is recorded as untested
    assert claims["mask_initialisation_needed"]["reproduced"] is None
    assert all(c["reproduced"] in (True, False) for k, c in claims.items() if k != "mask_initialisation_needed")
    for edit_claim in ("ea3d_beats_dreamfusion_editing", "negative_prompt_strengthens_dreamfusion"):
        if claims[edit_claim]["measured"]["scenes"] < 2:  # one scene: no spread, so no verdict either way
            assert claims[edit_claim]["verdict"] == "inconclusive"
    sizing = claims["ea3d_beats_dreamfusion_editing"]["sizing"]
    assert sizing["CLIP"]["paper_effect"] == pytest.approx(0.3304 - 0.2457) and set(sizing) == {"CLIP", "UP-CLIP"}
    cost = claims["occupancy_cheaper_than_segmenter"]["measured"]["gflops_per_query"]
    assert (cost["occupancy network"] < cost["segmenter"]) == (claims["occupancy_cheaper_than_segmenter"]["verdict"] == "reproduced")
    untouched = claims["transform_leaves_rest_untouched"]
    assert (untouched["verdict"] == "reproduced") == all(v == 0 for v in untouched["measured"]["changed pixels outside the moved part"].values())
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["claims"] == 7 and 0 <= metrics["iou_3d"] <= 1
    for name in ("leaf_ladybug_mug_moved", "leaf_ladybug_mug_replaced", "leaf_ladybug_mug_sequential"):
        mesh = trimesh.load(out / "meshes" / f"{name}.ply", force="mesh")
        assert isinstance(mesh, trimesh.Trimesh) and len(mesh.faces) > 0
        assert (out / "meshes" / f"{name}.obj").is_file()
    segmenter, grounder = load_segmenter(out / "models" / "segmenter.pt")
    assert grounder is not None
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"fig5_3_content_editing.png", "fig5_4_transformations.png", "fig5_5_occupancy_vs_segmenter.png",
            "fig5_6_resolution.png", "fig5_7_mask_initialisation.png"} <= figures
    paths = set(entity_paths(out / "ch5_ea3d.rrd"))
    assert recorded_views(out / "ch5_ea3d.rrd") and views_without_data(out / "ch5_ea3d.rrd") == []  # the blueprint names only views with data
    scene = "/ea3d/leaf_ladybug_mug"
    assert {f"{scene}/gt/mesh", f"{scene}/views/view0/image", f"{scene}/views/view0/masks", f"{scene}/occupancy/ladybug",
            f"{scene}/occupancy/rest", f"{scene}/dmtet/rest"} <= paths
    assert "/ea3d/edits/leaf_ladybug+mug_moved/render".replace("+", "_") in paths
