"""Tests of semstruct.methods.planarnerf.tracking (Co-SLAM tracking on a frozen map, ATE)."""

import dataclasses

import numpy as np
import planarnerf_settings
import pytest
import torch
from scipy.linalg import expm
from scipy.spatial.transform import Rotation
from torch import nn

from semstruct.methods.planarnerf.field import PlanarNeRFConfig, PlanarNeRFField
from semstruct.methods.planarnerf.tracking import (
    ate_rmse,
    pose_from_parameters,
    pose_parameters,
    predict_pose,
    track_frame,
)

LO, HI = np.array([0.0, 0.0, 0.0]), np.array([4.0, 3.0, 2.6])  # the analytic room
TRUNC = 0.1


pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def _colour(x):
    """Smooth position-dependent colour in [0.1, 0.9] (works on ndarray and Tensor)."""
    lib = torch if isinstance(x, torch.Tensor) else np
    freq = [(2.1, 1.3, 0.7), (0.9, 2.5, 1.7), (1.6, 0.6, 2.9)]
    channels = [0.5 + 0.4 * lib.sin(x[..., 0] * a + x[..., 1] * b + x[..., 2] * c + k) for k, (a, b, c) in enumerate(freq)]
    return lib.stack(channels, -1)


class BoxRoom(nn.Module):
    """The inside of the box ``[LO, HI]`` as a converged map would hold it.

    SDF: the signed distance to the nearest wall in truncation units, clamped to ``[−1, 1]``
    (what the SDF and free-space losses train a field to, Co-SLAM ``get_sdf_loss``).

    ``gain`` (1.0) is a parameter in the output, so a leak of gradient into the map would show.
    """

    def __init__(self):
        super().__init__()
        self.config = PlanarNeRFConfig(trunc=TRUNC)
        self.block_plane_gradients = True
        self.gain = nn.Parameter(torch.tensor(1.0))
        self.register_buffer("lo", torch.tensor(LO, dtype=torch.float32))
        self.register_buffer("hi", torch.tensor(HI, dtype=torch.float32))

    def forward(self, x):
        dist = torch.minimum(x - self.lo, self.hi - x).min(dim=-1).values
        return {
            "sdf": self.gain * (dist / TRUNC).clamp(-1.0, 1.0),
            "rgb": _colour(x),
            "plane_logits": torch.zeros(*x.shape[:-1], 1),
        }


def _look_at(centre, target):
    """OpenCV camera-to-world pose (x right, y down, z forward) at ``centre`` looking at ``target``, world z up."""
    f = (target - centre) / np.linalg.norm(target - centre)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([right, np.cross(f, right), f])
    pose[:3, 3] = centre
    return pose


def _render_box(pose, width=32, height=24, focal=28.0):
    """Camera directions (P, 3), rgb (P, 3) and z-depth (P,) of the box room seen from ``pose``."""
    v, u = np.mgrid[0:height, 0:width] + 0.5
    cam = np.stack([(u - width / 2) / focal, (v - height / 2) / focal, np.ones_like(u)], -1).reshape(-1, 3)
    d, o = cam @ pose[:3, :3].T, pose[:3, 3]
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (HI - o) / d, (LO - o) / d)  # exit distance through each pair of walls
    depth = t.min(axis=1)  # unit camera z: ray parameter = z-depth
    return cam, _colour(o + depth[:, None] * d), depth


def _errors(pose, gt):
    """Translation error (m) and rotation error (degrees)."""
    angle = Rotation.from_matrix(pose[:3, :3].T @ gt[:3, :3]).magnitude()
    return float(np.linalg.norm(pose[:3, 3] - gt[:3, 3])), float(np.degrees(angle))


def _random_pose(rng):
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    pose[:3, 3] = rng.normal(size=3)
    return pose


def test_pose_parameters_round_trip_and_gradient():
    rng = np.random.default_rng(0)
    poses = np.stack([_random_pose(rng) for _ in range(20)] + [np.eye(4)])
    rot, trans = pose_parameters(poses)
    assert rot.shape == (21, 4) and trans.shape == (21, 3) and bool((rot[:, 0] >= 0).all())
    np.testing.assert_allclose(pose_from_parameters(rot, trans).numpy(), poses, atol=1e-12)
    rot32, trans32 = pose_parameters(torch.as_tensor(poses[0]), dtype=torch.float32)
    assert rot32.dtype == torch.float32
    np.testing.assert_allclose(pose_from_parameters(rot32, trans32).numpy(), poses[0], atol=1e-5)

    # A non-unit quaternion gives the rotation of its normalisation.
    np.testing.assert_allclose(pose_from_parameters(3.0 * rot, trans).numpy(), poses, atol=1e-12)

    r = rot[0].clone().requires_grad_(True)
    t = trans[0].clone().requires_grad_(True)
    point = torch.tensor([0.3, -0.2, 1.5, 1.0], dtype=torch.float64)
    (pose_from_parameters(r, t) @ point)[:3].sum().backward()
    assert r.grad is not None and t.grad is not None
    assert float(r.grad.abs().sum()) > 0
    np.testing.assert_allclose(t.grad.numpy(), np.ones(3))


def test_predict_pose_constant_twist_is_exact():
    rng = np.random.default_rng(1)
    twist = np.zeros((4, 4))
    w, v = rng.normal(scale=0.1, size=3), rng.normal(scale=0.05, size=3)
    twist[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
    twist[:3, 3] = v
    step = expm(twist)
    start = _random_pose(rng)
    poses = np.stack([start @ np.linalg.matrix_power(step, i) for i in range(4)])  # constant body twist
    np.testing.assert_allclose(predict_pose(poses[:3], True), poses[3], atol=1e-12)
    np.testing.assert_allclose(predict_pose(poses[:2], True), poses[2], atol=1e-12)
    np.testing.assert_array_equal(predict_pose(poses[:3], False), poses[2])
    np.testing.assert_array_equal(predict_pose(poses[:1], True), poses[0])
    with pytest.raises(ValueError, match="previous"):
        predict_pose(np.zeros((0, 4, 4)), True)


def test_ate_rmse_offsets_and_alignment():
    rng = np.random.default_rng(2)
    gt = np.stack([_random_pose(rng) for _ in range(10)])
    assert ate_rmse(gt, gt) == 0.0

    shifted = gt.copy()
    shifted[:, :3, 3] += 0.1 * np.array([0.6, 0.0, 0.8])  # a constant 0.1 m offset
    assert ate_rmse(shifted, gt) == pytest.approx(0.1, abs=1e-12)
    assert ate_rmse(shifted, gt, align=True) == pytest.approx(0.0, abs=1e-12)

    # Per-frame errors 0.3 and 0.4 m along x on two frames: RMSE sqrt((0.09 + 0.16) / 2).
    two = gt[:2].copy()
    two[0, 0, 3] += 0.3
    two[1, 0, 3] += 0.4
    assert ate_rmse(two, gt[:2]) == pytest.approx(np.sqrt(0.125))

    motion = _random_pose(rng)
    moved = motion @ gt  # the whole trajectory rotated and translated
    assert ate_rmse(moved, gt) > 0.1
    assert ate_rmse(moved, gt, align=True) == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match="ground_truth"):
        ate_rmse(gt, gt[:5])


@pytest.mark.parametrize(
    ("field", "value"),
    [("iterations", 0), ("rays", 2.5), ("n_samples", True), ("lr_rot", 0.0), ("lr_trans", float("nan")), ("const_speed", "yes")],
)
def test_settings_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=rf"TrackingSettings\.{field} must be .*got {value!r}"):
        planarnerf_settings.tracking(**{field: value})


def _perturbed(pose, rng, metres, degrees):
    """``pose`` rotated by ``degrees`` about a random axis and moved ``metres`` in a random direction."""
    axis, direction = rng.normal(size=3), rng.normal(size=3)
    out = pose.copy()
    out[:3, :3] = Rotation.from_rotvec(np.deg2rad(degrees) * axis / np.linalg.norm(axis)).as_matrix() @ pose[:3, :3]
    out[:3, 3] += metres * direction / np.linalg.norm(direction)
    return out


# Facing a corner, three walls in view; a wide (90°) view keeps rotation and translation apart.
GT_POSE = _look_at(np.array([1.6, 1.1, 1.4]), np.array([4.0, 3.0, 0.6]))
WIDE = {"width": 32, "height": 24, "focal": 16.0}


def test_track_frame_recovers_a_perturbed_pose_in_the_box_room():
    cam, rgb, depth = _render_box(GT_POSE, **WIDE)
    init = _perturbed(GT_POSE, np.random.default_rng(3), 0.03, 2.0)
    t0, r0 = _errors(init, GT_POSE)
    assert t0 == pytest.approx(0.03) and r0 == pytest.approx(2.0)

    field = BoxRoom()
    settings = planarnerf_settings.tracking(iterations=60, rays=512, lr_rot=3e-3, lr_trans=3e-3)
    pose, losses = track_frame(
        field, cam, rgb, depth, init, settings, near=0.05, far=6.0, generator=torch.Generator().manual_seed(0)
    )
    t1, r1 = _errors(pose, GT_POSE)
    assert pose.dtype == np.float64 and pose.shape == (4, 4)
    assert len(losses) == 60 and min(losses) < 0.3 * losses[0]
    assert t1 < 0.2 * t0 and r1 < 0.2 * r0, (t1, r1)

    # The map was frozen: its parameter unchanged, without gradient, still trainable.
    assert field.gain.item() == 1.0 and field.gain.grad is None and field.gain.requires_grad


def test_tracking_a_sequence_with_coslam_defaults_beats_the_motion_model_alone():
    """Frames 0 and 1 known; then predict (constant speed) + track with the default settings."""
    rng = np.random.default_rng(0)
    i = np.arange(10)
    centres = np.column_stack([1.4 + 0.03 * i + 0.001 * i**2, 1.0 + 0.01 * i, 1.4 + 0.002 * i])
    centres += rng.normal(scale=0.001, size=centres.shape)  # hand-held jitter
    targets = np.column_stack([np.full(10, 4.0), 3.0 - 0.08 * i, np.full(10, 0.6)])  # panning while walking
    gt = np.stack([_look_at(c, t) for c, t in zip(centres, targets)])
    gt[:, :3, :3] = Rotation.from_rotvec(rng.normal(scale=np.deg2rad(0.1), size=(10, 3))).as_matrix() @ gt[:, :3, :3]

    field, gen = BoxRoom(), torch.Generator().manual_seed(0)
    tracked, predicted = [gt[0], gt[1]], [gt[0], gt[1]]
    for k in range(2, 10):
        cam, rgb, depth = _render_box(gt[k], **WIDE)
        pose, _ = track_frame(field, cam, rgb, depth, predict_pose(np.stack(tracked)), planarnerf_settings.tracking(), near=0.05, far=6.0, generator=gen)
        tracked.append(pose)
        predicted.append(predict_pose(np.stack(predicted)))
    ate_tracked, ate_model = ate_rmse(np.stack(tracked), gt), ate_rmse(np.stack(predicted), gt)
    assert ate_tracked < 0.005 and ate_tracked < 0.2 * ate_model, (ate_tracked, ate_model)


def test_track_frame_freezes_a_planarnerf_field_and_keeps_the_first_pose_with_one_iteration():
    field = PlanarNeRFField(np.stack([LO, HI]), 4, planarnerf_settings.field(levels=4, log2_table=10, base_resolution=4, voxel_sdf=0.5))
    field.color_net[0].weight.requires_grad_(False)  # a caller's own freezing must survive
    before = {k: v.clone() for k, v in field.state_dict().items()}
    flags = [p.requires_grad for p in field.parameters()]
    gt = GT_POSE
    cam, rgb, depth = _render_box(gt, 16, 12, 8.0)
    depth[::3] = 0.0  # pixels without depth are never drawn

    fast = planarnerf_settings.tracking(iterations=3, rays=64, n_samples=8)
    pose, losses = track_frame(field, cam, rgb, depth, gt, fast, near=0.05, far=6.0)
    assert len(losses) == 3 and np.isfinite(losses).all()
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0) and (pose[3] == [0, 0, 0, 1]).all()
    assert _errors(pose, gt)[0] <= 2 * 3 * 1e-3 * np.sqrt(3)  # at most 2 Adam steps of ~lr per coordinate
    for k, v in field.state_dict().items():
        torch.testing.assert_close(v, before[k], rtol=0, atol=0)
    assert all(p.grad is None for p in field.parameters())
    assert [p.requires_grad for p in field.parameters()] == flags

    one, _ = track_frame(field, cam, rgb, depth, gt, dataclasses.replace(fast, iterations=1), near=0.05, far=6.0)
    np.testing.assert_allclose(one, gt, atol=1e-12)
    with pytest.raises(ValueError, match="no valid"):
        track_frame(field, cam, rgb, np.zeros_like(depth), gt, fast, near=0.05, far=6.0)
