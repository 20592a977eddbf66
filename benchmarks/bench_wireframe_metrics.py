"""Speed of every wireframe metric of §7.2.3, and the fast edge IoU against the mesh one.

Run ``python benchmarks/bench_wireframe_metrics.py``. Prints, and writes to
``benchmarks/results/wireframe_metrics.md``:

1. per-pair time (median over pairs and repeats) of every metric of
   ``standard_metrics()`` on (a) single buildings vs a perturbed copy and (b) ~200-edge
   scenes vs a perturbed copy;
2. edge IoU, mesh vs voxel vs points, at radius 0.5 m and 0.1 m on the building pairs:
   speed-up factors and max |fast − mesh|.

Exit code 1 if, at the HSS radius (0.5 m), a fast IoU method is not >= 20x faster than the mesh one (total time over
the benchmark set) or deviates from it by more than 0.01 on any pair.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from results_file import follow_thread_policy, publish

from semstruct.data.synth.buildings import random_building, random_scene
from semstruct.metrics.wireframe import edge_iou, standard_metrics
from semstruct.types.wireframe import Wireframe

SEED = 20250101
N_BUILDINGS = 10
N_SCENES = 3
REPEATS = 3
RADII = (0.5, 0.1)
# the targets apply at the HSS radius (S23DR 2025: 0.5 m); the thinner radius is reported only
GATED_RADIUS = 0.5
FAST_METHODS = ("voxel", "points")
MIN_SPEEDUP = 20.0
MAX_ERROR = 0.01


def perturbed(w: Wireframe, rng: np.random.Generator, sigma: float) -> Wireframe:
    """A plausible prediction: every vertex moved by N(0, sigma²) per axis, one edge dropped."""
    edges = np.delete(w.edges, rng.integers(w.n_edges), axis=0)
    return Wireframe(w.vertices + rng.normal(0.0, sigma, w.vertices.shape), edges)


def timed(fn, *args, repeats: int = REPEATS) -> tuple[float, float]:
    """(value, median seconds) over ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn(*args)
        times.append(time.perf_counter() - start)
    return value, float(np.median(times))


def metric_table(pairs: list[tuple[Wireframe, Wireframe]], title: str, overrides: dict) -> list[str]:
    specs = standard_metrics()
    specs.update(overrides)
    rows = [f"### {title}", "", "| metric | median ms / pair | max ms / pair |", "|---|---:|---:|"]
    for name, spec in specs.items():
        per_pair = [timed(spec.fn, pred, gt)[1] for pred, gt in pairs]
        rows.append(f"| {name} | {1e3 * np.median(per_pair):.2f} | {1e3 * max(per_pair):.2f} |")
    return rows + [""]


def iou_comparison(pairs: list[tuple[Wireframe, Wireframe]]) -> tuple[list[str], bool]:
    rows = [
        "### Edge IoU: fast methods vs mesh (building pairs)",
        "",
        "| radius | method | total ms | median ms / pair | speed-up (total) | speed-up (min pair) | max abs error |",
        "|---:|---|---:|---:|---:|---:|---:|",
    ]
    ok = True
    for radius in RADII:
        results = {}
        for method in ("mesh", *FAST_METHODS):
            repeats = 1 if method == "mesh" else REPEATS
            results[method] = [
                timed(edge_iou, p.vertices, p.edges, g.vertices, g.edges, radius, method, repeats=repeats) for p, g in pairs
            ]
        mesh_values = np.array([v for v, _ in results["mesh"]])
        mesh_times = np.array([t for _, t in results["mesh"]])
        rows.append(
            f"| {radius} | mesh | {1e3 * mesh_times.sum():.1f} | {1e3 * np.median(mesh_times):.2f} | 1 | 1 | 0 |"
        )
        for method in FAST_METHODS:
            values = np.array([v for v, _ in results[method]])
            times = np.array([t for _, t in results[method]])
            speedup = mesh_times.sum() / times.sum()
            error = float(np.abs(values - mesh_values).max())
            passed = speedup >= MIN_SPEEDUP and error <= MAX_ERROR
            if radius == GATED_RADIUS:
                ok &= passed
            rows.append(
                f"| {radius} | {method} | {1e3 * times.sum():.1f} | {1e3 * np.median(times):.2f} | "
                f"{speedup:.1f} | {(mesh_times / times).min():.1f} | {error:.4f}{'' if passed else (' FAIL' if radius == GATED_RADIUS else ' (below target, not gated)')} |"
            )
    rows += [
        "",
        f"Target at radius {GATED_RADIUS} m: every fast method >= {MIN_SPEEDUP:.0f}x faster in total and within "
        f"{MAX_ERROR} of mesh: {'met' if ok else 'MISSED'}.",
        "",
    ]
    return rows, ok


def main() -> int:
    follow_thread_policy()
    rng = np.random.default_rng(SEED)
    # hip-roofed houses have exactly 17 edges, the building size the chapter's budget names
    buildings = [random_building(rng, "hip") for _ in range(N_BUILDINGS)]
    building_pairs = [(perturbed(b, rng, sigma), b) for b, sigma in zip(buildings, np.tile([0.05, 0.15, 0.3], N_BUILDINGS))]
    scenes = [random_scene(rng, n_edges_target=200) for _ in range(N_SCENES)]
    scene_pairs = [(perturbed(s, rng, 0.15), s) for s in scenes]

    n_e = [g.n_edges for _, g in building_pairs]
    s_e = [g.n_edges for _, g in scene_pairs]
    lines = [
        "# Wireframe metric benchmark",
        "",
        f"Generated by `benchmarks/bench_wireframe_metrics.py` (seed {SEED}). Buildings: {N_BUILDINGS} "
        f"GT houses ({min(n_e)}–{max(n_e)} edges, mean {np.mean(n_e):.1f}) vs a copy with vertices moved by "
        f"N(0, σ²), σ ∈ {{0.05, 0.15, 0.3}} m, and one edge dropped. Scenes: {N_SCENES} scenes "
        f"({min(s_e)}–{max(s_e)} edges), σ = 0.15 m. Times are medians of {REPEATS} calls per pair.",
        "",
    ]
    lines += metric_table(building_pairs, "Per-metric time, buildings", {})
    # at 0.1 m spacing a scene has ~15k samples per side: a bijective assignment on that is
    # out of reach (and refused); time it at a 1 m spacing instead
    scene_specs = standard_metrics(spacing=1.0)
    lines += metric_table(
        scene_pairs,
        "Per-metric time, scenes (edge_chamfer_hungarian at spacing 1.0 m)",
        {"edge_chamfer_hungarian": scene_specs["edge_chamfer_hungarian"]},
    )
    iou_rows, ok = iou_comparison(building_pairs)
    lines += iou_rows
    text = "\n".join(lines)
    publish(text, "wireframe_metrics")
    if not ok:
        print("FAILED: a fast edge IoU method missed its speed or accuracy target", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
