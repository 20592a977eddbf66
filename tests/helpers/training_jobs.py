"""Small trainings that the training-runner tests run in child processes (under torchrun, or to be killed).

``python training_jobs.py JOB STEPS OUT`` trains job ``JOB`` (``diffusion``, ``r3d`` or ``r3d_probe``) for
``STEPS`` steps (``r3d``, ``r3d_probe``: epochs) with the checkpoint store of the environment (``SEMSTRUCT_CHECKPOINTS``) and
writes the trained weights to ``OUT`` (rank 0). ``SLOW_STEP_S`` sleeps after each step so
that a test can kill the process mid-way.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from orientdream_settings import diffusion_settings, unet_config  # noqa: E402

from semstruct.methods.cuts.training import CutModel, train_classifier  # noqa: E402
from semstruct.methods.orientdream.diffusion import train_diffusion  # noqa: E402
from semstruct.methods.orientdream.unet import ConditionalUNet  # noqa: E402
from semstruct.nn.text_encoder import CaptionTokenizer, TextEncoder  # noqa: E402

TINY_UNET = unet_config(channels=(8, 16), attention_levels=(1,), context_dim=8, heads=2, groups=4)


def diffusion_job(steps: int) -> dict[str, torch.Tensor]:
    """A tiny UNet and text encoder trained together on 4 images (batch 4, so 2 ranks get 2 rows each)."""
    torch.manual_seed(0)
    tokenizer = CaptionTokenizer.from_captions(["a red ball", "a blue cube"], max_length=6)
    text = TextEncoder(tokenizer, dim=8, layers=1, heads=2)
    unet = ConditionalUNet(TINY_UNET)
    images = torch.rand(4, 3, 16, 16, generator=torch.Generator().manual_seed(1)) * 2 - 1
    settings = diffusion_settings(steps=steps, batch_size=4, train_text_encoder=True, seed=3)
    train_diffusion(unet, text, images, ["a red ball", "a blue cube"] * 2, settings, progress=False)
    return {f"unet.{k}": v for k, v in unet.state_dict().items()} | {f"text.{k}": v for k, v in text.state_dict().items()}


def initial_weights(job: str) -> dict[str, torch.Tensor]:
    """The weights a job starts from (its modules are built from seed 0 before training)."""
    torch.manual_seed(0)
    if job == "diffusion":
        tokenizer = CaptionTokenizer.from_captions(["a red ball", "a blue cube"], max_length=6)
        text = TextEncoder(tokenizer, dim=8, layers=1, heads=2)
        unet = ConditionalUNet(TINY_UNET)
        return {f"unet.{k}": v for k, v in unet.state_dict().items()} | {f"text.{k}": v for k, v in text.state_dict().items()}
    return CutModel(("rgb",), width=0.125).state_dict()


def r3d_clips(n: int) -> list[dict]:
    """``n`` random RGB clips (3 × 4 × 16 × 16) with alternating soft targets."""
    gen = torch.Generator().manual_seed(2)
    return [{"rgb": torch.rand(3, 4, 16, 16, generator=gen), "target": float(i % 2)} for i in range(n)]


def r3d_job(steps: int, linear_probe: bool = False) -> dict[str, torch.Tensor]:
    """An eighth-width R3D cut model trained with cross-entropy, ``steps`` epochs of 2 batches of 4 clips.

    With ``linear_probe`` only the final layer trains, on the frozen backbone's features.
    """
    torch.manual_seed(0)
    model = CutModel(("rgb",), width=0.125)
    train_classifier(
        model, r3d_clips(8), r3d_clips(4), epochs=steps, batch_size=4, patience=steps, seed=5, linear_probe=linear_probe,
        progress=False,
    )
    return model.state_dict()


if __name__ == "__main__":
    job, steps, out = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3])
    if os.environ.get("SLOW_STEP_S"):  # slow each step down, so that a test can kill the run mid-way
        from semstruct.nn import training_run

        pause = float(os.environ["SLOW_STEP_S"])
        original = training_run.TrainingRun.checkpoint

        def slow_checkpoint(self, step, extra, *, force=False):
            original(self, step, extra, force=force)
            time.sleep(pause)

        training_run.TrainingRun.checkpoint = slow_checkpoint
    jobs = {"diffusion": diffusion_job, "r3d": r3d_job, "r3d_probe": lambda steps: r3d_job(steps, linear_probe=True)}
    state = jobs[job](steps)
    if int(os.environ.get("RANK", "0")) == 0:
        torch.save(state, out)
