import numpy as np
import pytest
import torch

from ea3d_settings import field_fit_settings

from semstruct.data.synth.objects import make_object
from semstruct.methods.ea3d.object_field_fit import fit_field_to_views, view_psnr
from semstruct.nn.object_field import ObjectField, ObjectFieldConfig, render_views
from semstruct.render.object_views import orbit_pose, render_object
from semstruct.render.raycast import default_intrinsics

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def test_view_psnr_matches_the_definition():
    a = np.zeros((2, 2, 3), np.uint8)
    b = np.full((2, 2, 3), 255, np.uint8)
    assert view_psnr(a, b) == pytest.approx(0.0)
    c = a.copy()
    c[0, 0] = 255
    assert view_psnr(a, c) == pytest.approx(-10 * np.log10(0.25))
    assert view_psnr(a, c, mask=np.array([[False, True], [True, True]])) == np.inf
    assert np.isnan(view_psnr(a, c, mask=np.zeros((2, 2), bool)))
    with pytest.raises(ValueError, match="both be uint8"):
        view_psnr(a, c.astype(float))


def test_fit_field_to_views_reconstructs_held_out_views_of_an_object():
    obj = make_object("mug", np.random.default_rng(1))
    K = default_intrinsics(24, 24)
    poses = np.stack([orbit_pose(a, e) for a, e in zip(np.linspace(0, 360, 12, endpoint=False), [0, 30, 15] * 4)])
    views = [render_object(obj, K, p, 24, 24) for p in poses]
    images, alphas = np.stack([v[0] for v in views]), np.stack([v[1] for v in views])
    field = ObjectField(ObjectFieldConfig(seed=2))
    history = fit_field_to_views(field, images, poses, K, field_fit_settings(iterations=150, rays_per_step=512, n_samples=24), alphas=alphas, progress=False)
    assert history["psnr"].iloc[-10:].mean() > history["psnr"].iloc[:10].mean() + 5
    held = orbit_pose(50.0, 20.0)
    truth = render_object(obj, K, held, 24, 24)[0]
    with torch.no_grad():
        pred = (render_views(field, held[None], K, 24, 24, n_samples=32)[0].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    assert view_psnr(pred, truth) > 18


def test_fit_field_to_views_checks_its_inputs():
    field = ObjectField()
    K = default_intrinsics(8, 8)
    with pytest.raises(ValueError, match="uint8"):
        fit_field_to_views(field, np.zeros((2, 8, 8, 3)), np.zeros((2, 4, 4)), K, field_fit_settings())
    with pytest.raises(ValueError, match="alphas"):
        fit_field_to_views(field, np.zeros((2, 8, 8, 3), np.uint8), np.tile(np.eye(4), (2, 1, 1)), K, field_fit_settings(), alphas=np.zeros((2, 8, 7), bool))
    with pytest.raises(ValueError, match="rays_per_step"):
        field_fit_settings(rays_per_step=0)
