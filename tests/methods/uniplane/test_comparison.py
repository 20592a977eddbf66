"""The Chapter 2 method runner and UniPlane's mask read-out of plane parameters."""

import numpy as np
import pytest

from semstruct.chapters.ch2_uniplane import Ch2UniplaneParams, inference_settings
from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.methods.uniplane import UniPlaneConfig, UniPlaneNet, mask_plane_parameters
from semstruct.methods.uniplane.comparison import METHODS, ChapterModels, InferenceSettings, reconstruct, run_methods
from semstruct.methods.uniplane.texture import refine_textures
from semstruct.render.plane_render import planes_from_set
from semstruct.types.fragments import FragmentSettings
from semstruct.types.plane_set import PlaneSet

pytestmark = pytest.mark.trains

#: Chapter 2's inference thresholds (0.5, 0.5, 0.5; Seq-RANSAC 0.25 m; 48 sweep depths; query plane parameters).
INFERENCE = inference_settings(Ch2UniplaneParams())


@pytest.fixture(scope="module")
def room():
    return make_fragment_scene(0, np.random.default_rng(4), FragmentSettings(max_fragments=1))


def _oracle(room):
    frag = room.fragments[0]
    labels = frag.labels.reshape(-1)
    keep = labels > 0
    return PlaneSet(room.scene.planes, frag.centers()[keep], labels[keep], frag.voxel_size)


def test_run_methods_scores_times_and_keys_every_room(room):
    oracle = _oracle(room)
    calls = []

    def fake(method, r, models, settings):
        calls.append(method)
        return (oracle if method == "UniPlane" else PlaneSet.empty(oracle.voxel_size)), None

    table, planes, occupancy = run_methods({"A": [room]}, None, INFERENCE, threshold=0.08, methods=("UniPlane", "PlanarRecon"), progress=False, reconstruct_fn=fake)
    assert calls == ["UniPlane", "PlanarRecon"] and occupancy == {}
    assert list(table.method) == ["UniPlane", "PlanarRecon"]
    good, empty = table.iloc[0], table.iloc[1]
    assert good.fscore > 0.8 and empty.fscore == 0.0 and empty.planes == 0
    assert (table.ms_per_keyframe > 0).all() and (table.peak_mb >= 0).all()
    assert planes[("A", room.index, "UniPlane")] is oracle


def test_untrained_networks_run_every_row(room):
    config = UniPlaneConfig(alpha=0.5, n_queries=4, width=8, embed_dim=8, feature_channels=4, trunk_layers=1, heads=2, decoder_layers=1)
    nets = [UniPlaneNet(c) for c in (
        UniPlaneConfig(**{**config.__dict__, "use_queries": False, "use_std": False}),
        UniPlaneConfig(**{**config.__dict__, "use_queries": False}),
        UniPlaneConfig(**{**config.__dict__, "use_std": False}),
        config,
    )]
    models = ChapterModels(*nets)
    settings = InferenceSettings(occupancy_threshold=0.0, class_threshold=0.0, mask_threshold=0.0, ransac_threshold=0.25, sweep_depths=8, plane_params="query")
    for method in METHODS:
        planes, _ = reconstruct(method, room, models, settings)
        assert isinstance(planes, PlaneSet) and planes.points.shape[1] == 3
    with pytest.raises(ValueError, match="unknown method 'Atlas'"):
        reconstruct("Atlas", room, models, settings)


def test_mask_readouts_recover_a_plane():
    rng = np.random.default_rng(0)
    n = np.array([0.0, 0.6, 0.8])
    uv = rng.uniform(-1, 1, (200, 2))
    u = np.array([1.0, 0, 0]); v = np.cross(n, u)
    centres = 2.0 * n + uv[:, :1] * u + uv[:, 1:] * v + rng.normal(0, 0.01, (200, 1)) * n
    normals = n + rng.normal(0, 0.05, (200, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = 2.0 + rng.normal(0, 0.02, 200)
    labels = np.r_[np.ones(100, np.int64), np.full(100, 2)]
    for mode in ("voxels", "fit"):
        planes = mask_plane_parameters(labels, 2, centres, normals, offsets, mode)
        sign = np.sign(planes[:, :3] @ n)
        np.testing.assert_allclose(planes[:, :3] * sign[:, None], np.tile(n, (2, 1)), atol=0.03)
        np.testing.assert_allclose(planes[:, 3] * sign, 2.0, atol=0.03)
    with pytest.raises(ValueError, match="plane_params must be"):
        mask_plane_parameters(labels, 2, centres, normals, offsets, "mlp")


def test_refining_no_planes_returns_them_unchanged(room):
    frag = room.fragments[0]
    tp = planes_from_set(PlaneSet.empty(0.16), resolution=8)
    refined, history = refine_textures(tp, frag.colors, frag.K, frag.poses, steps=3, progress=False)
    assert refined is tp and len(history) == 0
