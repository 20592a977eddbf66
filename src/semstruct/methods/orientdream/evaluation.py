"""Chapter 4 view measurements: camera rings, orientation accuracy of generated views, a Zero123grad stand-in.

* :func:`ring_poses` — ``V`` cameras evenly spaced in azimuth at one elevation (Fig. 4.6's
  four views 90° apart, Fig. 4.7's 0°/45°/90°/… renders).
* :func:`orientation_scores` — how well views generated for a requested azimuth show it,
  read by the in-domain view classifier (§4.4.2): the share whose predicted azimuth falls
  in the requested 45° bin and the mean circular azimuth error.
* :func:`view_gradient_norm` — §4.4.4's Zero123grad needs a pretrained novel-view model
  (Zero123), which is not available here; the stand-in scores each rendered view by the
  norm of the score-distillation gradient ``w(t)(ε̂ − ε)`` that a view-conditioned model
  (OrientDream's) gives it at its own camera: a view the prior finds consistent with
  "prompt seen from this camera" gets a small gradient, as a view Zero123 finds consistent
  with its neighbour does. It is averaged over views, draws of ``t`` and ``ε``.
"""

from __future__ import annotations

import numpy as np
import torch

from semstruct.methods.orientdream.diffusion import sds_grad
from semstruct.nn.view_classifier import azimuth_bins
from semstruct.render.object_views import DEFAULT_DISTANCE, orbit_pose

__all__ = ["ring_poses", "circular_error_deg", "orientation_scores", "view_gradient_norm"]


def ring_poses(n_views: int, elevation_deg: float, *, distance: float = DEFAULT_DISTANCE, start_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Camera-to-world poses ``(V, 4, 4)`` and azimuths ``(V,)`` (degrees, ``start + 360 k / V``) of a ring."""
    if isinstance(n_views, bool) or int(n_views) != n_views or n_views < 1:
        raise ValueError(f"n_views must be a positive integer, got {n_views!r}")
    azimuths = np.mod(start_deg + 360.0 * np.arange(n_views) / n_views, 360.0)
    return np.stack([orbit_pose(a, elevation_deg, distance) for a in azimuths]), azimuths


def circular_error_deg(a_deg, b_deg) -> np.ndarray:
    """``|a − b|`` on the circle, in ``[0, 180]`` degrees, elementwise."""
    d = np.mod(np.asarray(a_deg, dtype=np.float64) - np.asarray(b_deg, dtype=np.float64), 360.0)
    return np.minimum(d, 360.0 - d)


def orientation_scores(pred_azimuth_deg, target_azimuth_deg, n_bins: int = 8) -> dict[str, float]:
    """``accuracy`` (predicted and requested azimuth in the same of ``n_bins`` bins, bin 0 centred on the front) and ``azimuth_error_deg``."""
    pred, target = np.asarray(pred_azimuth_deg, dtype=np.float64), np.asarray(target_azimuth_deg, dtype=np.float64)
    if pred.shape != target.shape or pred.size == 0:
        raise ValueError(f"pred_azimuth_deg and target_azimuth_deg must have one equal, non-empty shape, got {pred.shape} and {target.shape}")
    return {
        "accuracy": float(np.mean(azimuth_bins(pred, n_bins) == azimuth_bins(target, n_bins))),
        "azimuth_error_deg": float(np.mean(circular_error_deg(pred, target))),
    }


@torch.no_grad()
def view_gradient_norm(
    guidance, images: torch.Tensor, poses, azimuths, elevations, *, t_range: tuple[float, float] = (0.02, 0.98), draws: int = 4,
    generator: torch.Generator | None = None,
) -> float:
    """Mean per-view norm of ``w(t)(ε̂ − ε)`` under ``guidance`` (a :class:`~semstruct.methods.orientdream.text_to_3d.Guidance`).

    ``images`` ``(V, 3, H, W)`` in ``[0, 1]`` are the renders at camera-to-world ``poses``
    ``(V, 4, 4)`` with ``azimuths``/``elevations`` ``(V,)`` degrees; each view is noised
    ``draws`` times with ``t ~ U[t_range · T]``. The norm is the RMS over pixels and
    channels, so it does not grow with the image size.
    """
    x = 2.0 * images.float() - 1.0
    poses_t = torch.as_tensor(np.asarray(poses), dtype=torch.float32)
    az = torch.as_tensor(np.asarray(azimuths), dtype=torch.float32)
    el = torch.as_tensor(np.asarray(elevations), dtype=torch.float32)
    schedule = guidance.schedule
    lo, hi = int(t_range[0] * schedule.timesteps), int(t_range[1] * schedule.timesteps)
    norms = []
    for _ in range(int(draws)):
        t = torch.randint(lo, hi + 1, (len(x),), generator=generator)
        noise = torch.randn(x.shape, generator=generator)
        eps = guidance.eps(schedule.q_sample(x, t, noise), t, poses_t, az, el)
        grad, _ = sds_grad(x, eps, noise, t, schedule)
        norms.append(grad.pow(2).mean(dim=(1, 2, 3)).sqrt())
    return float(torch.stack(norms).mean())
