"""Geometric priors of §7.1.1.1: per-pixel depth, normals and semantics for OminiPlane.

OminiPlane takes depth (and poses) from a large pretrained geometric model such as
DUSt3R or Metric3D. Their weights cannot be downloaded here, so the default prior is the
rendered depth passed through :class:`DepthErrorModel`, an explicit stand-in for a
monocular depth network's typical errors (a global scale and shift, a smooth
low-frequency warp, depth bleeding across object edges, pixel noise). Normals are then
estimated from that depth, as a user would from a network's output. :class:`DUSt3RPrior`
holds the real loading and inference code for a local DUSt3R checkout and checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter, grey_dilation, sobel

from semstruct.geometry.camera import backproject, normals_from_depth
from semstruct.types.point_cloud import PointCloud


@dataclass(frozen=True)
class DepthErrorModel:
    """A monocular depth network's errors, applied to a true depth map.

    Attributes
    ----------
    scale : float
        std of the global multiplicative error (a network's metric scale is uncertain).
    shift : float
        std of the global additive error, metres.
    warp : float
        amplitude of a smooth relative warp (low-frequency bias), as a fraction of depth.
    warp_scale : float
        spatial scale of the warp as a fraction of the image width.
    edge_bleed : int
        pixels over which depth bleeds across depth discontinuities.
    noise : float
        std of the per-pixel relative noise.
    strength : float
        one knob that multiplies every error (0 = perfect depth), for the ablation.
    """

    scale: float = 0.05
    shift: float = 0.02
    warp: float = 0.03
    warp_scale: float = 0.3
    edge_bleed: int = 2
    noise: float = 0.005
    strength: float = 1.0

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(H, W) float depth in metres (0 = invalid) → the prior's depth, same shape and validity."""
        depth = np.asarray(depth, dtype=np.float64)
        valid = depth > 0
        if self.strength == 0 or not valid.any():
            return depth.copy()
        s = self.strength
        h, w = depth.shape
        warp = gaussian_filter(rng.normal(size=(h, w)), sigma=max(self.warp_scale * w, 1.0), mode="reflect")
        warp *= s * self.warp / max(np.abs(warp).max(), 1e-12)
        out = depth * (1.0 + s * self.scale * rng.normal()) + s * self.shift * rng.normal()
        out = out * (1.0 + warp) * (1.0 + s * self.noise * rng.normal(size=(h, w)))
        bleed = int(round(s * self.edge_bleed))
        if bleed > 0:
            # near surfaces bleed over far ones at depth edges, as networks smooth across them
            near = -grey_dilation(np.where(valid, -out, -np.inf), size=2 * bleed + 1)
            edge = np.abs(sobel(np.where(valid, depth, 0.0), 0)) + np.abs(sobel(np.where(valid, depth, 0.0), 1))
            at_edge = grey_dilation(edge > 0.5, size=2 * bleed + 1) & valid & np.isfinite(near)
            out = np.where(at_edge, 0.5 * (out + near), out)
        return np.where(valid, np.maximum(out, 1e-3), 0.0)


@dataclass(frozen=True)
class SimulatedPrior:
    """The default prior: true depth through a :class:`DepthErrorModel`, normals estimated from it.

    Semantic labels s_v come from the synthesizer (oracle labels; the report says so).
    """

    errors: DepthErrorModel = DepthErrorModel()
    name: str = "simulated monocular prior (rendered depth + error model)"

    def depth(self, true_depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.errors.apply(true_depth, rng)


class DUSt3RPrior:
    """Depth, poses and focal lengths from a local DUSt3R checkout and checkpoint (§7.1.1.1).

    DUSt3R is not on PyPI: put its repository on ``PYTHONPATH`` and pass the checkpoint file
    (e.g. ``DUSt3R_ViTLarge_BaseDecoder_512_dpt.pth``). Nothing is downloaded.
    """

    name = "DUSt3R"

    def __init__(self, checkpoint: str | Path, device: str = "cpu", image_size: int = 512):
        checkpoint = Path(checkpoint)
        if not checkpoint.is_file():
            raise FileNotFoundError(f"{checkpoint}: DUSt3R checkpoint not found")
        try:
            from dust3r.model import AsymmetricCroCo3DStereo
        except ImportError as err:
            raise ImportError(
                "DUSt3RPrior needs the dust3r package: clone the DUSt3R repository and add it to PYTHONPATH"
            ) from err
        self.device = device
        self.image_size = image_size
        self.model = AsymmetricCroCo3DStereo.from_pretrained(str(checkpoint)).to(device).eval()

    def reconstruct(self, image_paths: list[str | Path], niter: int = 300) -> dict[str, list[np.ndarray]]:
        """Run DUSt3R on the images and align them globally.

        Returns
        -------
        dict[str, list[np.ndarray]]
            ``{"points": [(H, W, 3)], "poses": [(4, 4) camera-to-world], "focals": [float],
            "confidence": [(H, W)]}`` per image, in DUSt3R's arbitrary-scale world frame.
        """
        from dust3r.cloud_opt import GlobalAlignerMode, global_aligner
        from dust3r.image_pairs import make_pairs
        from dust3r.inference import inference
        from dust3r.utils.image import load_images

        images = load_images([str(p) for p in image_paths], size=self.image_size)
        pairs = make_pairs(images, scene_graph="complete", prefilter=None, symmetrize=True)
        output = inference(pairs, self.model, self.device, batch_size=1)
        mode = GlobalAlignerMode.PointCloudOptimizer if len(images) > 2 else GlobalAlignerMode.PairViewer
        scene = global_aligner(output, device=self.device, mode=mode)
        if len(images) > 2:
            scene.compute_global_alignment(init="mst", niter=niter, schedule="cosine", lr=0.01)
        return {
            "points": [p.detach().cpu().numpy() for p in scene.get_pts3d()],
            "poses": list(scene.get_im_poses().detach().cpu().numpy()),
            "focals": [float(f) for f in scene.get_focals().detach().cpu().numpy().ravel()],
            "confidence": [c.detach().cpu().numpy() for c in scene.im_conf],
        }


def observe(
    depth: np.ndarray,
    K: np.ndarray,
    cam_to_world: np.ndarray,
    semantics: np.ndarray,
    plane_ids: np.ndarray,
    *,
    frame_index: int = 0,
    stride: int = 1,
) -> PointCloud:
    """Vertex features f_v = {p_v, n_v, s_v} (Eq. 7.1) of one frame from the prior's depth.

    Parameters
    ----------
    depth : np.ndarray
        (H, W) the prior's depth, metres, 0 = invalid.
    K, cam_to_world : np.ndarray
        intrinsics (3, 3) and pose (4, 4) of the frame.
    semantics : np.ndarray
        (H, W) int semantic labels
    plane_ids : np.ndarray
        (H, W) int GT plane ids (evaluation only)
    stride : int, optional
        keep every ``stride``-th pixel row and column.

    Returns
    -------
    PointCloud
        The frame's points in the world frame, with their normals, labels and pixel indices;
        pixels without a usable normal are dropped.
    """
    normals = normals_from_depth(depth, K, cam_to_world).reshape(-1, 3)
    keep = np.zeros(depth.shape, dtype=bool)
    keep[::stride, ::stride] = True
    masked = np.where(keep, depth, 0.0)
    points, pixel = backproject(masked, K, cam_to_world)
    ok = np.linalg.norm(normals[pixel], axis=1) > 0.5
    pixel = pixel[ok]
    return PointCloud(
        points=points[ok],
        normals=normals[pixel],
        semantics=np.asarray(semantics).ravel()[pixel].astype(np.int64),
        plane_ids=np.asarray(plane_ids).ravel()[pixel].astype(np.int64),
        frame=np.full(len(pixel), frame_index, dtype=np.int64),
        pixel=pixel,
    )
