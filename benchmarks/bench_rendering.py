"""Ray-cast RGB-D rendering speed on procedural rooms (frames per second at 320×240 and 640×480).

Run ``python benchmarks/bench_rendering.py``; prints a table and writes
``benchmarks/results/rendering.md``. The walkthroughs of §7.1 (and Chapters 2 and 3) are
rendered with this code, so it bounds how much data a profile can afford.
"""

from __future__ import annotations

import time

import numpy as np
from results_file import follow_thread_policy, publish

from semstruct.data.synth.rooms import random_room
from semstruct.data.synth.trajectories import walkthrough
from semstruct.render.raycast import default_intrinsics, render_rgbd

N_ROOMS = 3
FRAMES = 10
SIZES = ((320, 240), (640, 480))


def main() -> int:
    follow_thread_policy()
    rng = np.random.default_rng(0)
    rows = ["| resolution | rooms | faces (mean) | frames/s | ms/frame |", "|---|---:|---:|---:|---:|"]
    rooms = [random_room(rng) for _ in range(N_ROOMS)]
    paths = [walkthrough(room, rng, FRAMES) for room in rooms]
    for width, height in SIZES:
        K = default_intrinsics(width, height)
        for room, poses in zip(rooms, paths):
            render_rgbd(room, K, poses[0], width, height)  # build the ray-casting structure once
        start = time.perf_counter()
        for room, poses in zip(rooms, paths):
            for pose in poses:
                render_rgbd(room, K, pose, width, height)
        seconds = (time.perf_counter() - start) / (N_ROOMS * FRAMES)
        faces = np.mean([len(r.mesh.faces) for r in rooms])
        rows.append(f"| {width}×{height} | {N_ROOMS} | {faces:.0f} | {1 / seconds:.1f} | {1e3 * seconds:.1f} |")
    text = "# Rendering benchmark\n\n" + "\n".join(rows) + "\n"
    publish(text, "rendering")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
