"""semstruct.chapters.ch2_uniplane: every parameter reaches its library setting, and only from there."""


import pytest
from builder_checks import constructed_fields, fields_with_library_defaults

from semstruct.chapters.ch2_uniplane import (
    MODEL_VARIANTS,
    Ch2UniplaneParams,
    inference_settings,
    model_variants,
    uniplane_config,
    uniplane_train_settings,
)
from semstruct.methods.uniplane.comparison import InferenceSettings
from semstruct.methods.uniplane.network import UniPlaneConfig
from semstruct.methods.uniplane.training import UniPlaneTrainSettings

SETTINGS_CLASSES = (
    "semstruct.methods.uniplane.comparison:InferenceSettings",
    "semstruct.methods.uniplane.network:UniPlaneConfig",
    "semstruct.methods.uniplane.training:UniPlaneTrainSettings",
)

#: Every value differs from its default, so a parameter that does not arrive shows.
CHANGED = Ch2UniplaneParams(
    alpha=0.75, feature_channels=8, trunk_width=24, trunk_layers=2, embed_dim=16, n_queries=20, decoder_layers=3, epochs=4,
    lr=0.004, occupancy_threshold=0.4, class_threshold=0.6, mask_threshold=0.3, plane_params="fit", ransac_threshold=0.2,
    sweep_depths=12, seed=5, seeds=3,
)


def test_changed_values_differ_from_the_defaults():
    defaults = Ch2UniplaneParams()
    assert not [k for k in CHANGED.model_fields_set if getattr(CHANGED, k) == getattr(defaults, k)]


def test_inference_settings_take_the_thresholds():
    s = inference_settings(CHANGED)
    assert isinstance(s, InferenceSettings)
    assert (s.occupancy_threshold, s.class_threshold, s.mask_threshold, s.ransac_threshold, s.sweep_depths, s.plane_params) == (
        0.4, 0.6, 0.3, 0.2, 12, "fit"
    )


def test_uniplane_config_takes_the_architecture():
    c = uniplane_config(CHANGED)
    assert isinstance(c, UniPlaneConfig)
    assert (c.alpha, c.feature_channels, c.width, c.trunk_layers, c.embed_dim, c.n_queries, c.decoder_layers) == (0.75, 8, 24, 2, 16, 20, 3)
    assert (c.heads, c.use_queries, c.use_std) == (4, True, True)


def test_model_variants_are_table_2_3s_four_networks():
    variants = model_variants(CHANGED)
    assert list(variants) == ["planarrecon", "planarrecon_std", "uniplane_nostd", "uniplane"]
    for name, cfg in variants.items():
        assert (cfg.use_queries, cfg.use_std) == MODEL_VARIANTS[name]
        assert cfg.n_queries == 20 and cfg.width == 24
    assert variants["uniplane"] == uniplane_config(CHANGED)


def test_train_settings_take_epochs_lr_and_the_backbone(tmp_path):
    weights = tmp_path / "mnasnet.pt"
    weights.write_bytes(b"")
    params = Ch2UniplaneParams.model_validate({**CHANGED.model_dump(), "mnasnet_weights": str(weights)})
    cfg = uniplane_config(params)
    s = uniplane_train_settings(params, cfg)
    assert isinstance(s, UniPlaneTrainSettings)
    assert (s.config, s.epochs, s.lr, s.backbone_weights) == (cfg, 4, 0.004, str(weights))
    assert uniplane_train_settings(CHANGED, cfg).backbone_weights is None


def test_the_library_classes_are_keyword_only():
    with pytest.raises(TypeError):
        InferenceSettings(0.5, 0.5, 0.5, 0.25, 48, "query")  # the notebook's old positional call


def test_no_field_a_builder_sets_has_a_library_default():
    def build():
        inference_settings(CHANGED)
        for cfg in model_variants(CHANGED).values():
            uniplane_train_settings(CHANGED, cfg)

    seen = constructed_fields(build, SETTINGS_CLASSES)
    assert set(seen) == {InferenceSettings, UniPlaneConfig, UniPlaneTrainSettings}
    assert fields_with_library_defaults(seen) == []
