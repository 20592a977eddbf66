"""Time and peak memory per keyframe of every Chapter 2 method (the last two columns of Table 2.1).

Run ``python benchmarks/bench_uniplane.py``; prints a table and writes
``benchmarks/results/uniplane.md``. The networks are the chapter's trained ones when
``reports/ch2_uniplane/models/`` holds them (after ``dvc repro``), else untrained ones at
the default profile's sizes (80×60 images, 16 cm voxels, 48 queries); the weights matter
through how many voxels pass the occupancy threshold and how many planes the queries keep.
Each method runs on three rooms of four fragments; the table gives the median time per keyframe and the largest peak of
resident memory above the start (:mod:`semstruct.core.resource_usage`).

Target: UniPlane (query detection + tracking) within 2× the PlanarRecon-style pipeline's
time per keyframe, as in Table 2.1 (44 vs 40 ms); the script prints PASS/FAIL and exits
with 1 on FAIL.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from results_file import follow_thread_policy, publish

from semstruct.chapters.ch2_uniplane import Ch2UniplaneParams, inference_settings, uniplane_config
from semstruct.core.resource_usage import measure
from semstruct.data.synth.plane_fragments import make_fragment_set
from semstruct.methods.uniplane import UniPlaneNet
from semstruct.methods.uniplane.artifacts import load_uniplane_net
from semstruct.methods.uniplane.comparison import METHODS, ChapterModels, reconstruct
from semstruct.types.fragments import FragmentSettings

TARGET_RATIO = 2.0


CHAPTER = Ch2UniplaneParams()  # the default profile's sizes and thresholds
MODELS = Path(__file__).resolve().parents[1] / "reports" / "ch2_uniplane" / "models"
VARIANTS = {"planarrecon": (False, False), "planarrecon_std": (False, True), "uniplane_nostd": (True, False), "uniplane": (True, True)}


def _network(name: str) -> UniPlaneNet:
    """The chapter's trained network ``name`` if it exists, else an untrained one of the default size."""
    path = MODELS / f"{name}.pt"
    if path.exists():
        return load_uniplane_net(path)
    queries, std = VARIANTS[name]
    return UniPlaneNet(replace(uniplane_config(CHAPTER), use_queries=queries, use_std=std)).eval()


def main() -> int:
    follow_thread_policy()
    torch.manual_seed(0)
    rooms = make_fragment_set(0, 3, FragmentSettings(), desc="rooms")
    models = ChapterModels(*(_network(name) for name in ("planarrecon", "planarrecon_std", "uniplane_nostd", "uniplane")))
    settings = inference_settings(CHAPTER)
    rows = []
    for method in METHODS:
        times, peaks = [], []
        for room in rooms:
            with measure() as usage:
                reconstruct(method, room, models, settings)
            times.append(1000 * usage.seconds / sum(len(f.frame_ids) for f in room.fragments))
            peaks.append(usage.peak_bytes / 2**20)
        rows.append((method, float(np.median(times)), float(np.max(peaks))))
    trained = all((MODELS / f"{name}.pt").exists() for name in VARIANTS)
    lines = [f"networks: {'trained (reports/ch2_uniplane/models)' if trained else 'untrained, default size'}", ""]
    lines += ["| method | ms / keyframe (median) | peak MB |", "|---|---:|---:|"]
    lines += [f"| {m} | {t:.1f} | {p:.1f} |" for m, t, p in rows]
    times = {m: t for m, t, _ in rows}
    ratio = times["UniPlane"] / times["PlanarRecon"]
    verdict = "PASS" if ratio <= TARGET_RATIO else "FAIL"
    lines.append("")
    lines.append(f"UniPlane / PlanarRecon time per keyframe: {ratio:.2f} (target ≤ {TARGET_RATIO}) → {verdict}")
    publish("\n".join(lines), "uniplane")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
