"""The Chapter 5 pipeline on one composite object: initial NeRF → 3D masks → dual DMTets → edits, with scores.

The notebook calls these steps per scene (§5.3, §5.4):

* :func:`prepare_scene` builds a composite object (:mod:`semstruct.data.synth.composite_objects`,
  true part labels kept for scoring only), renders its training views and fits the initial
  NeRF to them (:func:`~semstruct.methods.ea3d.object_field_fit.fit_field_to_views`); eight
  held-out views on a ring at 20° elevation are the evaluation views (§5.4.2 averages its
  scores "across 8 views");
* :func:`localize` is §5.3.1: NeRF views, the segmenter's masks for the prompt (text, a 3D
  point or a 3D box; the point and box are placed from the true part, as a user would
  click it), the occupancy fields, and their scores against the segmenter's raw masks;
* :func:`decompose` is §5.3.2 with either initialisation;
* :func:`replacement_dmtet`, :func:`sds_part_edit` and :func:`dreamfusion_edit` are the
  content edits of §5.3.3 and the baseline of Table 5.1; :func:`edit_scores` scores any
  edited renders (CLIP, UP-CLIP, PSNR outside the edit region).

Scene specs are strings ``"support:item"`` or ``"support:item+item"`` (``"leaf:ladybug"``,
``"bunny:hat"``, ``"leaf:ladybug+mug"``).
"""

from __future__ import annotations

import copy
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
import torch

from semstruct.core.runtime import current
from semstruct.data.synth.composite_objects import CompositeObject, make_composite, parse_composite_spec, render_composite_views
from semstruct.methods.ea3d.distill import DistillSettings, DistillTargets, distill_dmtets, distillation_targets, init_dmtet
from semstruct.methods.ea3d.editing import (
    PartMesh,
    composite_render,
    edit_part_with_sds,
    part_frame,
    part_mesh,
    replacement_transform,
)
from semstruct.methods.ea3d.evaluation import cross_view_consistency, mask_iou, part_occupancy, up_clip
from semstruct.methods.ea3d.masks import (
    MaskViews,
    NerfViews,
    OccupancyConfig,
    OccupancySettings,
    fit_occupancy_fields,
    nerf_occupancy,
    render_nerf_views,
    visible_part_labels,
)
from semstruct.methods.ea3d.object_field_fit import FieldFitSettings, fit_field_to_views, view_psnr
from semstruct.methods.ea3d.segmenter.inference import segment
from semstruct.methods.ea3d.segmenter.projection import project_box_prompt, project_point_prompt
from semstruct.methods.orientdream.text_to_3d import CameraRanges, SDSSettings, optimize_sds, text_guidance
from semstruct.nn.contrastive_clip import clip_score
from semstruct.nn.dmtet import DMTet, DMTetConfig, cube_tet_grid
from semstruct.nn.object_field import ObjectField, ObjectFieldConfig
from semstruct.render.object_views import orbit_pose, sample_orbit
from semstruct.render.raycast import default_intrinsics
from semstruct.types.procedural_object import ProceduralObject

__all__ = [
    "PROMPT_KINDS",
    "Decomposition",
    "Localization",
    "Scene",
    "decompose",
    "dreamfusion_edit",
    "edit_region",
    "edit_scores",
    "eval_ring",
    "grid_points",
    "localize",
    "mask_threshold",
    "prepare_scene",
    "render_parts",
    "replace_item",
    "replacement_dmtet",
    "sds_part_edit",
    "segment_items",
    "to_uint8",
]

PROMPT_KINDS = ("text", "point", "box")
"""How the user names the part: a text noun (through the grounder), a 3D point or a 3D box."""

_GRID = 32  # samples per axis of the 3D mask IoU grid


def eval_ring(n: int = 8, elevation: float = 20.0) -> np.ndarray:
    """``n`` poses (n, 4, 4) on a ring at ``elevation``, azimuths ``0, 360/n, …`` (the evaluation views)."""
    return np.stack([orbit_pose(a, elevation) for a in np.linspace(0.0, 360.0, n, endpoint=False)])


def to_uint8(images: torch.Tensor) -> np.ndarray:
    """(N, 3, H, W) floats in [0, 1] → (N, H, W, 3) uint8."""
    return (images.detach().clamp(0, 1).permute(0, 2, 3, 1).numpy() * 255).round().astype(np.uint8)


# --------------------------------------------------------------------------- scene and initial NeRF


@dataclass
class Scene:
    """One composite object, its views and its initial NeRF."""

    name: str
    composite: CompositeObject
    K: np.ndarray
    size: int
    field: ObjectField
    fit_history: pd.DataFrame
    eval_poses: np.ndarray
    eval_images: np.ndarray
    """(8, H, W, 3) uint8 true renders of the held-out ring."""
    eval_parts: np.ndarray
    """(8, H, W) int16 true part ids (−1 background)."""
    eval_nerf: NerfViews
    """The initial NeRF seen from the ring."""
    nerf_psnr: float
    fit_seconds: float
    grid_labels: np.ndarray
    """(G³,) part index of each point of the 3D IoU grid (:func:`grid_points`; −1 outside), the truth of the 3D mask IoU."""

    @property
    def obj(self) -> ProceduralObject:
        return self.composite.obj


def _fit_object(obj: ProceduralObject, K, size: int, n_views: int, settings: FieldFitSettings, seed: int, progress: bool) -> tuple[ObjectField, pd.DataFrame, float]:
    rng = np.random.default_rng(seed)
    poses, _, _ = sample_orbit(rng, n_views, (-10.0, 60.0))
    images, parts = render_composite_views(obj, poses, K, size, size)
    # the fit runs on the runtime's device; the scene's later stages use the fitted field on the CPU
    field = ObjectField(ObjectFieldConfig(seed=seed)).to(current().device)
    tic = time.perf_counter()
    history = fit_field_to_views(field, images, poses, K, settings, alphas=parts >= 0, progress=progress)
    return field.cpu(), history, time.perf_counter() - tic


def prepare_scene(
    spec: str, seed: int, *, size: int = 64, train_views: int = 32, fit: FieldFitSettings, depth_threshold: float = 1.0,
    depth_eps: float = 0.5, progress: bool = True,
) -> Scene:
    """Build the composite of ``spec`` from ``seed``, render ``train_views`` random orbit views at ``size`` px and fit the initial NeRF."""
    support, items = parse_composite_spec(spec)
    composite = make_composite(support, items, np.random.default_rng(seed))
    K = default_intrinsics(size, size)
    field, history, seconds = _fit_object(composite.obj, K, size, train_views, replace(fit, seed=seed), seed, progress)
    ring = eval_ring()
    images, parts = render_composite_views(composite.obj, ring, K, size, size)
    nerf = render_nerf_views(field, ring, K, size, size, depth_threshold=depth_threshold, depth_eps=depth_eps)
    field.eval()
    labels = part_occupancy(composite.obj, grid_points())
    return Scene(spec, composite, K, size, field, history, ring, images, parts, nerf, view_psnr(nerf.images, images), seconds, labels)


# --------------------------------------------------------------------------- §5.3.1 localisation


@dataclass
class Localization:
    """3D masks of a scene's items from one prompt kind (item networks first, the rest last)."""

    prompt: str
    resolution: int | None
    poses: np.ndarray
    nerf: NerfViews
    masks: np.ndarray
    """(P, N, H, W) bool: the segmenter's ``S`` per item on the NeRF views."""
    networks: list
    history: pd.DataFrame
    seconds: float
    scores: pd.DataFrame
    """One row per item: raw / occupancy IoU and consistency on the ring, 3D IoU."""
    ring_raw: np.ndarray
    """(P, 8, H, W) bool: the segmenter's masks on the ring's NeRF views."""
    ring_labels: np.ndarray
    """(8, H, W) int16: :func:`~semstruct.methods.ea3d.masks.visible_part_labels` on the ring."""


def _item_prompts(obj: ProceduralObject, part: int, kind: str, noun: str, poses, K) -> dict:
    if kind == "text":
        return {"text": noun}
    verts = obj.mesh.vertices[np.unique(obj.mesh.faces[obj.face_parts == part])]
    if kind == "point":
        # the part's surface point nearest its centroid: a click on the part
        centre = verts.mean(axis=0)
        return {"points": project_point_prompt(verts[np.argmin(np.linalg.norm(verts - centre, axis=1))], poses, K)}
    return {"boxes": project_box_prompt(verts.min(axis=0), verts.max(axis=0), poses, K)}


def segment_items(scene: Scene, images: np.ndarray, poses, segmenter, grounder, kind: str, resolution: int | None) -> np.ndarray:
    """(P, N, H, W) masks of every item of ``scene`` in ``images`` (N, H, W, 3), prompted by ``kind``."""
    if kind not in PROMPT_KINDS:
        raise ValueError(f"prompt must be one of {PROMPT_KINDS}, got {kind!r}")
    out = []
    for k, noun in enumerate(scene.composite.items):
        prompt = _item_prompts(scene.obj, k + 1, kind, noun, poses, scene.K)
        out.append(segment(segmenter, images, grounder=grounder, resolution=resolution, **prompt))
    return np.stack(out)


def grid_points(n: int = _GRID) -> np.ndarray:
    """(n³, 3) cell centres of an ``n``-per-axis grid over the object cube [−1, 1]³, where 3D masks are compared."""
    axis = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


def localize(
    scene: Scene, segmenter, grounder, *, prompt: str = "text", resolution: int | None = None, n_views: int = 16,
    settings: OccupancySettings, config: OccupancyConfig, depth_threshold: float = 1.0,
    depth_eps: float = 0.5, seed: int = 0, progress: bool = True,
) -> Localization:
    """§5.3.1 on ``scene``: segment ``n_views`` NeRF views, fit the occupancy fields, score both on the held-out ring."""
    rng = np.random.default_rng(seed + 1)
    poses, _, _ = sample_orbit(rng, n_views, (-10.0, 60.0))
    nerf = render_nerf_views(scene.field, poses, scene.K, scene.size, scene.size, depth_threshold=depth_threshold, depth_eps=depth_eps)
    masks = segment_items(scene, nerf.images, poses, segmenter, grounder, prompt, resolution)
    tic = time.perf_counter()
    nets, history = fit_occupancy_fields(scene.field, MaskViews(poses, scene.K, masks, nerf.object_mask), replace(settings, seed=seed), config, progress=progress)
    seconds = time.perf_counter() - tic
    ring_raw = segment_items(scene, scene.eval_nerf.images, scene.eval_poses, segmenter, grounder, prompt, resolution)
    labels = visible_part_labels(nets, scene.eval_poses, scene.K, scene.size, scene.size)
    grid = torch.as_tensor(grid_points(), dtype=torch.float32)
    rows = []
    for k, noun in enumerate(scene.composite.items):
        true_2d = scene.eval_parts == k + 1
        with torch.no_grad():
            occupied = (nets[k](grid) > 0.5).numpy()
        rows.append({
            "scene": scene.name, "item": noun, "prompt": prompt, "resolution": resolution or scene.size,
            "iou_raw": mask_iou(ring_raw[k], true_2d),
            "iou_occupancy": mask_iou(labels == k, true_2d),
            "consistency_raw": cross_view_consistency(ring_raw[k], scene.obj, scene.eval_poses, scene.K),
            "consistency_occupancy": cross_view_consistency(labels == k, scene.obj, scene.eval_poses, scene.K),
            "iou_3d": mask_iou(occupied, scene.grid_labels == k + 1),
            "seconds": seconds,
        })
    return Localization(prompt, resolution, poses, nerf, masks, nets, history, seconds, pd.DataFrame(rows), ring_raw, labels)


# --------------------------------------------------------------------------- §5.3.2 decomposition


@dataclass
class Decomposition:
    """Dual (or more) DMTets of a scene, items first and the rest last."""

    init: str
    dmtets: list
    history: pd.DataFrame
    seconds: float
    ring_images: np.ndarray
    """(8, H, W, 3) uint8: all DMTets z-buffered together on the ring."""
    psnr_nerf: float
    """PSNR of :attr:`ring_images` against the initial NeRF's renders."""
    psnr_true: float
    """PSNR against the true renders."""
    thresholds: list
    """The occupancy threshold each DMTet was initialised with (:func:`mask_threshold`)."""


def render_parts(parts, poses, K, size: int, transforms=None) -> np.ndarray:
    """(N, H, W, 3) uint8 of :class:`PartMesh` es z-buffered together (Eq. 5.17) over white."""
    with torch.no_grad():
        return to_uint8(composite_render(parts, transforms, poses, K, size, size, background=1.0).image)


def decompose(
    scene: Scene, loc: Localization, *, init: str = "mask", config: DMTetConfig, settings: DistillSettings,
    threshold: float = 0.5, init_iterations: int = 300, progress: bool = True,
) -> Decomposition:
    """§5.3.2: one DMTet per occupancy network of ``loc``, initialised by ``init``, distilled from the NeRF on ``loc``'s views."""
    targets = distillation_targets(scene.field, loc.networks, loc.poses, scene.K, scene.size, scene.size)
    tic = time.perf_counter()
    thresholds = [mask_threshold(net, config, threshold) for net in loc.networks]
    dmtets = [
        init_dmtet(net, replace(config, seed=config.seed + k), init, threshold=lam, iterations=init_iterations)[0]
        for k, (net, lam) in enumerate(zip(loc.networks, thresholds))
    ]
    history = distill_dmtets(dmtets, targets, settings, progress=progress)
    seconds = time.perf_counter() - tic
    ring = render_parts([part_mesh(d) for d in dmtets], scene.eval_poses, scene.K, scene.size)
    return Decomposition(init, dmtets, history, seconds, ring, view_psnr(ring, scene.eval_nerf.images), view_psnr(ring, scene.eval_images), thresholds)


@torch.no_grad()
def mask_threshold(network, config: DMTetConfig, threshold: float) -> float:
    """``λ`` of Eqs. (5.12)/(5.14), or the midpoint of the network's occupancy range on the grid when ``λ`` claims no vertex or all of them (with a warning).

    That happens when the segmenter never found the part (or found it everywhere): the 3D
    mask is then only a hint, and the DMTet starts from where the network is most confident.
    """
    grid = cube_tet_grid(config.grid_resolution, config.bound).vertices
    values = torch.cat([network(grid[s : s + 65536]) for s in range(0, len(grid), 65536)])
    low, high = float(values.min()), float(values.max())
    if low <= threshold < high:
        return threshold
    if not low < high:
        raise ValueError(f"the occupancy network is constant ({low:.3f}) on the grid; there is no 3D mask to initialise from")
    middle = (low + high) / 2.0
    warnings.warn(f"occupancy network ranges over [{low:.3f}, {high:.3f}] on the grid, threshold {threshold} splits nothing; initialising from O > {middle:.3f}", stacklevel=2)
    return middle


# --------------------------------------------------------------------------- §5.3.3 content edits and the baseline


def replacement_dmtet(
    obj: ProceduralObject, seed: int, *, size: int = 64, train_views: int = 32, fit: FieldFitSettings,
    config: DMTetConfig, settings: DistillSettings, depth_threshold: float = 1.0, depth_eps: float = 0.5,
    init_iterations: int = 300, progress: bool = True,
) -> tuple[DMTet, float]:
    """A DMTet of a whole new object (the replacement of §5.3.3): NeRF fitted to its views, DMTet initialised from the NeRF's occupancy and distilled from its renders.

    Returns the DMTet and the seconds it took.
    """
    tic = time.perf_counter()
    K = default_intrinsics(size, size)
    field, _, _ = _fit_object(obj, K, size, train_views, replace(fit, seed=seed), seed, progress)
    field.eval()
    poses, _, _ = sample_orbit(np.random.default_rng(seed + 1), 16, (-10.0, 60.0))
    views = render_nerf_views(field, poses, K, size, size, depth_threshold=depth_threshold, depth_eps=depth_eps)
    spacing = 2.0 / config.grid_resolution

    def occupancy(x):  # the NeRF's own occupancy (Eq. 5.8) at the grid spacing: the whole object is the "part"
        return nerf_occupancy(field.density(x), spacing)

    dmtet, _ = init_dmtet(occupancy, config, "mask", threshold=mask_threshold(occupancy, config, 0.5), iterations=init_iterations)
    images = torch.as_tensor(views.images, dtype=torch.float32).permute(0, 3, 1, 2) / 255.0
    targets = DistillTargets(poses, K, images, torch.as_tensor(views.object_mask, dtype=torch.float32)[None])
    distill_dmtets([dmtet], targets, settings, progress=progress)
    return dmtet, time.perf_counter() - tic


def replace_item(scene: Scene, loc: Localization, dec: Decomposition, item: int, new: DMTet) -> tuple[list[PartMesh], list]:
    """Parts and transforms of ``dec`` with item ``item`` swapped for ``new`` at the item's centre and scale (§5.3.3)."""
    centre, scale = part_frame(loc.networks[item], dec.dmtets[item], dec.thresholds[item])
    replacement = part_mesh(new)
    if not len(replacement.faces):
        raise ValueError("the replacement DMTet has an empty mesh")
    lo, hi = replacement.verts.amin(0).numpy(), replacement.verts.amax(0).numpy()
    src_centre, src_scale = (lo + hi) / 2.0, float((hi - lo).max() / 2.0)
    parts = [part_mesh(d) for d in dec.dmtets]
    transforms: list = [None] * len(parts)
    parts[item] = replacement
    transforms[item] = replacement_transform(src_centre, src_scale, centre, scale)
    return parts, transforms


def sds_part_edit(
    scene: Scene, loc: Localization, dec: Decomposition, item: int, model, prompt: str, settings: SDSSettings, *, scale: float = 20.0,
    progress: bool = True,
) -> tuple[list[PartMesh], pd.DataFrame, float]:
    """EA3D content edit by SDS: a copy of item ``item``'s DMTet fine-tuned for ``prompt`` under the base diffusion model (DreamFusion's view-suffixed prompts)."""
    dmtet = copy.deepcopy(dec.dmtets[item])
    centre, part_scale = part_frame(loc.networks[item], dmtet, dec.thresholds[item])
    guidance = text_guidance(model.unet, model.text_encoder, prompt, scale, model.schedule, suffix=True)
    tic = time.perf_counter()
    history = edit_part_with_sds(dmtet, guidance, settings, centre, part_scale, progress=progress)
    seconds = time.perf_counter() - tic
    parts = [part_mesh(d) for d in dec.dmtets]
    parts[item] = part_mesh(dmtet)
    return parts, history, seconds


def dreamfusion_edit(
    scene: Scene, model, prompt: str, settings: SDSSettings, *, negative_prompt: str = "", scale: float = 20.0, progress: bool = True,
) -> tuple[np.ndarray, pd.DataFrame, float]:
    """The Table 5.1 baseline: the whole initial NeRF fine-tuned with SDS for the edited scene's ``prompt`` (optionally with a negative prompt); ring renders."""
    field = copy.deepcopy(scene.field)
    field.train()
    guidance = text_guidance(model.unet, model.text_encoder, prompt, scale, model.schedule, suffix=True, negative_prompt=negative_prompt)
    tic = time.perf_counter()
    history = optimize_sds(field, guidance, CameraRanges(), settings, progress=progress)
    seconds = time.perf_counter() - tic
    field.eval()
    views = render_nerf_views(field, scene.eval_poses, scene.K, scene.size, scene.size, depth_threshold=1.0)
    return views.images, history, seconds


def edit_region(scene: Scene, item: int, margin: float = 1.2) -> np.ndarray:
    """``M`` (8, H, W) bool on the ring: the projection of the true item's bounding box, enlarged by ``margin`` about its centre.

    One region for every method, so UP-CLIP and the preserved-region PSNR compare like with like.
    """
    obj = scene.obj
    verts = obj.mesh.vertices[np.unique(obj.mesh.faces[obj.face_parts == item + 1])]
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    c, half = (lo + hi) / 2, (hi - lo) / 2 * margin
    boxes = project_box_prompt(c - half, c + half, scene.eval_poses, scene.K)
    v, u = np.mgrid[: scene.size, : scene.size]
    return np.stack([(u >= b[0]) & (u <= b[2]) & (v >= b[1]) & (v <= b[3]) for b in boxes])


def edit_scores(scene: Scene, clip_model, edited: np.ndarray, caption: str, region: np.ndarray) -> dict:
    """CLIP score against the edited ``caption``, UP-CLIP and PSNR outside ``region`` against the initial NeRF's ring renders.

    The CLIP score is on Table 5.1's scale, the cosine clamped at 0 (``clip_score`` / 100).
    """
    return {
        "clip": float(np.mean(clip_score(clip_model, edited, [caption] * len(edited)))) / 100.0,
        "up_clip": up_clip(clip_model, scene.eval_nerf.images, edited, region),
        "psnr_unmasked": view_psnr(edited, scene.eval_nerf.images, ~region),
    }
