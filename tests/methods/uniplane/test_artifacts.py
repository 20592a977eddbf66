"""Tests of semstruct.methods.uniplane.artifacts: Chapter 2's outputs read back for Chapter 3."""

import json
from dataclasses import asdict, replace

import numpy as np
import pytest
import torch

from semstruct.data.synth.plane_fragments import fragment_settings, fragment_views, validation_sets
from semstruct.methods.uniplane import UniPlaneConfig, UniPlaneNet
from semstruct.methods.uniplane.artifacts import MODEL_NAMES, load_uniplane_net, read_chapter2

TINY = UniPlaneConfig(alpha=0.25, feature_channels=4, width=8, trunk_layers=1, embed_dim=4, n_queries=3, decoder_layers=1)
CH2_PARAMS = {
    "seed": 3, "n_val_rooms": 2, "width": 40, "height": 30, "voxel_size": 0.32, "label_cutoff": 0.64, "max_fragments": 1,
    "val_b_shape": "l_shaped", "val_b_furniture": 2, "occupancy_threshold": 0.5, "class_threshold": 0.5, "mask_threshold": 0.5,
    "ransac_threshold": 0.25, "sweep_depths": 8, "plane_params": "query", "geometry_threshold": 0.16,
}


def _save(net: UniPlaneNet, path):
    torch.save({"config": asdict(net.config), "state_dict": net.state_dict()}, path)


@pytest.fixture(scope="module")
def ch2_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ch2")
    (folder / "models").mkdir()
    torch.manual_seed(0)
    for name in MODEL_NAMES:
        _save(UniPlaneNet(replace(TINY, use_queries="uniplane" in name, use_std=not name.endswith("nostd") and name != "planarrecon")), folder / "models" / f"{name}.pt")
    (folder / "run.json").write_text(json.dumps({"chapter": "ch2_uniplane", "params": CH2_PARAMS}))
    return folder


def test_a_saved_network_loads_with_its_weights(tmp_path):
    torch.manual_seed(1)
    net = UniPlaneNet(TINY)
    _save(net, tmp_path / "net.pt")
    loaded = load_uniplane_net(tmp_path / "net.pt")
    assert not loaded.training and loaded.config == TINY
    for (k, a), b in zip(net.state_dict().items(), loaded.state_dict().values()):
        assert torch.equal(a, b), k


def test_bad_network_files_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="run the ch2_uniplane stage first"):
        load_uniplane_net(tmp_path / "missing.pt")
    torch.save({"weights": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a Chapter 2 network file"):
        load_uniplane_net(tmp_path / "other.pt")
    blob = {"config": asdict(TINY), "state_dict": UniPlaneNet(replace(TINY, width=12)).state_dict()}
    torch.save(blob, tmp_path / "mismatch.pt")
    with pytest.raises(ValueError, match="weights do not match"):
        load_uniplane_net(tmp_path / "mismatch.pt")
    (tmp_path / "garbage.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="not a readable torch file"):
        load_uniplane_net(tmp_path / "garbage.pt")


def test_chapter2_rooms_are_the_rooms_chapter2_validated_on(ch2_dir):
    run = read_chapter2(ch2_dir, 1)
    base, set_b = fragment_settings(
        width=40, height=30, voxel_size=0.32, label_cutoff=0.64, max_fragments=1, val_b_shape="l_shaped", val_b_furniture=2
    )
    expected = validation_sets(3, 2, base, set_b)  # Chapter 2's sets, larger: their first rooms are the same
    for s in ("A", "B"):
        assert len(run.val_sets[s]) == 1
        np.testing.assert_array_equal(run.val_sets[s][0].gt_points, expected[s][0].gt_points)
        np.testing.assert_array_equal(run.val_sets[s][0].fragments[0].depths, expected[s][0].fragments[0].depths)
    assert run.settings == {"A": base, "B": set_b} and run.threshold == 0.16 and run.inference.sweep_depths == 8
    assert run.models.uniplane.config.use_queries and not run.models.planarrecon.config.use_queries


def test_missing_run_and_too_many_rooms_are_refused(ch2_dir, tmp_path):
    with pytest.raises(FileNotFoundError, match="no finished Chapter 2 run"):
        read_chapter2(tmp_path, 1)
    with pytest.raises(ValueError, match="n_rooms = 3 exceeds the 2 validation rooms"):
        read_chapter2(ch2_dir, 3)


def test_fragment_views_chain_the_keyframes_in_walk_order(ch2_dir):
    room = read_chapter2(ch2_dir, 1).val_sets["A"][0]
    views = fragment_views(room)
    frames = [(f, k) for f in room.fragments for k in range(len(f.frame_ids))]
    assert len(views.frames) == len(frames) == len(views.poses) == len(views.keyframes)
    for (fragment, k), frame, pose in zip(frames, views.frames, views.poses):
        np.testing.assert_array_equal(frame.depth, fragment.depths[k])
        np.testing.assert_array_equal(frame.plane_ids, fragment.plane_ids[k])
        np.testing.assert_array_equal(pose, fragment.poses[k])
    np.testing.assert_array_equal(views.K, room.fragments[0].K)
