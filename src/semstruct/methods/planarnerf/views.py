"""Whole images rendered from a PlanarNeRF field: colour, depth and 2D plane segmentation (Figs. 3.1, 3.7).

Every pixel's ray is rendered with Eqs. (3.2)–(3.4) (:func:`~semstruct.methods.planarnerf.field.render_rays`)
on evenly spaced samples in ``[near, far]`` (no depth guidance: at test time there is no
measured depth). The segmentation is the argmax of the rendered plane probabilities.
"""

from __future__ import annotations

import numpy as np
import torch

from semstruct.methods.planarnerf.field import PlanarNeRFField, depth_guided_samples, render_rays
from semstruct.methods.planarnerf.online import camera_directions
from semstruct.nn.devices import module_device

__all__ = ["render_field_view"]


@torch.no_grad()
def render_field_view(
    field: PlanarNeRFField, K: np.ndarray, pose: np.ndarray, width: int, height: int, *, near: float, far: float,
    n_samples: int = 96, chunk: int = 2048,
) -> dict[str, np.ndarray]:
    """``{"rgb" (H, W, 3) in [0, 1], "depth" (H, W) m, "plane" (H, W) class (−1 where the ray hits nothing)}``.

    ``pose`` is camera-to-world (OpenCV). A ray hits nothing when its weights sum below 0.5.
    The rays are rendered on the device of the field's parameters.
    """
    pose = np.asarray(pose, dtype=np.float64)
    device = module_device(field)
    dirs = torch.as_tensor(camera_directions(np.asarray(K, dtype=np.float64), width, height) @ pose[:3, :3].T, dtype=torch.float32)
    origin = torch.as_tensor(pose[:3, 3], dtype=torch.float32, device=device)
    rgb, depth, plane = [], [], []
    for s in range(0, len(dirs), chunk):
        d = dirs[s : s + chunk].to(device)
        z = depth_guided_samples(len(d), near, far, n_samples, perturb=False).to(device)
        out = render_rays(field, origin.expand(len(d), 3), d, z)
        rgb.append(out["rgb"].cpu())
        depth.append(out["depth"].cpu())
        plane.append(torch.where(out["acc"] > 0.5, out["plane_probs"].argmax(-1), -1).cpu())
    return {
        "rgb": torch.cat(rgb).reshape(height, width, 3).clamp(0, 1).numpy(),
        "depth": torch.cat(depth).reshape(height, width).numpy(),
        "plane": torch.cat(plane).reshape(height, width).numpy(),
    }
