"""Speed of the pure-torch CPU rasterizer (:mod:`semstruct.render.soft_raster`) at the size §5.3.2's distillation uses.

Run ``python benchmarks/bench_soft_raster.py``; prints a table and writes
``benchmarks/results/soft_raster.md``. Meshes are unit icospheres
(``trimesh.creation.icosphere``, 1,280 and 5,120 faces) with per-vertex RGB, seen by 4
orbit cameras (``orbit_pose``, elevation 20°, the default distance) at 64×64 with the
default ``σ``, one thread. Reported: pixels covered per view, images/s
of a forward pass without autograd (rendering) and of forward + backward of an image and
silhouette loss with respect to vertex positions and colours (a distillation step);
median of 7 batches.

Target: ≥ 20 images/s forward + backward for the 5,120-face mesh (nvdiffrast's job in
threestudio, on a GPU); PASS/FAIL, exit 1 on FAIL.
"""

from __future__ import annotations

import sys

import numpy as np
import torch
import trimesh

from results_file import follow_thread_policy, median_seconds, publish
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics
from semstruct.render.soft_raster import DEFAULT_SIGMA, rasterize

BATCH, SIZE, REPEATS, TARGET = 4, 64, 7, 20.0



def main() -> int:
    follow_thread_policy(1)
    K = default_intrinsics(SIZE, SIZE)
    poses = np.stack([orbit_pose(a, 20.0) for a in np.linspace(0, 360, BATCH, endpoint=False)])
    lines = [
        "| mesh | faces | covered pixels / view | forward images/s | forward + backward images/s |",
        "|---|---:|---:|---:|---:|",
    ]
    rates = {}
    for subdivisions in (3, 4):
        sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
        verts = torch.tensor(sphere.vertices, dtype=torch.float32, requires_grad=True)
        faces = torch.tensor(sphere.faces)
        colors = torch.tensor(sphere.vertices * 0.5 + 0.5, dtype=torch.float32, requires_grad=True)
        with torch.no_grad():
            covered = (rasterize(verts, faces, colors, poses, K, SIZE, SIZE).face_ids >= 0).sum().item() / BATCH

        def forward():
            with torch.no_grad():
                rasterize(verts, faces, colors, poses, K, SIZE, SIZE)

        def step():
            out = rasterize(verts, faces, colors, poses, K, SIZE, SIZE)
            (out.image.square().mean() + out.alpha.mean()).backward()

        fwd = BATCH / median_seconds(forward, REPEATS)
        both = BATCH / median_seconds(step, REPEATS)
        rates[len(faces)] = both
        lines.append(f"| icosphere({subdivisions}) | {len(faces)} | {covered:.0f} | {fwd:.0f} | {both:.0f} |")
    verdict = "PASS" if rates[5120] >= TARGET else "FAIL"
    lines.append("")
    lines.append(
        f"batch {BATCH}, {SIZE}×{SIZE}, σ = {DEFAULT_SIGMA} px², one thread; 5,120 faces forward + backward "
        f"{rates[5120]:.1f} images/s (target: ≥ {TARGET:.0f}) → {verdict}"
    )
    publish("\n".join(lines), "soft_raster")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
