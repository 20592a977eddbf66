"""What a profile's heavy trainings would cost here: a few timed steps at the profile's sizes.

:func:`probe_trainings` builds each probed training of a chapter with the profile's
network sizes and batch (from the chapter's builders), runs ``steps`` optimisation steps
on random inputs of the profile's image and clip sizes on the runtime's device and
precision, and extrapolates the measured time per step to the profile's number of steps.
Under DDP over ``nproc`` processes each process takes ``1/nproc`` of every global batch:
the estimate divides the step time by ``nproc`` (ideal scaling, no communication), so it
is a lower bound. With ``check=True`` it is the GPU check: the losses on the repeated
batch must be finite and fall, and the trained parameters must sit on the runtime's
device.

Probed: Chapter 2's four networks (one generated room at the profile's image and voxel
size; the full UniPlane's step stands for each), Chapter 3's online runs (mapping
iterations at the profile's rays and samples), Chapter 4's base model and its fine-tunes
(Eq. (4.5)), Chapter 5's part segmenter and per-scene NeRF fits, Chapter 6's Table 6.1
rows (R3D-18, cross-entropy; a contrastive row costs about two such passes per step),
§7.1's query networks and Chapter 4's per-scene text-to-3D fields. Not probed: Chapter 4's
evaluators, Chapter 5's DMTet distillation and edits, and §7.2 (no training).
"""

from __future__ import annotations

import math
import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

__all__ = ["NOT_PROBED", "PROBED", "TrainingProbe", "probe_trainings"]


@dataclass(frozen=True)
class TrainingProbe:
    """The measured cost of one training of a profile.

    Attributes
    ----------
    chapter, training : str
        where it runs and what it trains.
    steps : int
        optimisation steps the profile asks for (an upper bound under early stopping).
    seconds_per_step : float
        median over the probe's steps after the first (warm-up).
    peak_memory_mb : float
        peak accelerator memory on CUDA, else the process's peak resident memory.
    losses : tuple[float, ...]
        the probe's losses, step by step.
    device : str
        where the trained parameters were after the probe.
    falls : bool
        whether the GPU check expects :attr:`losses` to fall over the probe's steps (not
        for a quantity that is not minimised, such as an SDS gradient norm).
    """

    chapter: str
    training: str
    steps: int
    seconds_per_step: float
    peak_memory_mb: float
    losses: tuple[float, ...]
    device: str
    falls: bool = True

    def estimate_s(self, nproc: int = 1) -> float:
        """Estimated seconds for all :attr:`steps` over ``nproc`` processes (ideal scaling)."""
        return self.steps * self.seconds_per_step / nproc


def _peak_memory_mb(device: str) -> float:
    import torch

    if device.startswith("cuda"):
        return torch.cuda.max_memory_allocated() / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _timed(step: Callable[[], float], steps: int) -> tuple[float, list[float]]:
    losses, seconds = [], []
    for _ in range(steps):
        tic = time.perf_counter()
        losses.append(step())
        seconds.append(time.perf_counter() - tic)
    return float(np.median(seconds[1:] if len(seconds) > 1 else seconds)), losses


def _diffusion_probes(params: Any, runtime: Any, steps: int) -> list[TrainingProbe]:
    """Ch. 4: the base model (UNet + text encoder) and the fine-tunes, Eq. (4.5) on random images."""
    import torch

    from semstruct.chapters.ch4_orientdream import diffusion_train_settings, finetune_settings, unet_config
    from semstruct.methods.orientdream.diffusion import train_diffusion
    from semstruct.methods.orientdream.unet import ConditionalUNet
    from semstruct.methods.orientdream.variants import ENCODINGS
    from semstruct.nn.text_encoder import CaptionTokenizer, TextEncoder

    settings = diffusion_train_settings(params)
    torch.manual_seed(0)
    captions = [f"a red object {i}" for i in range(settings.batch_size)]
    text = TextEncoder(CaptionTokenizer.from_captions(captions, max_length=8), dim=params.context_dim, layers=2)
    unet = ConditionalUNet(unet_config(params))
    size = params.image_size
    images = torch.rand(settings.batch_size, 3, size, size) * 2 - 1
    probe = replace(settings, steps=steps, p_uncond=0.0)
    history = train_diffusion(unet, text, images, captions, probe, progress=False)
    seconds = float(np.median(np.diff(history.seconds.to_numpy()))) if steps > 1 else float(history.seconds.iloc[0])
    device = str(next(unet.parameters()).device)
    memory = _peak_memory_mb(device)
    base = TrainingProbe("ch4_orientdream", "base model (UNet + text encoder)", settings.steps, seconds, memory,
                         tuple(history.loss), device)
    finetune_steps = finetune_settings(params).steps
    # A fine-tune runs the same UNet with a frozen text encoder: about the base step's cost.
    tunes = TrainingProbe("ch4_orientdream", f"{len(ENCODINGS)} fine-tunes", finetune_steps * len(ENCODINGS), seconds, memory,
                          tuple(history.loss), device)
    return [base, tunes, _text_to_3d_probe(params, unet.eval(), text, steps)]


def _text_to_3d_probe(params: Any, unet: Any, text: Any, steps: int) -> TrainingProbe:
    """Ch. 4's per-scene text-to-3D: SDS steps of a radiance field under the profile's UNet (Tables 4.1-4.3).

    Every SDS scene (DreamFusion, MVDream-style, OrientDream-SDS) takes ``sds_iterations``
    such steps; a decoupled scene's ``decoupled_iterations`` diffusion evaluations of
    ``nerf_steps_per_eval`` updates cost about as many renders, counted as steps.
    """
    from semstruct.chapters.ch4_orientdream import sds_settings
    from semstruct.methods.orientdream.text_to_3d import CameraRanges, optimize_sds, text_guidance
    from semstruct.nn.object_field import ObjectField

    field = ObjectField()
    guidance = text_guidance(unet, text, "a red object", params.sds_guidance)
    log = optimize_sds(field, guidance, CameraRanges(), replace(sds_settings(params), iterations=steps), progress=False)
    seconds = float(np.median(log.seconds.iloc[1:])) if steps > 1 else float(log.seconds.iloc[0])
    device = str(next(unet.parameters()).device)
    per_prompt = 3 * params.sds_iterations + params.decoupled_iterations * params.nerf_steps_per_eval
    # the surrogate loss of SDS is not a quantity that falls; its gradient norm is what the check reads
    return TrainingProbe("ch4_orientdream", f"text-to-3D: {params.t3d_prompts} prompts × 4 methods (SDS steps)",
                         per_prompt * params.t3d_prompts, seconds, _peak_memory_mb(device), tuple(log.grad_norm), device, falls=False)


def _cut_probes(params: Any, runtime: Any, steps: int) -> list[TrainingProbe]:
    """Ch. 6: one Table 6.1 cross-entropy row on random clips at the profile's size and R3D width."""
    import torch

    from semstruct.methods.cuts.table import TABLE_6_1, TASKS
    from semstruct.methods.cuts.training import CutModel, make_optimizer
    from semstruct.nn.losses import soft_cross_entropy
    from semstruct.nn.training_run import TrainingRun

    torch.manual_seed(0)
    model = CutModel(("rgb", "flow", "mask"), width=params.width, stem_pool=params.stem_pool, rgb_input=params.rgb_input,
                     mask_input=params.mask_input)
    run = TrainingRun("plan_r3d", {}, code=__name__, runtime=replace(runtime, checkpoints=None))
    trained = run.distributed(model)
    optimizer = make_optimizer(params.optimizer, model.parameters(), lr=params.lr, momentum=params.momentum)
    b, t, s = params.batch_size, 16, params.size
    batch = {"rgb": torch.rand(b, 3, t, s, s), "flow": torch.randn(b, 2, t, s, s), "labels": torch.randint(0, 80, (b, t, s, s)),
             "target": (torch.arange(b) % 2).float()}
    batch = {key: value.to(run.device) for key, value in batch.items()}
    target = torch.stack([1 - batch["target"], batch["target"]], dim=1)

    def step() -> float:
        with run.autocast():
            loss = soft_cross_entropy(trained(batch).float(), target)
        run.step(loss, optimizer)
        return loss.item()

    model.train()
    seconds, losses = _timed(step, steps)
    device = str(next(model.parameters()).device)
    # clips per task: per cut one positive, `negatives_per_cut` negatives and 2·soft_per_cut soft neighbours
    cuts = params.n_videos * (np.mean(params.n_clips) - 1) * (1 - params.test_fraction) * (1 - params.val_fraction)
    clips = cuts * (1 + params.negatives_per_cut + 2 * params.soft_per_cut)
    steps_per_row = math.ceil(clips / b) * params.epochs * len(TASKS)
    passes = sum(2 if spec.loss == "ct" else 1 for spec in TABLE_6_1)
    what = f"Table 6.1: {len(TABLE_6_1)} rows × {len(TASKS)} tasks × {params.seeds} seed(s) (R3D width {params.width})"
    return [TrainingProbe("ch6_cuts", what, steps_per_row * passes * params.seeds, seconds, _peak_memory_mb(device), tuple(losses), device)]


def _uniplane_probes(params: Any, runtime: Any, steps: int) -> list[TrainingProbe]:
    """Ch. 2: the full UniPlane network (queries, feature std), one step per fragment of one generated room."""
    import torch

    from semstruct.chapters.ch2_uniplane import model_variants, uniplane_train_settings
    from semstruct.data.synth.plane_fragments import fragment_settings, make_fragment_scene
    from semstruct.methods.uniplane.training import train_uniplane

    base, _ = fragment_settings(width=params.width, height=params.height, voxel_size=params.voxel_size,
                                label_cutoff=params.label_cutoff, max_fragments=1, val_b_shape=None, val_b_furniture=None)
    room = make_fragment_scene(0, np.random.default_rng((params.seed, 0)), base)
    # the same walkthrough at a small image size and coarse voxels, to count its fragments
    coarse = replace(base, width=32, height=24, voxel_size=max(params.voxel_size, 0.16), max_fragments=params.max_fragments)
    per_room = len(make_fragment_scene(0, np.random.default_rng((params.seed, 0)), coarse).fragments)
    variants = model_variants(params)
    settings = replace(uniplane_train_settings(params, variants["uniplane"]), epochs=steps)  # one fragment: a step per epoch
    torch.manual_seed(0)
    net, history = train_uniplane([room], settings, seed=params.seed, progress=False)
    device = str(next(net.parameters()).device)
    total = params.epochs * params.n_train_rooms * per_room * len(variants) * params.seeds
    what = f"{len(variants)} networks of Table 2.3 × {params.seeds} seed(s) ({per_room} fragments per room, UniPlane's step)"
    return [TrainingProbe("ch2_uniplane", what,
                          total, float(np.median(history.s_per_step.iloc[1:])), _peak_memory_mb(device), tuple(history.loss), device)]


def _planarnerf_probes(params: Any, runtime: Any, steps: int) -> list[TrainingProbe]:
    """Ch. 3: online PlanarNeRF mapping iterations (M rays, the profile's samples) on a walkthrough at Fig. 3.7's image size.

    One iteration's cost is set by the rays and samples per ray, so the probe's seconds
    per iteration (the median mapping iteration, plus its share of the per-frame work
    outside the iterations: plane fitting, memory bank, tracking; on two frames) stand
    for every run. Iterations per run: ``first_frame_iterations + frames ×
    iterations_per_frame``, with a Chapter 2 room's frames taken as its
    ``ablation_fragments`` 9-keyframe fragments.
    """
    from semstruct.chapters.ch3_planarnerf import online_settings
    from semstruct.data.synth.plane_views import random_room_views
    from semstruct.methods.planarnerf.online import run_online

    views = random_room_views(np.random.default_rng((params.seed, 3, 0)), 2, params.extra_width, params.extra_height)
    per_frame = max(1, steps // 2)
    settings = replace(online_settings(params), first_frame_iterations=per_frame, iterations_per_frame=per_frame)
    tic = time.perf_counter()
    result = run_online(views, settings, progress=False, frame_limit=2)
    wall = time.perf_counter() - tic
    h = result.history
    iteration_s = (h.time_geometry_ms + h.time_plane_ms).to_numpy() / 1e3
    # an iteration's median, plus its share of the per-frame work outside the iterations (fitting, bank, tracking)
    seconds = float(np.median(iteration_s[1:])) + max(0.0, wall - float(iteration_s.sum())) / len(h)
    losses = tuple(float(x) for x in h["total"])
    device = str(next(result.field.parameters()).device)

    def iterations(frames: int) -> int:
        return params.first_frame_iterations + frames * params.iterations_per_frame

    room_frames = 9 * params.ablation_fragments
    n_ablations = (len(params.ablation_similarities) + len(params.ablation_tau_dist) + len(params.ablation_psi)
                   + len(params.ablation_rays) + sum(len(v) for v in params.ablation_fitter.values()))
    memory = _peak_memory_mb(device)
    return [
        TrainingProbe("ch3_planarnerf", f"Tables 3.1-3.2: {params.n_rooms} rooms × 2 sets × PlanarNeRF-S/-SS ({room_frames} frames each)",
                      4 * params.n_rooms * iterations(room_frames), seconds, memory, losses, device),
        TrainingProbe("ch3_planarnerf", f"ablations (Tables 3.3-3.5, Figs. 3.6, 3.8): {n_ablations} runs × {params.ablation_rooms} rooms",
                      n_ablations * params.ablation_rooms * iterations(room_frames), seconds, memory, losses, device),
        TrainingProbe("ch3_planarnerf", f"Fig. 3.7: 3 runs of {params.extra_frames} frames at {params.extra_width}×{params.extra_height}",
                      3 * iterations(params.extra_frames), seconds, memory, losses, device),
    ]


def _ea3d_probes(params: Any, runtime: Any, steps: int) -> list[TrainingProbe]:
    """Ch. 5: the part segmenter (SAM stand-in) and each scene's initial NeRF fit, at the profile's view size and rays."""
    from semstruct.chapters import ch5_ea3d as ch5
    from semstruct.data.synth.composite_objects import make_composite, parse_composite_spec, render_composite_views
    from semstruct.methods.ea3d.object_field_fit import fit_field_to_views
    from semstruct.methods.ea3d.segmenter import SegmenterSettings, train_part_segmenter
    from semstruct.nn.object_field import ObjectField, ObjectFieldConfig
    from semstruct.render.object_views import sample_orbit
    from semstruct.render.raycast import default_intrinsics

    rng = np.random.default_rng(params.seed)
    images, parts, nouns, _ = ch5.composite_views(params, 2, params.segmenter_views, rng)
    tic = time.perf_counter()
    segmenter, _, history = train_part_segmenter(
        images, parts, nouns, SegmenterSettings(steps=steps, image_size=params.view_size, seed=params.seed), progress=False
    )
    seg_seconds = (time.perf_counter() - tic) / steps
    seg_device = str(next(segmenter.parameters()).device)
    seg_losses = tuple(float(x) for x in history["segmenter_loss"])
    seg = TrainingProbe("ch5_ea3d", "part segmenter + grounder", params.segmenter_steps, seg_seconds, _peak_memory_mb(seg_device),
                        seg_losses, seg_device)

    support, items = parse_composite_spec(params.scenes[0])
    composite = make_composite(support, items, np.random.default_rng(params.seed))
    K = default_intrinsics(params.view_size, params.view_size)
    poses, _, _ = sample_orbit(np.random.default_rng(params.seed), params.train_views, (-10.0, 60.0))
    views, view_parts = render_composite_views(composite.obj, poses, K, params.view_size, params.view_size)
    field = ObjectField(ObjectFieldConfig(seed=params.seed))
    settings = replace(ch5.field_fit_settings(params), iterations=steps, seed=params.seed)
    tic = time.perf_counter()
    fit = fit_field_to_views(field, views, poses, K, settings, alphas=view_parts >= 0, progress=False)
    nerf_seconds = (time.perf_counter() - tic) / steps
    device = str(next(field.parameters()).device)
    losses = tuple(float(x) for x in fit["loss"])
    nerf = TrainingProbe("ch5_ea3d", f"initial NeRF of {len(params.scenes)} scenes ({params.nerf_rays} rays per step)",
                         params.nerf_iterations * len(params.scenes), nerf_seconds, _peak_memory_mb(device), losses, device)
    return [seg, nerf]


def _query_net_probes(params: Any, runtime: Any, steps: int) -> list[TrainingProbe]:
    """§7.1: the detection-query network, one cloud per step, on one room observed in every setup at the profile's size."""
    from semstruct.chapters.ch7_omniplane import observe, setups, train_settings
    from semstruct.data.synth.plane_views import random_room_views
    from semstruct.methods.ominiplane.model import train_query_net
    from semstruct.render.textures import MATERIALS

    views = random_room_views(np.random.default_rng(params.seed), params.frames_per_scene, params.width, params.height,
                              depth_noise=params.depth_noise)
    clouds = [item["cloud"] for item in observe(params, [views], np.random.default_rng(params.seed + 1))]
    settings = replace(train_settings(params), epochs=max(1, math.ceil(steps / len(clouds))))
    tic = time.perf_counter()
    net, losses = train_query_net(clouds, len(MATERIALS) + 1, settings, params.seed, progress=False)
    seconds = (time.perf_counter() - tic) / len(losses)
    device = str(next(net.parameters()).device)
    n_nets = 1 + int(params.ablation_no_normals) + len(params.ablation_queries)
    per_net = params.epochs * params.n_train_scenes * len(setups(params))
    return [TrainingProbe("ch7_omniplane", f"{n_nets} query networks (main and ablations), {len(setups(params))} setups per room",
                          n_nets * per_net, seconds, _peak_memory_mb(device), tuple(float(x) for x in losses), device)]


PROBED: dict[str, Callable[[Any, Any, int], list[TrainingProbe]]] = {
    "ch2_uniplane": _uniplane_probes,
    "ch3_planarnerf": _planarnerf_probes,
    "ch4_orientdream": _diffusion_probes,
    "ch5_ea3d": _ea3d_probes,
    "ch6_cuts": _cut_probes,
    "ch7_omniplane": _query_net_probes,
}
"""The chapters whose trainings :func:`probe_trainings` measures."""

NOT_PROBED = "Ch. 4's evaluators, Ch. 5's DMTet distillation, CLIP and edits, §7.2 (no training)"
"""What the probes leave out, for the plan's last line."""


def probe_trainings(chapter: str, params: Any, runtime: Any, *, steps: int = 4, check: bool = False) -> list[TrainingProbe]:
    """Time ``steps`` optimisation steps of each probed training of ``chapter`` at ``params``' sizes.

    Parameters
    ----------
    chapter : str
        a key of :data:`PROBED`.
    params
        the chapter's validated parameter model (its profile's sizes).
    runtime : semstruct.core.runtime.Runtime
        device and precision; its checkpoint store is not used.
    steps : int, optional
        steps per probe (≥ 2: the first is warm-up).
    check : bool, optional
        the GPU check: raise unless the losses are finite and (where the probe minimises
        them) the last is below the first, and the parameters are on ``runtime.device``.

    Returns
    -------
    list[TrainingProbe]
        one per training.

    Raises
    ------
    AssertionError
        with ``check``, naming the training and what failed.
    """
    probes = PROBED[chapter](params, replace(runtime, checkpoints=None), steps)
    if check:
        for p in probes:
            assert all(math.isfinite(x) for x in p.losses), f"{p.chapter} {p.training}: non-finite loss {p.losses}"
            assert not p.falls or p.losses[-1] < p.losses[0], f"{p.chapter} {p.training}: loss did not fall {p.losses}"
            assert p.device.split(":")[0] == runtime.device_type, f"{p.chapter} {p.training}: parameters on {p.device}"
    return probes
