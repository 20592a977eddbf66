"""Chapter 4 speeds: UNet images/s, radiance-field rays/s, and one SDS step against one decoupled step.

Run ``python benchmarks/bench_orientdream.py``; prints a table and writes
``benchmarks/results/orientdream.md``. Sizes are the default profile's: the
``ConditionalUNet`` at channels (32, 48, 64) and 16×16 images, the default ``ObjectField``
with 24 samples per ray, batches of 2 views (one thread). Reported: UNet training images/s
(batch 32) and sampling images/s (one guided ε̂ = two UNet passes, batch 64), field rays/s
forward + backward, and the median wall time of an SDS step and of a decoupled outer step
(one diffusion evaluation + 4 NeRF updates), per NeRF update and per diffusion evaluation.

Target (Table 4.3's point): a decoupled outer step costs less per NeRF update than an SDS
step, since it evaluates the diffusion model once for several updates; PASS/FAIL, exit 1
on FAIL.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import torch
from results_file import follow_thread_policy, median_seconds, publish

from semstruct.methods.orientdream.diffusion import Condition, DiffusionTrainSettings, NoiseSchedule, train_diffusion
from semstruct.methods.orientdream.orientation_encoding import OrientationEmbedding
from semstruct.methods.orientdream.text_to_3d import (
    CameraRanges,
    DecoupledSettings,
    SDSSettings,
    optimize_decoupled,
    optimize_sds,
    orientation_guidance,
    sample_cameras,
)
from semstruct.methods.orientdream.unet import ConditionalUNet, UNetConfig
from semstruct.nn.object_field import ObjectField, render_views
from semstruct.nn.text_encoder import CaptionTokenizer, TextEncoder

SIZE = 16  # ch4_orientdream.image_size of the default profile


def main() -> int:
    follow_thread_policy(1)
    torch.manual_seed(0)
    tokenizer = CaptionTokenizer.from_captions(["a red bunny", "a wooden chair"])
    text = TextEncoder(tokenizer, dim=64)
    unet = ConditionalUNet(UNetConfig(channels=(32, 48, 64), context_dim=64, heads=4, groups=8))  # the default profile's UNet
    images = torch.rand(64, 3, SIZE, SIZE) * 2 - 1
    train = DiffusionTrainSettings(steps=5, batch_size=32, lr=3e-4, p_uncond=0.1, prediction="epsilon", seed=0)
    tic = time.perf_counter()
    train_diffusion(unet, text, images, ["a red bunny"] * 64, train, progress=False)
    train_rate = 5 * 32 / (time.perf_counter() - tic)

    unet.eval()
    context, mask = text.encode(["a red bunny"] * 64)
    cond = Condition(context.detach(), mask)
    t = torch.full((64,), 500)
    with torch.no_grad():
        sample_rate = 64 / median_seconds(lambda: (unet(images, t, cond.context, cond.mask), unet(images, t, cond.context, cond.mask)), 3)

    field = ObjectField()
    cams = sample_cameras(CameraRanges(), 2, torch.Generator().manual_seed(0), width=SIZE, height=SIZE)

    def render_step():
        render_views(field, cams.poses, cams.K, SIZE, SIZE, n_samples=24, perturb=True).mean().backward()

    rays_rate = 2 * SIZE * SIZE / median_seconds(render_step, 5)

    guidance = orientation_guidance(unet, text, OrientationEmbedding("quaternion_sine", 64).eval(), "a red bunny", 20.0, NoiseSchedule())
    sds = optimize_sds(ObjectField(), guidance, CameraRanges(), SDSSettings(iterations=12, batch=2, lr=1e-2, width=SIZE, height=SIZE, n_samples=24, seed=0), progress=False)
    dec = optimize_decoupled(ObjectField(), guidance, CameraRanges(), DecoupledSettings(
        iterations=6, nerf_steps_per_eval=4, batch=2, lr=1e-2, step_start=1.0, step_end=0.25, width=SIZE, height=SIZE, n_samples=24, seed=0
    ), progress=False)
    sds_step = float(np.median(sds.seconds.iloc[2:]))
    dec_step = float(np.median(dec.seconds.iloc[1:]))
    lines = [
        "| quantity | value |", "|---|---:|",
        f"| UNet training images/s (batch 32, {SIZE}×{SIZE}) | {train_rate:.0f} |",
        f"| UNet guided sampling images/s (2 passes, batch 64) | {sample_rate:.0f} |",
        f"| field rays/s forward + backward (24 samples) | {rays_rate:.0f} |",
        f"| SDS step ms (1 evaluation, 1 NeRF update) | {1e3 * sds_step:.0f} |",
        f"| decoupled outer step ms (1 evaluation, 4 NeRF updates) | {1e3 * dec_step:.0f} |",
        f"| decoupled ms per NeRF update | {1e3 * dec_step / 4:.0f} |",
    ]
    verdict = "PASS" if dec_step / 4 < sds_step else "FAIL"
    lines.append("")
    lines.append(f"decoupled per NeRF update {1e3 * dec_step / 4:.0f} ms vs SDS step {1e3 * sds_step:.0f} ms (target: lower) → {verdict}")
    publish("\n".join(lines), "orientdream")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
