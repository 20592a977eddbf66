"""semstruct.chapters.ch5_ea3d: every parameter reaches its library setting, and only from there."""


import numpy as np
import pytest
from builder_checks import constructed_fields, fields_with_library_defaults

from semstruct.chapters.ch5_ea3d import (
    Ch5Ea3dParams,
    clip_config,
    composite_views,
    distill_settings,
    dmtet_config,
    field_fit_settings,
    occupancy_config,
    occupancy_settings,
    sds_settings,
)
from semstruct.methods.ea3d.distill import DistillSettings
from semstruct.methods.ea3d.masks import OccupancyConfig, OccupancySettings
from semstruct.methods.ea3d.object_field_fit import FieldFitSettings
from semstruct.methods.orientdream.text_to_3d import SDSSettings
from semstruct.nn.contrastive_clip import ClipConfig
from semstruct.nn.dmtet import DMTetConfig

SETTINGS_CLASSES = (
    "semstruct.methods.ea3d.object_field_fit:FieldFitSettings",
    "semstruct.methods.ea3d.masks:OccupancySettings",
    "semstruct.methods.ea3d.masks:OccupancyConfig",
    "semstruct.nn.dmtet:DMTetConfig",
    "semstruct.methods.ea3d.distill:DistillSettings",
    "semstruct.nn.contrastive_clip:ClipConfig",
    "semstruct.methods.orientdream.text_to_3d:SDSSettings",
)

#: Every value differs from its default, so a parameter that does not arrive shows.
CHANGED = Ch5Ea3dParams(
    seed=6, nerf_iterations=30, nerf_rays=256, occupancy_iterations=20, occupancy_rays=128, occupancy_samples=10, global_weight=0.5,
    dmtet_resolution=12, distill_iterations=15, distill_views=3, clip_epochs=2, clip_text_dim=32, sds_iterations=5, sds_batch=3,
    sds_lr=0.02, sds_samples=16, view_size=24,
)


def test_changed_values_differ_from_the_defaults():
    defaults = Ch5Ea3dParams()
    assert not [k for k in CHANGED.model_fields_set if getattr(CHANGED, k) == getattr(defaults, k)]


def test_fit_and_occupancy_settings_take_their_parameters():
    f = field_fit_settings(CHANGED)
    assert isinstance(f, FieldFitSettings) and (f.iterations, f.rays_per_step) == (30, 256)
    o = occupancy_settings(CHANGED)
    assert isinstance(o, OccupancySettings)
    assert (o.iterations, o.rays_per_step, o.n_samples, o.global_weight) == (20, 128, 10, 0.5)
    c = occupancy_config(CHANGED)
    assert isinstance(c, OccupancyConfig) and c.seed == 6


def test_dmtet_and_distill_settings_take_their_parameters():
    d = dmtet_config(CHANGED)
    assert isinstance(d, DMTetConfig) and (d.grid_resolution, d.seed) == (12, 6)
    s = distill_settings(CHANGED)
    assert isinstance(s, DistillSettings) and (s.iterations, s.views_per_step, s.seed) == (15, 3, 6)


def test_clip_and_sds_take_chapter_5s_own_parameters():
    c = clip_config(CHANGED)
    assert isinstance(c, ClipConfig) and (c.text_dim, c.epochs, c.seed) == (32, 2, 6)
    s = sds_settings(CHANGED, prior_size=16)
    assert isinstance(s, SDSSettings)
    assert (s.iterations, s.batch, s.lr, s.width, s.height, s.n_samples, s.seed) == (5, 3, 0.02, 16, 16, 16, 6)


def test_the_sds_batch_samples_and_clip_width_are_the_notebooks_former_literals():
    """``batch=2, n_samples=24`` and the CLIP text width 64 were literals of the notebook before they were parameters."""
    s = sds_settings(Ch5Ea3dParams(), prior_size=16)
    assert (s.batch, s.n_samples, clip_config(Ch5Ea3dParams()).text_dim) == (2, 24, 64)


@pytest.mark.parametrize("profile", ["smoke", "default", "paper"])
def test_sds_batch_samples_and_clip_width_are_the_same_in_every_profile(repo_root, profile):
    from semstruct.config import chapter_params, load_params_file

    _, params = chapter_params(load_params_file(repo_root / "params.yaml"), "ch5_ea3d", profile=profile, root=repo_root)
    assert (params["sds_batch"], params["sds_samples"], params["clip_text_dim"]) == (2, 24, 64)


def test_composite_views_cycle_through_the_pairs():
    images, parts, nouns, captions = composite_views(Ch5Ea3dParams(view_size=16), 3, 2, np.random.default_rng(0))
    assert images.shape == (6, 16, 16, 3) and parts.shape == (6, 16, 16)
    assert len(nouns) == len(captions) == 6 and captions[0] == captions[1]


def test_no_field_a_builder_sets_has_a_library_default():
    def build():
        field_fit_settings(CHANGED), occupancy_settings(CHANGED), occupancy_config(CHANGED), dmtet_config(CHANGED)
        distill_settings(CHANGED), clip_config(CHANGED), sds_settings(CHANGED, prior_size=16)

    seen = constructed_fields(build, SETTINGS_CLASSES)
    assert set(seen) == {FieldFitSettings, OccupancySettings, OccupancyConfig, DMTetConfig, DistillSettings, ClipConfig, SDSSettings}
    assert fields_with_library_defaults(seen) == []
