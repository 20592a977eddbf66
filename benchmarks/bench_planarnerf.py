"""PlanarNeRF cost per iteration, by part (Table 3.1's time column and its footnotes), and tracking cost.

Run ``python benchmarks/bench_planarnerf.py``; prints a table and writes
``benchmarks/results/planarnerf.md``. One Chapter 2 validation-style room (36 keyframes of
80×60, the default profile's data) runs PlanarNeRF-SS and -S at the chapter's default
settings (768 rays, 16 + 11 samples per ray, 5 iterations per frame) on one thread. The
table gives the median ms per iteration of SDF + colour learning, of plane label
generation (fitter + memory bank in SS, the class map in S) and of the plane MLP, rays per
second, and the share of plane label generation + plane learning in an iteration; then the
ms per frame of Co-SLAM tracking (20 steps of 512 rays) on a continuous walkthrough.

Target: the plane part stays at most the dissertation's share, 148 of 328 ms (45 %) per
PlanarNeRF-SS iteration (footnotes ∤ and ⋆ of Table 3.1); the script prints PASS/FAIL and
exits with 1 on FAIL.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np
from results_file import follow_thread_policy, publish

from semstruct.data.synth.plane_fragments import fragment_views, make_fragment_set
from semstruct.data.synth.plane_views import random_room_views
from semstruct.chapters.ch3_planarnerf import Ch3PlanarnerfParams, online_settings, tracking_settings
from semstruct.methods.planarnerf.online import run_online
from semstruct.types.fragments import FragmentSettings

TARGET_SHARE = 148 / 328
# The chapter's run, with every frame trained alike (no longer first frame) and 32 plane classes, as this benchmark was sized.
SETTINGS = replace(online_settings(Ch3PlanarnerfParams()), first_frame_iterations=None, n_planes=32)


def main() -> int:
    follow_thread_policy(1)
    views = fragment_views(make_fragment_set(1, 1, FragmentSettings(), desc="room")[0])
    lines = ["| mode | SDF + colour ms | labels ms | plane MLP ms | total ms / it | rays / s | plane share |", "|---|---:|---:|---:|---:|---:|---:|"]
    shares = {}
    for name, labels in (("PlanarNeRF-SS", "self_supervised"), ("PlanarNeRF-S", "supervised")):
        h = run_online(views, replace(SETTINGS, labels=labels), progress=False).history.iloc[SETTINGS.iterations_per_frame :]
        geometry, label_ms, mlp = (float(np.median(h[c])) for c in ("time_geometry_ms", "time_labels_ms", "time_plane_mlp_ms"))
        total = float(np.median(h.time_geometry_ms + h.time_plane_ms))
        shares[name] = float(np.median(h.time_plane_ms / (h.time_geometry_ms + h.time_plane_ms)))
        lines.append(f"| {name} | {geometry:.1f} | {label_ms:.1f} | {mlp:.1f} | {total:.1f} | {1000 * SETTINGS.rays / total:.0f} | {shares[name]:.0%} |")
    walk = random_room_views(np.random.default_rng(5), 12, 80, 60)
    tracker = tracking_settings(Ch3PlanarnerfParams())
    tracked = run_online(walk, replace(SETTINGS, tracking=tracker, first_frame_iterations=20), progress=False)
    lines += ["", f"tracking: {np.median(tracked.tracking_ms[1:]):.0f} ms per frame ({tracker.iterations} steps of {tracker.rays} rays)"]
    verdict = "PASS" if shares["PlanarNeRF-SS"] <= TARGET_SHARE else "FAIL"
    lines.append(f"PlanarNeRF-SS plane share of an iteration: {shares['PlanarNeRF-SS']:.0%} (target ≤ {TARGET_SHARE:.0%}) → {verdict}")
    publish("\n".join(lines), "planarnerf")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
