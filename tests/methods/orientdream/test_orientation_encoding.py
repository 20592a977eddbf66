"""Tests of semstruct.methods.orientdream.orientation_encoding (camera quaternions, Eqs. (4.3)–(4.4), §4.3.1)."""

import math

import numpy as np
import pytest
import torch

from semstruct.methods.orientdream.orientation_encoding import (
    FRONT_QUATERNION,
    KINDS,
    CameraEmbedding,
    OrientationEmbedding,
    azimuth_elevation,
    camera_quaternion,
    quaternion_from_azimuth_elevation,
    quaternion_multiply,
    quaternion_to_matrix,
    sine_encoding,
    slerp,
    view_suffix,
)
from semstruct.render.object_views import orbit_pose

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def _angle(q0: torch.Tensor, q1: torch.Tensor) -> torch.Tensor:
    """Angle between unit quaternions on S³ (not between rotations: no absolute value)."""
    return torch.arccos((q0 * q1).sum(-1).clamp(-1, 1))


def test_sine_encoding_hand_value_and_layout():
    q = torch.tensor([0.1, 0.2, 0.3, 0.4], dtype=torch.float64)
    se = sine_encoding(q)
    assert se.shape == (28,)
    # Frequency-major: feature 4 (i - 1) + k is sin(i · q_k); i = 3, k = 2 (q_y = 0.3): sin(0.9).
    assert float(se[4 * 2 + 2]) == pytest.approx(0.7833269096274834, abs=1e-15)
    assert float(se[0]) == pytest.approx(math.sin(0.1), abs=1e-15)
    assert float(se[27]) == pytest.approx(math.sin(7 * 0.4), abs=1e-15)
    assert sine_encoding(torch.zeros(2, 5, 4), n_frequencies=3).shape == (2, 5, 12)


def test_front_quaternion_is_the_front_camera():
    assert torch.allclose(camera_quaternion(orbit_pose(0.0, 0.0)), torch.tensor(FRONT_QUATERNION, dtype=torch.float64), atol=1e-12)


@pytest.mark.parametrize("elevation", [-10.0, 0.0, 30.0, 60.0, 85.0])
def test_closed_form_matches_orbit_pose_and_round_trips(elevation):
    azimuths = [-180.0, -179.0, -90.0, -12.5, 0.0, 33.0, 90.0, 179.0, 180.0, 270.0, 359.0]
    poses = np.stack([orbit_pose(a, elevation) for a in azimuths])
    q_pose = camera_quaternion(poses)
    q_closed = quaternion_from_azimuth_elevation(torch.tensor(azimuths, dtype=torch.float64), elevation)
    assert torch.allclose(q_pose, q_closed, atol=1e-12)
    assert torch.allclose(q_pose.norm(dim=-1), torch.ones(len(azimuths), dtype=torch.float64))
    assert np.allclose(quaternion_to_matrix(q_pose).numpy(), poses[:, :3, :3], atol=1e-12)
    az, el = azimuth_elevation(poses)
    expected = [((a + 180.0) % 360.0) - 180.0 if a != 180.0 and a != -180.0 else 180.0 for a in azimuths]
    assert np.allclose(az.numpy(), expected) and np.allclose(el.numpy(), elevation)


def test_quaternion_continuous_along_azimuth_except_at_the_back():
    """1° azimuth steps move q by 0.5° on S³ everywhere in (−180°, 180°); the one sign jump is at the back."""
    for elevation in (-10.0, 20.0, 60.0):
        azimuths = np.arange(-179.0, 180.0, 1.0)
        q = camera_quaternion(np.stack([orbit_pose(a, elevation) for a in azimuths]))
        steps = _angle(q[1:], q[:-1])
        assert float(steps.max()) == pytest.approx(math.radians(0.5), rel=1e-6)
        # The front half is the hemisphere around the front camera: w_r = cos(a/2)·cos(e/2) > 0.
        w_r = (q * torch.tensor(FRONT_QUATERNION, dtype=torch.float64)).sum(-1)
        expected = np.cos(np.radians(azimuths) / 2) * np.cos(np.radians(elevation) / 2)
        assert np.allclose(w_r.numpy(), expected, atol=1e-12)
        # Across the back meridian the sign flips: q(179.5) ≈ −q(−179.5).
        q_left = camera_quaternion(orbit_pose(179.5, elevation))
        q_right = camera_quaternion(orbit_pose(-179.5, elevation))
        assert float(_angle(q_left, -q_right)) < math.radians(0.6)
        # Exactly at the back the convention takes the +180° side.
        q_back = camera_quaternion(orbit_pose(180.0, elevation))
        assert float(_angle(q_back, q_left)) < math.radians(0.3)


def test_camera_quaternion_float32_matches_float64():
    poses = np.stack([orbit_pose(a, 25.0) for a in (-120.0, 0.0, 45.0, 180.0)])
    q32 = camera_quaternion(torch.tensor(poses, dtype=torch.float32))
    assert q32.dtype == torch.float32
    assert torch.allclose(q32.double(), camera_quaternion(poses), atol=1e-6)


def test_quaternion_multiply_composes_rotations():
    qa = quaternion_from_azimuth_elevation(40.0, 10.0)
    qb = quaternion_from_azimuth_elevation(-75.0, 50.0)
    r = quaternion_to_matrix(quaternion_multiply(qa, qb))
    assert torch.allclose(r, quaternion_to_matrix(qa) @ quaternion_to_matrix(qb), atol=1e-12)


def test_slerp_endpoints_unit_norm_and_constant_speed():
    q0 = quaternion_from_azimuth_elevation(10.0, 0.0)
    q1 = quaternion_from_azimuth_elevation(130.0, 40.0)
    assert torch.allclose(slerp(q0, q1, 0.0), q0, atol=1e-12)
    assert torch.allclose(slerp(q0, q1, 1.0), q1, atol=1e-12)
    t = torch.linspace(0, 1, 21, dtype=torch.float64)
    path = slerp(q0.expand(21, 4), q1.expand(21, 4), t)
    assert torch.allclose(path.norm(dim=-1), torch.ones(21, dtype=torch.float64), atol=1e-12)
    # Eq. (4.4) moves at constant angular speed: every step covers ω / 20.
    omega = float(_angle(q0, q1))
    assert torch.allclose(_angle(path[1:], path[:-1]), torch.full((20,), omega / 20, dtype=torch.float64), atol=1e-9)


def test_slerp_of_orbit_cameras_interpolates_azimuth():
    """Same elevation: slerp of the quaternions is the orbit camera at the interpolated azimuth."""
    q = slerp(quaternion_from_azimuth_elevation(20.0, 30.0), quaternion_from_azimuth_elevation(80.0, 30.0), 0.25)
    assert torch.allclose(q, quaternion_from_azimuth_elevation(35.0, 30.0), atol=1e-12)


def test_slerp_shortest_path_and_literal_formula():
    q0 = quaternion_from_azimuth_elevation(0.0, 0.0)
    q1 = quaternion_from_azimuth_elevation(60.0, 0.0)
    assert torch.allclose(slerp(q0, -q1, 0.5), slerp(q0, q1, 0.5), atol=1e-12)
    # Eq. (4.4) as printed goes the long way round to −q1.
    assert torch.allclose(slerp(q0, -q1, 1.0, shortest=False), -q1, atol=1e-12)
    assert torch.allclose(slerp(q0, q0, 0.3), q0, atol=1e-12)


@pytest.mark.parametrize(
    "azimuth, elevation, suffix",
    [
        (0.0, 0.0, ", front view"),
        (44.9, 0.0, ", front view"),
        (-44.9, 30.0, ", front view"),
        (359.0, 0.0, ", front view"),
        (45.0, 0.0, ", side view"),
        (-45.0, 0.0, ", side view"),
        (315.0, 0.0, ", side view"),
        (135.0, 0.0, ", side view"),
        (-135.0, 0.0, ", side view"),
        (135.1, 0.0, ", back view"),
        (180.0, 0.0, ", back view"),
        (-180.0, 0.0, ", back view"),
        (-135.1, 0.0, ", back view"),
        (0.0, 60.0, ", front view"),
        (0.0, 60.1, ", overhead view"),
        (180.0, 75.0, ", overhead view"),
    ],
)
def test_view_suffix_threestudio_boundaries(azimuth, elevation, suffix):
    assert view_suffix(azimuth, elevation) == suffix


def _poses(azimuths, elevation=20.0) -> torch.Tensor:
    return torch.tensor(np.stack([orbit_pose(a, elevation) for a in azimuths]), dtype=torch.float32)


@pytest.mark.parametrize("kind", KINDS)
def test_orientation_embedding_shapes_and_view_dependence(kind):
    torch.manual_seed(0)
    emb = OrientationEmbedding(kind, context_dim=16, zero_init=False)
    context = torch.randn(3, 5, 16)
    out = emb.condition(context, _poses([0.0, 90.0, 180.0]))
    assert out.shape == (3, 5, 16)
    # Same text, different views: different conditioned contexts.
    same_text = emb.condition(context[:1].expand(2, 5, 16), _poses([0.0, 90.0]))
    assert not torch.allclose(same_text[0], same_text[1], atol=1e-4)
    assert torch.equal(emb(context, _poses([0.0, 90.0, 180.0])), out)


@pytest.mark.parametrize("kind", ["quaternion_sine", "rotation_matrix", "relative_position"])
def test_additive_kinds_start_at_identity_and_learn(kind):
    emb = OrientationEmbedding(kind, context_dim=8)
    context = torch.randn(2, 4, 8)
    out = emb.condition(context, _poses([30.0, 200.0]))
    assert torch.equal(out, context)  # zero-initialised: c′ = c + 0
    out.pow(2).sum().backward()
    assert emb.mlp[-1].weight.grad.abs().sum() > 0


def test_additive_residual_is_the_same_for_every_token():
    emb = OrientationEmbedding("quaternion_sine", context_dim=8, zero_init=False)
    context = torch.randn(1, 4, 8)
    p = emb.condition(context, _poses([70.0])) - context
    assert torch.allclose(p, p[:, :1].expand(1, 4, 8), atol=1e-6)
    assert torch.allclose(p[0, 0], emb.mlp(emb.features(_poses([70.0]).double()).float())[0], atol=1e-6)


def test_features_of_each_kind():
    poses = _poses([90.0], elevation=0.0).double()
    q = camera_quaternion(poses)
    assert torch.allclose(OrientationEmbedding("quaternion_sine", 8).features(poses), sine_encoding(q))
    assert torch.allclose(OrientationEmbedding("rotation_matrix", 8).features(poses), poses[:, :3, :3].reshape(1, 9))
    rel = OrientationEmbedding("relative_position", 8, n_frequencies=2).features(poses)[0]
    a = math.pi / 2  # azimuth 90°, elevation 0
    expected = [math.sin(a), math.sin(2 * a), math.cos(a), math.cos(2 * a), 0.0, 0.0, 1.0, 1.0]
    assert torch.allclose(rel, torch.tensor(expected, dtype=torch.float64), atol=1e-6)


def test_rotary_rotates_channel_pairs_and_preserves_norms():
    emb = OrientationEmbedding("rotary", context_dim=8, n_frequencies=2)
    assert sum(p.numel() for p in emb.parameters()) == 0
    context = torch.randn(1, 3, 8, dtype=torch.float64).float()
    assert torch.allclose(emb.condition(context, _poses([0.0], elevation=0.0)), context, atol=1e-6)
    out = emb.condition(context, _poses([60.0], elevation=30.0))
    assert torch.allclose(out.norm(dim=-1), context.norm(dim=-1), atol=1e-5)
    # Pairs 0, 1 follow azimuth at frequencies 1, 2; pairs 2, 3 elevation at frequencies 1, 2.
    angles = [math.radians(60.0), math.radians(120.0), math.radians(30.0), math.radians(60.0)]
    for j, theta in enumerate(angles):
        x0, x1 = context[0, :, 2 * j], context[0, :, 2 * j + 1]
        assert torch.allclose(out[0, :, 2 * j], x0 * math.cos(theta) - x1 * math.sin(theta), atol=1e-5)
        assert torch.allclose(out[0, :, 2 * j + 1], x0 * math.sin(theta) + x1 * math.cos(theta), atol=1e-5)


def test_camera_embedding_shapes_and_zero_start():
    emb = CameraEmbedding(32)
    poses = _poses([0.0, 45.0])
    assert emb(poses).shape == (2, 32)
    assert torch.equal(emb(poses), torch.zeros(2, 32))
    emb = CameraEmbedding(32, zero_init=False)
    assert torch.allclose(emb(poses), emb(poses.reshape(2, 16)))
    assert not torch.allclose(emb(poses)[0], emb(poses)[1])


def test_validation_messages():
    with pytest.raises(ValueError, match=r"kind must be one of .*'euler'"):
        OrientationEmbedding("euler")
    with pytest.raises(ValueError, match="context_dim must be even for kind 'rotary', got 7"):
        OrientationEmbedding("rotary", context_dim=7)
    with pytest.raises(ValueError, match=r"poses must have shape \(2, 4, 4\) to match context, got \(3, 4, 4\)"):
        OrientationEmbedding("quaternion_sine", 8).condition(torch.zeros(2, 4, 8), _poses([0.0, 1.0, 2.0]))
    with pytest.raises(ValueError, match=r"context must have shape \(B, L, 8\), got \(2, 4, 6\)"):
        OrientationEmbedding("quaternion_sine", 8).condition(torch.zeros(2, 4, 6), _poses([0.0, 1.0]))
    with pytest.raises(ValueError, match=r"pose must have shape \(\.\.\., 4, 4\) or \(\.\.\., 3, 3\), got \(4, 3\)"):
        camera_quaternion(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="elevation_deg must lie strictly between -90 and 90 degrees"):
        quaternion_from_azimuth_elevation(0.0, 90.0)
    with pytest.raises(ValueError, match="n_frequencies must be a positive integer, got 0"):
        sine_encoding(torch.zeros(4), 0)
    with pytest.raises(ValueError, match=r"q must have shape \(\.\.\., 4\), got \(3,\)"):
        sine_encoding(torch.zeros(3))
    with pytest.raises(ValueError, match=r"camera must have shape \(B, 16\) or \(B, 4, 4\), got \(2, 9\)"):
        CameraEmbedding(8)(torch.zeros(2, 9))
    with pytest.raises(ValueError, match="must be finite"):
        view_suffix(float("nan"), 0.0)
