"""Chapter 5 cost of a view's mask: the occupancy networks (Eqs. 5.1–5.2) against the promptable segmenter.

Run ``python benchmarks/bench_ea3d.py``; prints a table and writes ``benchmarks/results/ea3d.md``.
At the default profile's sizes (64×64 views, 24 samples per ray, the default
:class:`~semstruct.methods.ea3d.masks.OccupancyConfig` and :class:`~semstruct.methods.ea3d.segmenter.PartSegmenter`),
one thread: FLOPs (``torch.utils.flop_counter``; hash-grid gathers are not counted) and
wall time of one view's mask from each, the occupancy training step, and a DMTet
distillation step (2 DMTets, 4 views at 64×64).

Target (§5.4.3's point, 0.0012 vs 14 GFLOPs): a view's mask from the occupancy networks
costs fewer FLOPs than one segmenter pass; PASS/FAIL, exit 1 on FAIL.
"""

from __future__ import annotations

import sys

import numpy as np
import torch
from results_file import follow_thread_policy, publish

from semstruct.methods.ea3d.distill import DistillSettings, DistillTargets, distill_dmtets, init_dmtet
from semstruct.methods.ea3d.evaluation import mask_cost
from semstruct.methods.ea3d.masks import OccupancyConfig, OccupancyNetwork
from semstruct.methods.ea3d.segmenter import PartSegmenter
from semstruct.nn.dmtet import DMTetConfig
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics

SIZE, SAMPLES = 64, 24


def main() -> int:
    follow_thread_policy(1)
    torch.manual_seed(0)
    K = default_intrinsics(SIZE, SIZE)
    cost = mask_cost(OccupancyNetwork(OccupancyConfig(seed=0)), PartSegmenter(), SIZE, SAMPLES, repeats=5)
    occ_flops, seg_flops = (cost.loc[row, "GFLOPs per view"] * 1e9 for row in ("occupancy network", "segmenter"))
    occ_ms, seg_ms = cost["ms per view"]

    box = lambda x: (x.abs() < 0.4).all(dim=-1).float()  # noqa: E731
    dmtets = [init_dmtet(box, DMTetConfig(grid_resolution=24, seed=k), "mask", iterations=50)[0] for k in range(2)]
    poses = np.stack([orbit_pose(a, 20.0) for a in np.linspace(0, 360, 8, endpoint=False)])
    targets = DistillTargets(poses, K, torch.rand(8, 3, SIZE, SIZE), torch.rand(2, 8, SIZE, SIZE))
    history = distill_dmtets(dmtets, targets, DistillSettings(iterations=6, views_per_step=4, seed=0), progress=False)
    distill_ms = 1e3 * float(np.median(np.diff(history["elapsed"].to_numpy())))

    lines = [
        "| quantity | value |", "|---|---:|",
        f"| occupancy network GFLOPs per view ({SIZE}×{SIZE}, {SAMPLES} samples) | {occ_flops / 1e9:.4f} |",
        f"| segmenter GFLOPs per view | {seg_flops / 1e9:.4f} |",
        f"| occupancy network ms per view | {occ_ms:.1f} |",
        f"| segmenter ms per view | {seg_ms:.1f} |",
        f"| DMTet distillation step ms (2 DMTets × 4 views, grid 24) | {distill_ms:.0f} |",
    ]
    verdict = "PASS" if occ_flops < seg_flops else "FAIL"
    lines += ["", f"occupancy {occ_flops / 1e9:.4f} vs segmenter {seg_flops / 1e9:.4f} GFLOPs per view (target: fewer) → {verdict}"]
    publish("\n".join(lines), "ea3d")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
