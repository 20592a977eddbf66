"""Speed of the plane segmentation metrics (§2.4.4, §3.4.1) against the peers' references,
and of the 3D geometry metrics (§2.4.3).

Run ``python benchmarks/bench_plane_metrics.py``. Prints, and writes to
``benchmarks/results/plane_metrics.md``:

1. ``plane_segmentation_metrics`` (VOI + RI + SC from one contingency table) on 200k
   vertices with 40 GT and 60 predicted labels (label 0 included), median over repeats,
   against ``sklearn.metrics.rand_score`` + ``skimage.metrics.variation_of_information``
   (what PlanarRecon's evaluation calls) on the same data;
2. ``geometry_metrics`` on 100k vs 100k points, with the peers' 2 cm down-sampling and
   without.

Exit code 1 if ours takes more than 10 ms or differs from the references by more than 1e-9.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from results_file import follow_thread_policy, publish
from skimage.metrics import variation_of_information
from sklearn.metrics import rand_score

from semstruct.geometry.plane_voxels import voxel_down_sample
from semstruct.metrics.geometry import geometry_metrics
from semstruct.metrics.segmentation import plane_segmentation_metrics

SEED = 20250101
N_VERTICES = 200_000
N_GT_LABELS, N_PRED_LABELS = 40, 60
REPEATS, REF_REPEATS = 51, 5
N_POINTS = 100_000
MAX_MS = 10.0
MAX_ERROR = 1e-9


def timed(fn, *args, repeats: int, **kw):
    """(last value, median seconds) over ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn(*args, **kw)
        times.append(time.perf_counter() - start)
    return value, float(np.median(times))


def labelings(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """GT with 40 planes of unequal size; a prediction in which 80% of the vertices keep
    their GT plane, re-mapped onto 60 ids (so planes get split and merged), and the rest
    take a random id."""
    gt = rng.choice(N_GT_LABELS, N_VERTICES, p=rng.dirichlet(np.ones(N_GT_LABELS)))
    mapped = (gt * 3 + rng.integers(0, 2, N_VERTICES)) % N_PRED_LABELS
    pred = np.where(rng.random(N_VERTICES) < 0.8, mapped, rng.integers(0, N_PRED_LABELS, N_VERTICES))
    return gt, pred


def references(gt: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    return {"ri": rand_score(gt, pred), "voi": float(variation_of_information(gt, pred).sum())}


def main() -> int:
    follow_thread_policy()
    rng = np.random.default_rng(SEED)
    gt, pred = labelings(rng)
    ours, t_ours = timed(plane_segmentation_metrics, gt, pred, repeats=REPEATS)
    ref, t_ref = timed(references, gt, pred, repeats=REF_REPEATS)
    _, t_ri = timed(rand_score, gt, pred, repeats=REF_REPEATS)
    _, t_voi = timed(variation_of_information, gt, pred, repeats=REF_REPEATS)
    errors = {k: abs(ours[k] - ref[k]) for k in ref}

    surface = rng.uniform(0, 4, (N_POINTS, 3)) * [1, 1, 0]
    pred_pts = surface + rng.normal(0, 0.02, surface.shape)
    gt_pts = rng.uniform(0, 4, (N_POINTS, 3)) * [1, 1, 0]
    geo_ds, t_geo_ds = timed(geometry_metrics, pred_pts, gt_pts, repeats=5)
    geo_raw, t_geo_raw = timed(geometry_metrics, pred_pts, gt_pts, down_sample=None, repeats=5)

    n_ds = (len(voxel_down_sample(pred_pts, 0.02)), len(voxel_down_sample(gt_pts, 0.02)))

    ok = t_ours * 1e3 <= MAX_MS and max(errors.values()) <= MAX_ERROR
    lines = [
        "## Plane metrics benchmark",
        "",
        f"{N_VERTICES:,} vertices, {len(np.unique(gt))} GT x {len(np.unique(pred))} predicted labels; "
        f"median of {REPEATS} (ours) / {REF_REPEATS} (references) runs.",
        "",
        "| computation | median ms |",
        "|---|---:|",
        f"| semstruct plane_segmentation_metrics (VOI + RI + SC) | {1e3 * t_ours:.2f} |",
        f"| sklearn rand_score | {1e3 * t_ri:.2f} |",
        f"| skimage variation_of_information | {1e3 * t_voi:.2f} |",
        f"| sklearn + skimage together | {1e3 * t_ref:.2f} |",
        "",
        f"Speed-up over the references: {t_ref / t_ours:.1f}x. "
        f"|ours - ref|: RI {errors['ri']:.1e}, VOI {errors['voi']:.1e} "
        f"(RI {ours['ri']:.6f}, VOI {ours['voi']:.6f}, SC {ours['sc']:.6f}).",
        "",
        f"### geometry_metrics, {N_POINTS:,} vs {N_POINTS:,} points (median of 5)",
        "",
        "| down-sampling | median ms | points after down-sampling (pred, GT) | F-score |",
        "|---|---:|---:|---:|",
        f"| 2 cm voxels (peers' default) | {1e3 * t_geo_ds:.1f} | {n_ds[0]:,}, {n_ds[1]:,} | {geo_ds['fscore']:.4f} |",
        f"| none | {1e3 * t_geo_raw:.1f} | {N_POINTS:,}, {N_POINTS:,} | {geo_raw['fscore']:.4f} |",
        "",
        f"Result: {'PASS' if ok else 'FAIL'} (limit {MAX_MS:.0f} ms, tolerance {MAX_ERROR:g}).",
    ]
    text = "\n".join(lines) + "\n"
    publish(text, "plane_metrics")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
