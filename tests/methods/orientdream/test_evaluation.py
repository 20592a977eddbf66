"""Tests of semstruct.methods.orientdream.evaluation: rings, orientation scores and the view-gradient stand-in of Zero123grad."""

import numpy as np
import pytest
import torch

from semstruct.methods.orientdream.diffusion import NoiseSchedule
from semstruct.methods.orientdream.evaluation import circular_error_deg, orientation_scores, ring_poses, view_gradient_norm
from semstruct.render.object_views import orbit_pose


def test_ring_poses_are_orbit_cameras_evenly_spaced():
    poses, az = ring_poses(4, 15.0, start_deg=10.0)
    np.testing.assert_allclose(az, [10, 100, 190, 280])
    np.testing.assert_allclose(poses[2], orbit_pose(190.0, 15.0))
    with pytest.raises(ValueError, match="n_views must be a positive integer"):
        ring_poses(0, 0.0)


def test_circular_error_and_orientation_scores():
    np.testing.assert_allclose(circular_error_deg([350, 10, 90], [10, 350, 270]), [20, 20, 180])
    scores = orientation_scores([0, 100, 181, 300], [10, 90, 0, 300])
    # bins of 45° centred on 0: 0 and 10 share bin 0, 100/90 bin 2, 181/0 differ, 300/300 agree
    assert scores["accuracy"] == 0.75
    assert scores["azimuth_error_deg"] == pytest.approx((10 + 10 + 179 + 0) / 4)
    with pytest.raises(ValueError, match="one equal, non-empty shape"):
        orientation_scores([1, 2], [1])


class OracleGuidance:
    """ε̂ of a model that knows the clean image: ε̂ = (x_t − √ᾱ x0) / √(1 − ᾱ)."""

    def __init__(self, x0):
        self.schedule, self.x0 = NoiseSchedule(), x0

    def eps(self, x_t, t, poses, azimuths, elevations):
        ab = self.schedule.alphas_cumprod[t].float()[:, None, None, None]
        return (x_t - ab.sqrt() * self.x0) / (1 - ab).sqrt()


def test_view_gradient_is_zero_for_the_views_the_prior_expects_and_grows_with_the_difference():
    torch.manual_seed(0)
    target = torch.rand(3, 3, 8, 8)
    guidance = OracleGuidance(2 * target - 1)
    poses, az = ring_poses(3, 0.0)
    el = np.zeros(3)
    gen = torch.Generator().manual_seed(0)
    assert view_gradient_norm(guidance, target, poses, az, el, generator=gen) < 1e-4
    near = view_gradient_norm(guidance, (target + 0.05).clamp(0, 1), poses, az, el, generator=torch.Generator().manual_seed(0))
    far = view_gradient_norm(guidance, 1 - target, poses, az, el, generator=torch.Generator().manual_seed(0))
    assert 0 < near < far
