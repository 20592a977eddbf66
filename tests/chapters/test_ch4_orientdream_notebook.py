"""The Chapter 4 notebook in the smoke profile, run through `dvc repro`: what it leaves in reports/."""

import json

import pandas as pd
import pytest
import trimesh
from ledger import check_ledger

from semstruct.data.formats.nerf_transforms import read_transforms_extra
from semstruct.methods.orientdream.variants import ENCODINGS, load_diffusion_model
from semstruct.viz.blueprint import recorded_views, views_without_data
from semstruct.viz.recording import entity_paths

pytestmark = pytest.mark.slow

T3D_METHODS = ["DreamFusion", "MVDream-style", "OrientDream-SDS", "OrientDream-decoupled"]


@pytest.fixture(scope="module")
def out(smoke_repo):
    return smoke_repo / "reports" / "ch4_orientdream"


def test_object_sets_are_transforms_folders(out):
    for name in ("textured", "plain", "held_out"):
        folders = sorted((out / "objects" / name).glob("object_*"))
        assert folders and all((f / "transforms.json").is_file() for f in folders)
        top, frames = read_transforms_extra(folders[0])
        assert {"category", "caption"} <= set(top) and {"azimuth", "elevation"} <= set(frames[0])


def test_every_variant_is_saved_and_loads(out):
    for name in ("base", *ENCODINGS):
        model = load_diffusion_model(out / "models" / f"{name}.pt")
        assert model.name == name and model.uses_camera == (name == "camera_matrix")
        assert model.schedule.prediction == "v_prediction"  # the notebook's default parameterisation, kept in the file


def test_tables_cover_every_method(out):
    orientation = pd.read_csv(out / "tables" / "orientation_accuracy.csv", index_col=0)
    assert len(orientation) == 7 and orientation.accuracy.between(0, 1).all()
    assert list(pd.read_csv(out / "tables" / "table4_1_text_to_3d.csv", index_col=0).index) == T3D_METHODS
    janus = pd.read_csv(out / "tables" / "table4_2_janus.csv", index_col=0)
    assert list(janus.index) == T3D_METHODS and (janus["% of Janus scenes ↓"] == 100 * janus["# of Janus scenes ↓"] / 1).all()
    speed = pd.read_csv(out / "tables" / "table4_3_speed.csv", index_col=0)
    assert (speed["time per scene (s) ↓"] > 0).all()
    # decoupled: nerf_steps_per_eval (2 in smoke) NeRF updates per diffusion evaluation; SDS one each
    assert speed.loc["OrientDream-decoupled", "NeRF updates"] == 2 * speed.loc["OrientDream-decoupled", "diffusion evaluations"]
    assert (speed.loc[T3D_METHODS[:3], "NeRF updates"] == speed.loc[T3D_METHODS[:3], "diffusion evaluations"]).all()
    quality = pd.read_csv(out / "tables" / "table4_4_image_quality.csv", index_col=0)
    assert {"SD (base)", "MVDream-style", "OrientDream"} <= set(quality.index) and (quality["FID ↓"] >= 0).all()
    ablation = pd.read_csv(out / "tables" / "decoupled_ablation.csv")
    assert len(ablation) == 4


def test_claims_metrics_meshes_and_recording(out):
    claims = check_ledger(json.loads((out / "claims.json").read_text()))
    assert {"explicit_orientation_beats_text_suffix", "quaternion_sine_best_encoding", "orientation_cuts_janus",
            "decoupled_faster_at_comparable_r_precision", "decoupled_fastest_of_all", "table4_1_r_precision_beats_mvdream",
            "table4_1_a_lpips_above_mvdream", "table4_1_zero123grad_comparable_to_mvdream",
            "finetune_on_real_multiview_keeps_quality", "base_model_best_on_every_metric"} == set(claims)
    speed = pd.read_csv(out / "tables" / "table4_3_speed.csv", index_col=0)
    ratio = speed.loc["OrientDream-SDS", "time per scene (s) ↓"] / speed.loc["OrientDream-decoupled", "time per scene (s) ↓"]
    assert claims["decoupled_faster_at_comparable_r_precision"]["measured"]["sds_over_decoupled_time"] == pytest.approx(ratio, abs=0.01)
    # "best of all rows": the claimed row against every other one
    assert set(claims["quaternion_sine_best_encoding"]["measured"]["effect"]) == {"vs rotation matrix", "vs relative position", "vs rotary"}
    assert set(claims["decoupled_fastest_of_all"]["measured"]["effect"]) == {"vs DreamFusion", "vs MVDream-style", "vs OrientDream-SDS"}
    assert claims["decoupled_fastest_of_all"]["sizing"]["vs OrientDream-SDS"]["paper_effect"] == pytest.approx(-1.0296, abs=1e-3)
    best = claims["base_model_best_on_every_metric"]["measured"]["effect"]
    assert {f"{m} vs {o}" for m in ("FID", "IS", "CLIP") for o in ("MVDream-style", "OrientDream")} == set(best)
    assert claims["orientation_cuts_janus"]["sizing"]["OrientDream-SDS"]["paper_effect"] == pytest.approx(-0.5781, abs=1e-3)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["claims"] == 10
    for method in ("dreamfusion", "orientdream_decoupled"):
        mesh = trimesh.load(out / "meshes" / f"{method}_0.ply", force="mesh")
        assert isinstance(mesh, trimesh.Trimesh)
        assert (out / "meshes" / f"{method}_0.obj").is_file()
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"data_examples.png", "training_curves.png", "fig4_6_orientation_control.png", "fig4_7_text_to_3d.png"} <= figures
    paths = set(entity_paths(out / "ch4_orientdream.rrd"))
    assert recorded_views(out / "ch4_orientdream.rrd") and views_without_data(out / "ch4_orientdream.rrd") == []  # the blueprint names only views with data
    assert "/orientdream/orientdream_decoupled_0/ring/view0/image" in paths
    assert "/orientdream/progress/orientdream_sds/render" in paths
