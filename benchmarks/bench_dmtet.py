"""Chapter 5 speeds: DMTet mesh extraction (§5.3.2, Eq. 5.10), forward and forward + backward, on one thread.

Run ``python benchmarks/bench_dmtet.py``; prints a table and writes
``benchmarks/results/dmtet.md``. For grid resolutions 16, 24 and 32 a default
:class:`~semstruct.nn.dmtet.DMTet` is initialised to a sphere of radius 0.5
(:func:`~semstruct.nn.dmtet.sphere_init`, 100 iterations), then timed (median of 7):
:func:`~semstruct.nn.dmtet.marching_tetrahedra` alone on the network's SDF and
deformed grid, ``DMTet.mesh()`` (networks + marching) forward, and ``DMTet.mesh()``
forward + backward through a loss on the mesh vertices, as one step of distillation
(Eq. 5.15) would need.

Target: ``DMTet.mesh()`` forward + backward at resolution 24 under 150 ms; PASS/FAIL,
exit 1 on FAIL.
"""

from __future__ import annotations

import sys

import torch
from results_file import follow_thread_policy, median_seconds, publish

from semstruct.nn.dmtet import DMTet, DMTetConfig, marching_tetrahedra, sphere_init

RESOLUTIONS = (16, 24, 32)
TARGET_RESOLUTION, TARGET_MS = 24, 150.0



def main() -> int:
    follow_thread_policy(1)
    lines = [
        "| resolution | grid vertices | tets | mesh vertices | faces | marching fwd ms | mesh() fwd ms | mesh() fwd + bwd ms |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    target_ms = float("nan")
    for resolution in RESOLUTIONS:
        dmtet = DMTet(DMTetConfig(grid_resolution=resolution, seed=0))
        sphere_init(dmtet, 0.5, iterations=100)
        with torch.no_grad():
            sdf, offsets = dmtet.sdf_and_deformation()
            deformed = dmtet.grid_vertices + offsets
        verts, faces = marching_tetrahedra(deformed, dmtet.grid_tets, sdf)

        def step():
            dmtet.zero_grad(set_to_none=True)
            mesh_verts, _ = dmtet.mesh()
            (mesh_verts.norm(dim=1) - 0.4).square().mean().backward()

        marching = median_seconds(lambda: marching_tetrahedra(deformed, dmtet.grid_tets, sdf), 7)
        forward = median_seconds(dmtet.mesh, 7)
        backward = median_seconds(step, 7)
        if resolution == TARGET_RESOLUTION:
            target_ms = 1e3 * backward
        lines.append(
            f"| {resolution} | {len(dmtet.grid_vertices)} | {len(dmtet.grid_tets)} | {len(verts)} | {len(faces)} "
            f"| {1e3 * marching:.1f} | {1e3 * forward:.1f} | {1e3 * backward:.1f} |"
        )
    verdict = "PASS" if target_ms < TARGET_MS else "FAIL"
    lines.append("")
    lines.append(
        f"mesh() forward + backward at resolution {TARGET_RESOLUTION}: {target_ms:.0f} ms (target: under {TARGET_MS:.0f} ms, one thread) → {verdict}"
    )
    publish("\n".join(lines), "dmtet")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
