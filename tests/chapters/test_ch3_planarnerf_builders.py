"""semstruct.chapters.ch3_planarnerf: every parameter reaches its library setting, and only from there."""

import dataclasses

import pytest
from builder_checks import constructed_fields, fields_with_library_defaults

from semstruct.chapters.ch3_planarnerf import (
    FITTER_PARAMETERS,
    Ch3PlanarnerfParams,
    field_config,
    fitter_params,
    online_settings,
    tracking_settings,
)
from semstruct.methods.planarnerf.field import PlanarNeRFConfig
from semstruct.methods.planarnerf.online import OnlineSettings
from semstruct.methods.planarnerf.plane_fitting import FitterParams
from semstruct.methods.planarnerf.tracking import TrackingSettings

SETTINGS_CLASSES = (
    "semstruct.methods.planarnerf.online:OnlineSettings",
    "semstruct.methods.planarnerf.tracking:TrackingSettings",
    "semstruct.methods.planarnerf.plane_fitting:FitterParams",
    "semstruct.methods.planarnerf.field:PlanarNeRFConfig",
)

#: Every value differs from its default, so a parameter that does not arrive shows.
CHANGED = Ch3PlanarnerfParams(
    seed=7, iterations_per_frame=3, first_frame_iterations=9, rays=300, n_samples=10, keyframe_every=4, lr=0.02,
    trunc=0.15, n_planes=20, similarity="corrected", tau_dist=0.2, psi=0.95, n_min=4, epsilon=0.03,
    epsilon_cluster=0.5, tau_n=0.8, p_hat=0.2, block_plane_gradients=False, tracking=True, tracking_iterations=6,
    tracking_lr=0.002, tracking_rays=256, tracking_samples=12,
)


def test_changed_values_differ_from_the_defaults():
    defaults = Ch3PlanarnerfParams()
    same = [k for k in CHANGED.model_fields_set if getattr(CHANGED, k) == getattr(defaults, k)]
    assert not same


def test_online_settings_take_every_parameter():
    s = online_settings(CHANGED)
    assert isinstance(s, OnlineSettings)
    for name in ("iterations_per_frame", "first_frame_iterations", "rays", "keyframe_every", "n_samples", "lr",
                 "similarity", "tau_dist", "psi", "block_plane_gradients", "n_planes", "seed"):
        assert getattr(s, name) == getattr(CHANGED, name), name
    assert s.labels == "self_supervised" and online_settings(CHANGED, labels="supervised").labels == "supervised"
    assert s.fitter == fitter_params(CHANGED) and s.field_config == field_config(CHANGED)
    assert s.tracking == tracking_settings(CHANGED)


def test_tracking_is_off_unless_the_parameter_is_on():
    assert online_settings(CHANGED.model_copy(update={"tracking": False})).tracking is None
    assert online_settings(Ch3PlanarnerfParams()).tracking is None


def test_fitter_takes_theta():
    f = fitter_params(CHANGED)
    assert isinstance(f, FitterParams)
    assert {n: getattr(f, n) for n in FITTER_PARAMETERS} == {n: getattr(CHANGED, n) for n in FITTER_PARAMETERS}
    assert {f.name for f in dataclasses.fields(FitterParams)} == set(FITTER_PARAMETERS)


def test_tracking_settings_take_rays_samples_steps_and_one_lr():
    t = tracking_settings(CHANGED)
    assert isinstance(t, TrackingSettings)
    assert (t.iterations, t.rays, t.n_samples, t.lr_rot, t.lr_trans) == (6, 256, 12, 0.002, 0.002)
    assert t.const_speed is True


def test_field_config_takes_the_truncation():
    c = field_config(CHANGED)
    assert isinstance(c, PlanarNeRFConfig) and c.trunc == 0.15


def test_the_chapter_tracker_is_the_one_the_notebook_always_used():
    """The tracker's rays and samples were literals of the notebook (512, 16) before they were parameters."""
    t = tracking_settings(Ch3PlanarnerfParams())
    assert (t.rays, t.n_samples) == (512, 16)


@pytest.mark.parametrize("profile", ["smoke", "default", "paper"])
def test_tracker_rays_and_samples_are_the_same_in_every_profile(repo_root, profile):
    from semstruct.config import chapter_params, load_params_file

    _, params = chapter_params(load_params_file(repo_root / "params.yaml"), "ch3_planarnerf", profile=profile, root=repo_root)
    assert (params["tracking_rays"], params["tracking_samples"]) == (512, 16)


def test_no_field_a_builder_sets_has_a_library_default():
    seen = constructed_fields(lambda: online_settings(CHANGED), SETTINGS_CLASSES)
    assert set(seen) == {OnlineSettings, TrackingSettings, FitterParams, PlanarNeRFConfig}
    assert fields_with_library_defaults(seen) == []
