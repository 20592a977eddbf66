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
size; the full UniPlane's step stands for each), Chapter 4's base model and its fine-tunes
(Eq. (4.5)), Chapter 6's
Table 6.1 rows (R3D-18, cross-entropy; a contrastive row costs about two such
passes per step). The other chapters' trainings are not probed yet.
"""

from __future__ import annotations

import math
import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

__all__ = ["TrainingProbe", "PROBED", "probe_trainings"]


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
    """

    chapter: str
    training: str
    steps: int
    seconds_per_step: float
    peak_memory_mb: float
    losses: tuple[float, ...]
    device: str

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
    return [base, tunes]


def _cut_probes(params: Any, runtime: Any, steps: int) -> list[TrainingProbe]:
    """Ch. 6: one Table 6.1 cross-entropy row on random clips at the profile's size and R3D width."""
    import torch

    from semstruct.methods.cuts.table import TABLE_6_1, TASKS
    from semstruct.methods.cuts.training import CutModel, make_optimizer
    from semstruct.nn.losses import soft_cross_entropy
    from semstruct.nn.training_run import TrainingRun

    torch.manual_seed(0)
    model = CutModel(("rgb", "flow", "mask"), width=params.width, stem_pool=params.stem_pool)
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
    return [TrainingProbe("ch6_cuts", f"Table 6.1: {len(TABLE_6_1)} rows × {len(TASKS)} tasks (R3D width {params.width})",
                          steps_per_row * passes, seconds, _peak_memory_mb(device), tuple(losses), device)]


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
    total = params.epochs * params.n_train_rooms * per_room * len(variants)
    return [TrainingProbe("ch2_uniplane", f"{len(variants)} networks of Table 2.3 ({per_room} fragments per room, UniPlane's step)",
                          total, float(np.median(history.s_per_step.iloc[1:])), _peak_memory_mb(device), tuple(history.loss), device)]


PROBED: dict[str, Callable[[Any, Any, int], list[TrainingProbe]]] = {
    "ch2_uniplane": _uniplane_probes,
    "ch4_orientdream": _diffusion_probes,
    "ch6_cuts": _cut_probes,
}
"""The chapters whose trainings :func:`probe_trainings` measures."""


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
        the GPU check: raise unless the losses are finite and the last is below the
        first, and the parameters are on ``runtime.device``.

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
            assert p.losses[-1] < p.losses[0], f"{p.chapter} {p.training}: loss did not fall {p.losses}"
            assert p.device.split(":")[0] == runtime.device_type, f"{p.chapter} {p.training}: parameters on {p.device}"
    return probes
