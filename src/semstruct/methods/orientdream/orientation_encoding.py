"""Camera orientation encodings of OrientDream (§4.3.1, Eqs. (4.3)–(4.4)) and their alternatives.

OrientDream conditions the diffusion UNet on the camera by adding an encoded orientation
``p`` to the text context ``c``: ``c′ = c + p`` (§4.3.1, the text under Eq. (4.2)). The
orientation is the camera's rotation as a unit quaternion ``q`` ("due to the numerical
discontinuity of the rotation matrix"), sine-encoded as ``SE_i(q) = sin(q · i)``,
``i = 1 … 7`` (Eq. (4.3)), and projected to the context width. §4.3.1 compares it with a
relative position encoding, rotary embeddings and the plain rotation matrix;
:class:`OrientationEmbedding` implements all four. :class:`CameraEmbedding` is the
MVDream alternative: the flattened 4×4 camera matrix through an MLP, added to the UNet's
timestep embedding.

Conventions
-----------
Poses are 4×4 camera-to-world matrices in the **OpenCV** camera frame (x right, y down,
z forward), as :func:`semstruct.render.object_views.orbit_pose` writes them. Quaternions
are Hamilton ``(w, x, y, z)``, ``q`` rotating camera-frame vectors into the world frame.

Sign convention: ``q`` and ``−q`` are the same rotation, and no choice of sign can be
continuous over a full azimuth circle (a 360° turn lifts to ``q → −q``), so the
convention decides where the one jump sits. :func:`camera_quaternion` picks the sign for
which ``r = q ⊗ q̄_front``, the rotation from the front camera
:data:`FRONT_QUATERNION` (``orbit_pose(0, 0)``) to this one, has the first of its
components ``(w, z, x, y)`` that is not zero (up to rounding) positive. For an orbit
camera at azimuth ``a`` and elevation ``e``, ``r = (cos a/2 · cos e/2, cos a/2 · sin e/2,
sin a/2 · sin e/2, sin a/2 · cos e/2)``, so ``w_r = cos a/2 · cos e/2 > 0`` for every
``|a| < 180°``: the quaternion is continuous all round the object except across the back
meridian ``a = ±180°``, which is taken as ``+180°`` (``z_r > 0``). (A ``w ≥ 0`` rule would
be the worst choice here: the front camera is a half turn, ``w = 0``, so it would jump at
the front view.) Since ``sin`` is odd, the sine encoding jumps to its negative at the same
place.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

__all__ = [
    "FRONT_QUATERNION",
    "KINDS",
    "CameraEmbedding",
    "OrientationEmbedding",
    "azimuth_elevation",
    "camera_quaternion",
    "quaternion_from_azimuth_elevation",
    "quaternion_multiply",
    "quaternion_to_matrix",
    "sine_encoding",
    "slerp",
    "view_suffix",
]

FRONT_QUATERNION = (0.0, 0.0, math.sqrt(0.5), -math.sqrt(0.5))
"""Quaternion ``(w, x, y, z)`` of the front camera ``orbit_pose(0, 0)``.

Its rotation (columns right ``−x``, down ``−z``, forward ``−y``) is a half turn about
``(0, 1, −1)/√2``; of the two signs, the one with ``y > 0``.
"""

KINDS = ("quaternion_sine", "rotation_matrix", "relative_position", "rotary")
"""Orientation encodings compared in §4.3.1 (:class:`OrientationEmbedding`)."""

# Order in which the components of r = q ⊗ q̄_front decide the sign (see the module docstring).
_SIGN_ORDER = (0, 3, 1, 2)


def _as_tensor(x) -> torch.Tensor:
    """Tensors pass through; anything else becomes a tensor (numpy floats stay float64)."""
    if isinstance(x, torch.Tensor):
        return x if x.is_floating_point() else x.to(torch.get_default_dtype())
    arr = np.asarray(x)
    return torch.as_tensor(arr if np.issubdtype(arr.dtype, np.floating) else arr.astype(np.float64))


def _check_last(x: torch.Tensor, name: str, shape: tuple[int, ...]) -> None:
    if tuple(x.shape[-len(shape):]) != shape or x.ndim < len(shape):
        raise ValueError(f"{name} must have shape (..., {', '.join(map(str, shape))}), got {tuple(x.shape)}")


def quaternion_multiply(a, b) -> torch.Tensor:
    """Hamilton product ``a ⊗ b`` of quaternions ``(..., 4)`` ``(w, x, y, z)`` (broadcasting)."""
    a, b = _as_tensor(a), _as_tensor(b)
    _check_last(a, "a", (4,))
    _check_last(b, "b", (4,))
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    av, bv = torch.broadcast_tensors(av, bv)
    w = aw * bw - (av * bv).sum(-1, keepdim=True)
    v = aw * bv + bw * av + torch.linalg.cross(av, bv, dim=-1)
    return torch.cat([w, v], dim=-1)


def quaternion_to_matrix(q) -> torch.Tensor:
    """Rotation matrices ``(..., 3, 3)`` of quaternions ``(..., 4)`` ``(w, x, y, z)`` (normalised first)."""
    q = _as_tensor(q)
    _check_last(q, "q", (4,))
    w, x, y, z = (q / q.norm(dim=-1, keepdim=True)).unbind(-1)
    rows = [
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ]
    return torch.stack(rows, dim=-1).reshape(*q.shape[:-1], 3, 3)


def _canonical_sign(q: torch.Tensor) -> torch.Tensor:
    """``q`` or ``−q``, whichever satisfies the sign convention of the module docstring."""
    w, x, y, z = FRONT_QUATERNION
    r = quaternion_multiply(q, torch.tensor([w, -x, -y, -z], dtype=q.dtype, device=q.device))
    tol = 100 * torch.finfo(q.dtype).eps
    sign = torch.zeros(q.shape[:-1], dtype=q.dtype, device=q.device)
    for k in _SIGN_ORDER:
        undecided = (sign == 0) & (r[..., k].abs() > tol)
        sign = torch.where(undecided, torch.sign(r[..., k]), sign)
    return q * torch.where(sign == 0, torch.ones_like(sign), sign)[..., None]


def camera_quaternion(pose) -> torch.Tensor:
    """Unit quaternion ``(..., 4)`` ``(w, x, y, z)`` of the rotation of camera-to-world poses ``(..., 4, 4)``.

    The rotation block ``R = pose[:3, :3]`` (OpenCV camera frame, as
    :func:`~semstruct.render.object_views.orbit_pose`) is converted with Shepperd's
    method (the largest of ``1 + tr R`` and ``1 + 2 R_ii − tr R`` as pivot) and the sign
    fixed by the convention of the module docstring: continuous in azimuth except at the
    back, ``a = ±180°``. The first step of §4.3.1's encoding, ahead of Eq. (4.3).
    ``(..., 3, 3)`` rotation matrices are accepted too.
    """
    pose = _as_tensor(pose)
    if pose.ndim < 2 or tuple(pose.shape[-2:]) not in ((4, 4), (3, 3)):
        raise ValueError(f"pose must have shape (..., 4, 4) or (..., 3, 3), got {tuple(pose.shape)}")
    m = pose[..., :3, :3]
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    pivots = torch.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    # Row k is 4·q_k·q: exact for every k, best conditioned for the largest pivot 4·q_k².
    candidates = torch.stack(
        [
            torch.stack([pivots[..., 0], m21 - m12, m02 - m20, m10 - m01], -1),
            torch.stack([m21 - m12, pivots[..., 1], m01 + m10, m02 + m20], -1),
            torch.stack([m02 - m20, m01 + m10, pivots[..., 2], m12 + m21], -1),
            torch.stack([m10 - m01, m02 + m20, m12 + m21, pivots[..., 3]], -1),
        ],
        -2,
    )  # (..., 4, 4)
    best = pivots.argmax(-1)
    q = torch.gather(candidates, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    return _canonical_sign(q / q.norm(dim=-1, keepdim=True))


def quaternion_from_azimuth_elevation(azimuth_deg, elevation_deg) -> torch.Tensor:
    """Quaternion ``(..., 4)`` of the orbit camera ``orbit_pose(azimuth, elevation)``, in closed form.

    ``q = q_z(a) ⊗ q_x(e) ⊗ q_front``: the front camera (:data:`FRONT_QUATERNION`) raised
    by ``e`` about the world x axis and turned by ``a`` about the world z axis, with ``a``
    wrapped into ``(−180°, 180°]``, which puts it in the sign convention of
    :func:`camera_quaternion` (``w_r = cos a/2 · cos e/2 ≥ 0``). Inputs in degrees,
    broadcast against each other; elevation strictly between −90° and 90°.
    """
    a, e = torch.broadcast_tensors(_as_tensor(azimuth_deg), _as_tensor(elevation_deg))
    if not bool(((e > -90) & (e < 90)).all()):
        raise ValueError(f"elevation_deg must lie strictly between -90 and 90 degrees, got {e.tolist()}")
    a = 180.0 - torch.remainder(180.0 - a, 360.0)
    ha, he = torch.deg2rad(a) / 2, torch.deg2rad(e) / 2
    r = torch.stack([ha.cos() * he.cos(), ha.cos() * he.sin(), ha.sin() * he.sin(), ha.sin() * he.cos()], -1)
    return quaternion_multiply(r, torch.tensor(FRONT_QUATERNION, dtype=r.dtype, device=r.device))


def azimuth_elevation(pose) -> tuple[torch.Tensor, torch.Tensor]:
    """Azimuth in ``(−180°, 180°]`` and elevation (degrees) of the camera centres of poses ``(..., 4, 4)``.

    The inverse of the orbit convention of :func:`~semstruct.render.object_views.orbit_pose`:
    centre ``∝ (−sin a · cos e, cos a · cos e, sin e)``. Only the centre is used, so for a
    camera not looking at the origin these are the angles of its position, not its gaze.
    """
    pose = _as_tensor(pose)
    _check_last(pose, "pose", (4, 4))
    x, y, z = pose[..., 0, 3], pose[..., 1, 3], pose[..., 2, 3]
    azimuth = torch.rad2deg(torch.atan2(-x, y))
    azimuth = torch.where(azimuth <= -180.0, azimuth + 360.0, azimuth)
    return azimuth, torch.rad2deg(torch.atan2(z, torch.hypot(x, y)))


def slerp(q0, q1, t, *, shortest: bool = True) -> torch.Tensor:
    """Spherical linear interpolation of unit quaternions, Eq. (4.4).

    ``SLerp(q0, q1, t) = sin((1 − t) ω) / sin ω · q0 + sin(t ω) / sin ω · q1`` with
    ``ω = arccos(q0 · q1)``. It moves along the great circle at the constant angular speed
    ``ω`` per unit ``t`` and stays unit. With ``shortest`` (the rotation interpolation
    everyone means), ``q1`` is negated first when ``q0 · q1 < 0`` so that the path is the
    shorter of the two between the rotations; ``shortest=False`` is Eq. (4.4) as printed.
    Nearly equal quaternions (``sin ω < 1e-6``) fall back to normalised linear interpolation.

    Parameters
    ----------
    q0, q1 : (..., 4)
    t : float or (...,) tensor
        Interpolation parameter, 0 gives ``q0`` and 1 gives ``q1``; broadcast against the
        leading dimensions.

    Returns
    -------
    (..., 4) tensor
    """
    q0, q1 = _as_tensor(q0), _as_tensor(q1)
    _check_last(q0, "q0", (4,))
    _check_last(q1, "q1", (4,))
    t = _as_tensor(t).to(q0.dtype)[..., None]
    dot = (q0 * q1).sum(-1, keepdim=True)
    if shortest:
        q1 = torch.where(dot < 0, -q1, q1)
        dot = dot.abs()
    omega = torch.arccos(dot.clamp(-1.0, 1.0))
    sin_omega = torch.sin(omega)
    near = sin_omega < 1e-6
    safe = torch.where(near, torch.ones_like(sin_omega), sin_omega)
    w0 = torch.where(near, 1 - t, torch.sin((1 - t) * omega) / safe)
    w1 = torch.where(near, t, torch.sin(t * omega) / safe)
    q = w0 * q0 + w1 * q1
    return torch.where(near, q / q.norm(dim=-1, keepdim=True), q)


def sine_encoding(q, n_frequencies: int = 7) -> torch.Tensor:
    """Sine encoding ``SE_i(q) = sin(q · i)``, ``i = 1 … n_frequencies``, of quaternions ``(..., 4)``, Eq. (4.3).

    Returns ``(..., 4 · n_frequencies)``, frequency-major: feature ``4 (i − 1) + k`` is
    ``sin(i · q_k)``. §4.3.1 uses 7 frequencies.
    """
    q = _as_tensor(q)
    _check_last(q, "q", (4,))
    if isinstance(n_frequencies, bool) or int(n_frequencies) != n_frequencies or n_frequencies < 1:
        raise ValueError(f"n_frequencies must be a positive integer, got {n_frequencies!r}")
    i = torch.arange(1, int(n_frequencies) + 1, dtype=q.dtype, device=q.device)
    return torch.sin(i[:, None] * q[..., None, :]).reshape(*q.shape[:-1], 4 * int(n_frequencies))


def view_suffix(azimuth_deg: float, elevation_deg: float) -> str:
    """The text suffix of view-dependent prompting (threestudio / Stable-DreamFusion, §4.4.2).

    Azimuth wrapped to ``[−180°, 180°)``; ``", overhead view"`` if elevation ``> 60°``, else
    ``", front view"`` if ``|azimuth| < 45°``, ``", back view"`` if ``|azimuth| > 135°`` and
    ``", side view"`` otherwise (thresholds strict, as threestudio's ``PromptProcessor``).
    Azimuth 0 is the front (:mod:`semstruct.data.synth.objects`).
    """
    azimuth, elevation = float(azimuth_deg), float(elevation_deg)
    if not (math.isfinite(azimuth) and math.isfinite(elevation)):
        raise ValueError(f"azimuth_deg and elevation_deg must be finite, got {azimuth_deg!r}, {elevation_deg!r}")
    if elevation > 60.0:
        return ", overhead view"
    shifted = (azimuth + 180.0) % 360.0 - 180.0
    if -45.0 < shifted < 45.0:
        return ", front view"
    if shifted > 135.0 or shifted < -135.0:
        return ", back view"
    return ", side view"


def _mlp(in_dim: int, hidden_dim: int, out_dim: int, zero_init: bool) -> nn.Sequential:
    mlp = nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.SiLU(), nn.Linear(hidden_dim, out_dim))
    if zero_init:
        nn.init.zeros_(mlp[-1].weight)
        nn.init.zeros_(mlp[-1].bias)
    return mlp


def _check_positive_int(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class OrientationEmbedding(nn.Module):
    """Camera orientation conditioning of the text context, ``c′ = c + p`` (§4.3.1).

    Parameters
    ----------
    kind : {"quaternion_sine", "rotation_matrix", "relative_position", "rotary"}
        ``"quaternion_sine"`` (OrientDream): ``p = MLP(SE(q))``, the sine encoding
        (Eq. (4.3)) of :func:`camera_quaternion`, ``4 · n_frequencies`` features.
        ``"rotation_matrix"``: ``p = MLP(vec R)``, the 9 entries of the camera-to-world
        rotation. ``"relative_position"``: ``p = MLP(γ(a, e))``, the Transformer's
        sinusoidal position encoding applied to the camera's angular position,
        ``γ = (sin k a, cos k a, sin k e, cos k e)``, ``k = 1 … n_frequencies`` (integer
        frequencies keep it 2π-periodic in azimuth, so it is continuous at the back too).
        ``"rotary"`` (RoPE, Su et al.): no ``p``; the context channels are taken in pairs
        ``(2j, 2j + 1)`` and each pair of every token is rotated by an angle ``k · a``
        (the first half of the pairs, the larger one for an odd count) or ``k · e`` (the
        second half), ``k = 1 + (i mod n_frequencies)`` for the ``i``-th pair of its
        half. Rotating the context (and so the keys and values of cross-attention) by
        the camera's angles, where RoPE rotates keys by token position, makes the
        query–key products depend on the view; the rotation preserves every token's
        norm and has no parameters.
    context_dim : int
        ``D``, width of the text context (even for ``"rotary"``).
    n_frequencies : int
        Frequencies of the sine (7, Eq. (4.3)), Fourier and rotary encodings.
    hidden_dim : int
        Width of the projection MLP (Linear, SiLU, Linear).
    zero_init : bool
        Start the MLP's last layer at zero, so that ``c′ = c`` at first and fine-tuning
        starts from the base model's behaviour (as ControlNet-style adapters do).

    ``a`` and ``e`` are the azimuth and elevation of :func:`azimuth_elevation`, radians.
    """

    def __init__(
        self,
        kind: str = "quaternion_sine",
        context_dim: int = 64,
        *,
        n_frequencies: int = 7,
        hidden_dim: int = 128,
        zero_init: bool = True,
    ) -> None:
        super().__init__()
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        self.kind = kind
        self.context_dim = _check_positive_int(context_dim, "context_dim")
        self.n_frequencies = _check_positive_int(n_frequencies, "n_frequencies")
        hidden_dim = _check_positive_int(hidden_dim, "hidden_dim")
        if kind == "rotary":
            if self.context_dim % 2:
                raise ValueError(f"context_dim must be even for kind 'rotary', got {context_dim}")
            n_pairs = self.context_dim // 2
            n_azimuth = n_pairs - n_pairs // 2
            j = torch.arange(n_pairs)
            local = torch.where(j < n_azimuth, j, j - n_azimuth)  # index of the pair within its half
            self.register_buffer("pair_frequencies", (local % self.n_frequencies + 1).float())
            self.register_buffer("pair_uses_elevation", j >= n_azimuth)
            self.mlp = None
        else:
            in_dim = 9 if kind == "rotation_matrix" else 4 * self.n_frequencies
            self.mlp = _mlp(in_dim, hidden_dim, self.context_dim, zero_init)

    def features(self, poses: torch.Tensor) -> torch.Tensor:
        """Encoded orientation ``(B, F)`` of poses ``(B, 4, 4)``, before the MLP (not for ``"rotary"``)."""
        poses = _as_tensor(poses)
        if self.kind == "quaternion_sine":
            return sine_encoding(camera_quaternion(poses), self.n_frequencies)
        if self.kind == "rotation_matrix":
            return poses[..., :3, :3].reshape(*poses.shape[:-2], 9)
        if self.kind == "relative_position":
            a, e = (torch.deg2rad(v) for v in azimuth_elevation(poses))
            k = torch.arange(1, self.n_frequencies + 1, dtype=poses.dtype, device=poses.device)
            ka, ke = k * a[..., None], k * e[..., None]
            return torch.cat([ka.sin(), ka.cos(), ke.sin(), ke.cos()], -1)
        raise ValueError("kind 'rotary' has no feature vector; use condition()")

    def condition(self, context: torch.Tensor, poses) -> torch.Tensor:
        """Orientation-conditioned context ``c′`` ``(B, L, D)`` from ``context`` ``(B, L, D)`` and ``poses`` ``(B, 4, 4)``."""
        if context.ndim != 3 or context.shape[-1] != self.context_dim:
            raise ValueError(f"context must have shape (B, L, {self.context_dim}), got {tuple(context.shape)}")
        poses = _as_tensor(poses)
        if tuple(poses.shape) != (context.shape[0], 4, 4):
            raise ValueError(f"poses must have shape ({context.shape[0]}, 4, 4) to match context, got {tuple(poses.shape)}")
        poses = poses.to(device=context.device, dtype=torch.float64)
        if self.mlp is not None:
            p = self.mlp(self.features(poses).to(context.dtype))  # (B, D)
            return context + p[:, None, :]
        a, e = (torch.deg2rad(v).to(context.dtype) for v in azimuth_elevation(poses))
        angle = self.pair_frequencies * torch.where(self.pair_uses_elevation, e[:, None], a[:, None])  # (B, D / 2)
        cos, sin = angle.cos()[:, None, :], angle.sin()[:, None, :]
        x0, x1 = context[..., 0::2], context[..., 1::2]
        return torch.stack([x0 * cos - x1 * sin, x0 * sin + x1 * cos], dim=-1).flatten(-2)

    def forward(self, context: torch.Tensor, poses) -> torch.Tensor:
        return self.condition(context, poses)


class CameraEmbedding(nn.Module):
    """MVDream's camera embedding: flattened camera matrix → MLP → vector added to the timestep embedding.

    Parameters
    ----------
    out_dim : int
        Width of the UNet's timestep embedding.
    in_dim : int
        Camera vector length (16: a flattened 4×4 pose; ``(..., 4, 4)`` inputs are flattened).
    zero_init : bool
        Start the last layer at zero, so that a UNet fine-tuned with a camera input starts
        from its camera-free behaviour.

    Shapes: ``(B, in_dim)`` or ``(B, 4, 4)`` → ``(B, out_dim)``.
    """

    def __init__(self, out_dim: int, in_dim: int = 16, *, zero_init: bool = True) -> None:
        super().__init__()
        self.in_dim = _check_positive_int(in_dim, "in_dim")
        self.out_dim = _check_positive_int(out_dim, "out_dim")
        self.mlp = _mlp(self.in_dim, self.out_dim, self.out_dim, zero_init)

    def forward(self, camera: torch.Tensor) -> torch.Tensor:
        if camera.ndim == 3 and tuple(camera.shape[-2:]) == (4, 4):
            camera = camera.reshape(camera.shape[0], 16)
        if camera.ndim != 2 or camera.shape[-1] != self.in_dim:
            raise ValueError(f"camera must have shape (B, {self.in_dim}) or (B, 4, 4), got {tuple(camera.shape)}")
        return self.mlp(camera.to(self.mlp[0].weight.dtype))
