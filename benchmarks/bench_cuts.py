"""Speed of the "where to cut" pipeline of §6.6: features, model inference and the whole tool.

Run ``python benchmarks/bench_cuts.py``; prints three tables and writes
``benchmarks/results/cuts.md``:

(a) feature extraction at 16 fps, 32×32 and 64×64: optical flow of a video (frames/s) and
    the clip tensors of every 2-second window (clips/s), and both together;
(b) inference of the cut classifier (Fig. 6.2) with RGB, flow and mask input at 32×32,
    batch 32, at width 0.25 (what the chapter trains) and 1.0 (the full R3D-18);
(c) ``suggest_cuts`` on a 60-second 16-fps 64×64 synthetic mp4 with an untrained RGB+flow
    width-0.25 model at size 32, in video seconds per wall second. The target is at least
    real time (1.0×), so the tool keeps up with the footage it suggests cuts for; the script
    prints PASS/FAIL and exits with 1 on FAIL.

Every table is measured with torch's default intra-op thread count and with one thread:
on small tensors (a 2-second 32×32 clip) the OpenMP hand-off can cost more than the work,
so the default is not always the fastest. PASS/FAIL judges the default, what a user gets.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from results_file import follow_thread_policy, publish

from semstruct.data.formats.video import write_mp4
from semstruct.data.synth.footage import generate_footage
from semstruct.methods.cuts.clip_sampling import clip_frame_indices, clip_length
from semstruct.methods.cuts.features import clip_tensor, collate, optical_flow
from semstruct.methods.cuts.scoring import CutModels
from semstruct.methods.cuts.suggestion import suggest_cuts
from semstruct.methods.cuts.training import CutModel

FPS = 16.0
FEATURE_FRAMES = 160  # a 10-second video
FEATURE_SIZES = (32, 64)
BATCH = 32
INFERENCE = ((0.25, 4), (1.0, 2))  # (width, timed batches)
TOOL_FRAMES = 960  # 60 s at 16 fps
TARGET_REALTIME = 1.0
THREADS = (torch.get_num_threads(), 1)


@contextmanager
def _threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` torch intra-op threads."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _features(size: int, threads: int) -> str:
    """One row of table (a): flow and clip tensors of every window of a 10-s video."""
    frames = generate_footage(np.random.default_rng(0), n_frames=FEATURE_FRAMES, width=size, height=size, fps=FPS).frames
    began = time.perf_counter()
    flow = optical_flow(frames)
    flow_s = time.perf_counter() - began
    starts = range(FEATURE_FRAMES - clip_length(FPS) + 1)
    began = time.perf_counter()
    for s in starts:
        collate([clip_tensor(frames, flow, None, clip_frame_indices(s, FPS), channels=("rgb", "flow"))])
    clips_s = time.perf_counter() - began
    n = len(starts)
    return (
        f"| {size}×{size} | {threads} | {FEATURE_FRAMES} | {FEATURE_FRAMES / flow_s:.0f} | {n} | {n / clips_s:.0f} "
        f"| {n / (flow_s + clips_s):.0f} |"
    )


@torch.no_grad()
def _inference(width: float, n_batches: int, threads: int) -> str:
    """One row of table (b): clips/s of an RGB+flow+mask model on random 32×32 batches."""
    torch.manual_seed(0)
    model = CutModel(("rgb", "flow", "mask"), width=width).eval()
    batch = {
        "rgb": torch.rand(BATCH, 3, 16, 32, 32),
        "flow": torch.randn(BATCH, 2, 16, 32, 32),
        "labels": torch.randint(0, 81, (BATCH, 16, 32, 32)),
    }
    model(batch)  # warm-up
    began = time.perf_counter()
    for _ in range(n_batches):
        model(batch)
    seconds = time.perf_counter() - began
    params = sum(p.numel() for p in model.parameters()) / 1e6
    return f"| {width:g} | {threads} | {params:.2f} | {BATCH} | {n_batches * BATCH / seconds:.1f} | {1e3 * seconds / n_batches:.0f} |"


def _tool(folder: Path, threads: int) -> tuple[str, float]:
    """Table (c): ``suggest_cuts`` on a 60-s synthetic video; returns the row and the real-time factor."""
    footage = generate_footage(np.random.default_rng(0), n_frames=TOOL_FRAMES, width=64, height=64, fps=FPS)
    video = write_mp4(folder / "footage.mp4", footage.frames, FPS)
    torch.manual_seed(0)
    channels = ("rgb", "flow")
    nets = [CutModel(channels, width=0.25).eval() for _ in range(2)]
    models = CutModels(start=nets[0], end=nets[1], channels=channels, width=0.25, size=32, fps=FPS)
    result = suggest_cuts(video, models, progress=False)
    factor = result.realtime_factor
    verdict = "PASS" if factor >= TARGET_REALTIME else "FAIL"
    row = f"| {result.duration_s:.0f} s, {result.n_frames} frames | {threads} | {result.wall_s:.1f} | {factor:.2f}× | ≥ {TARGET_REALTIME:g}× | {verdict} |"
    return row, factor


def main() -> int:
    follow_thread_policy(0)
    features = [
        "| frames | threads | video frames | flow frames/s | windows | clip tensors clips/s | flow + tensors clips/s |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    inference = ["| width | threads | parameters (M) | batch | clips/s | ms/batch |", "|---:|---:|---:|---:|---:|---:|"]
    tool = ["| video | threads | wall s | real-time factor | target | verdict |", "|---|---:|---:|---:|---:|---|"]
    factors = []
    with tempfile.TemporaryDirectory() as tmp:
        for threads in THREADS:
            with _threads(threads):
                features += [_features(size, threads) for size in FEATURE_SIZES]
                inference += [_inference(width, n, threads) for width, n in INFERENCE]
                row, factor = _tool(Path(tmp), threads)
            tool.append(row)
            factors.append(factor)
    text = (
        "# Cut-suggestion benchmark (§6.6)\n\n"
        f"Default torch threads: {THREADS[0]}.\n\n"
        "## (a) Feature extraction, 16 fps, Farneback flow, RGB+flow clips of every window\n\n"
        + "\n".join(features)
        + "\n\n## (b) Inference, RGB+flow+mask input, 32×32, 16 frames\n\n"
        + "\n".join(inference)
        + "\n\n## (c) `suggest_cuts`, 60-s 16-fps 64×64 mp4, untrained RGB+flow width-0.25 model at 32×32\n\n"
        + "\n".join(tool)
        + "\n"
    )
    publish(text, "cuts")
    return 0 if factors[0] >= TARGET_REALTIME else 1


if __name__ == "__main__":
    raise SystemExit(main())
