"""The lightweight plane fitter f_Θ (Eq. (3.6), §3.3.4) against repeated pyransac3d.

Run ``python benchmarks/bench_plane_fitting.py``. On ``N_FRAMES`` synthetic depth frames
of ``N_POINTS`` pixels each (a box room with a cabinet, seen from a random pose inside
it: partial walls, 5 mm depth noise, 10 % flying-pixel outliers, GT normals with 5°
noise) it times

* ``lightweight_plane_fit`` with PlanarNeRF's Θ (§3.4.4), and
* pyransac3d used as a user would for several planes: ``Plane().fit(points, thresh,
  maxIteration)``, remove the inliers, repeat until fewer than ``MIN_POINTS`` inliers;
  same distance threshold ε, at ``maxIteration`` = 1000 (pyransac3d's default and
  PlanarRecon's seq-RANSAC ``ransac_iter``: the gated, comparable budget), 100, and our
  own mean number of candidates per extraction (counted; informational rows),

and scores VOI (bits, lower is better) and segmentation covering SC (higher is better)
against the GT plane ids with :func:`semstruct.metrics.segmentation.
plane_segmentation_metrics`. Prints a table and writes
``benchmarks/results/plane_fitting.md``.

Exit code 1 unless ours is >= 5x faster than pyransac3d at ``GATED_ITERATIONS`` (total
time over the frames, best of ``REPEATS``) with mean VOI <= and mean SC >= its values.
The other rows show how the gap narrows at smaller pyransac3d budgets (whose quality
does not reach ours at any budget).
"""

from __future__ import annotations

import random
import sys
import time

import numpy as np
import pyransac3d
from results_file import follow_thread_policy, publish

from semstruct.methods.planarnerf import plane_fitting
from semstruct.chapters.ch3_planarnerf import Ch3PlanarnerfParams, fitter_params
from semstruct.methods.planarnerf.plane_fitting import lightweight_plane_fit
from semstruct.metrics.segmentation import plane_segmentation_metrics

SEED = 20240307
N_FRAMES = 20
N_POINTS = 768
DEPTH_NOISE = 0.005
OUTLIER_FRAC = 0.1
NORMAL_NOISE_DEG = 5.0
MIN_POINTS = 20
PYRANSAC_ITERATIONS = (1000, 100)
GATED_ITERATIONS = 1000
REPEATS = 3
MIN_SPEEDUP = 5.0


def _boxes(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Room extent (3,), cabinet min corner (3,) and max corner (3,); Z up, metres."""
    room = np.array([rng.uniform(3.5, 6.0), rng.uniform(3.5, 6.0), rng.uniform(2.6, 3.2)])
    size = np.array([rng.uniform(0.8, 1.6), rng.uniform(0.5, 1.0), rng.uniform(0.7, 1.3)])
    lo = np.r_[rng.uniform(0.2, room[0] - size[0] - 0.2), 0.0, 0.0]
    return room, lo, lo + size


def synthetic_frame(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One partial view: points (N, 3), normals (N, 3), GT plane ids (N,) (0 = outlier).

    Pixels are random rays of a 60° x 47° camera at a random pose inside the room;
    each ray hits the nearest of the room's six inner faces (ids 1-6) and the cabinet's
    five visible faces (ids 7-11) standing against the y = 0 wall.
    """
    room, lo, hi = _boxes(rng)
    origin = np.array([rng.uniform(0.8, room[0] - 0.8), rng.uniform(hi[1] + 1.0, room[1] - 0.5), rng.uniform(1.2, 1.8)])
    yaw = rng.uniform(-np.pi, 0.0)  # mostly facing the cabinet wall
    pitch = rng.uniform(-0.6, -0.15)
    fwd = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    uv = rng.uniform(-1, 1, (N_POINTS, 2)) * np.tan(np.radians([30.0, 23.5]))
    rays = fwd + uv[:, :1] * right + uv[:, 1:] * up
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)

    with np.errstate(divide="ignore", invalid="ignore"):
        # Room from inside: the exit distance along each axis.
        t_axes = np.where(rays > 0, (room - origin) / rays, -origin / rays)
        t_room = t_axes.min(axis=1)
        axis_room = t_axes.argmin(axis=1)
        face_room = 1 + 2 * axis_room + (rays[np.arange(N_POINTS), axis_room] > 0)
        # Cabinet from outside: slab entry distance and the axis it enters through.
        t1, t2 = (lo - origin) / rays, (hi - origin) / rays
        t_near, t_far = np.minimum(t1, t2), np.maximum(t1, t2)
    t_enter, t_exit = t_near.max(axis=1), t_far.min(axis=1)
    axis_cab = t_near.argmax(axis=1)
    hits_cab = (t_enter <= t_exit) & (t_enter > 0)
    face_cab = 7 + 2 * axis_cab + (rays[np.arange(N_POINTS), axis_cab] < 0)
    depth = np.where(hits_cab, t_enter, t_room)
    labels = np.where(hits_cab, face_cab, face_room)
    axis = np.where(hits_cab, axis_cab, axis_room)
    labels = np.unique(labels, return_inverse=True)[1] + 1  # ids 1..K of visible faces

    normals = np.eye(3)[axis] * -np.sign(rays[np.arange(N_POINTS), axis])[:, None]
    depth = depth + rng.normal(0, DEPTH_NOISE, N_POINTS)
    # Flying pixels: a random depth along the ray and a random normal.
    out = rng.random(N_POINTS) < OUTLIER_FRAC
    depth[out] *= rng.uniform(0.2, 0.95, out.sum())
    normals[out] = rng.normal(size=(out.sum(), 3))
    labels[out] = 0
    normals = normals + rng.normal(0, np.radians(NORMAL_NOISE_DEG) / np.sqrt(2), normals.shape)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return origin + depth[:, None] * rays, normals, labels


def repeated_pyransac3d(points: np.ndarray, thresh: float, max_iteration: int, seed: int) -> np.ndarray:
    """Plane ids (N,) from pyransac3d: fit, remove the inliers, repeat."""
    random.seed(seed)  # pyransac3d samples with the stdlib's global generator
    labels = np.zeros(len(points), dtype=np.int64)
    remaining = np.arange(len(points))
    while len(remaining) >= MIN_POINTS:
        inliers = np.asarray(pyransac3d.Plane().fit(points[remaining], thresh, max_iteration).inliers, dtype=int)
        if len(inliers) < MIN_POINTS:
            break
        labels[remaining[inliers]] = labels.max() + 1
        remaining = np.delete(remaining, inliers)
    return labels


def count_candidates(frames, params) -> tuple[int, int]:
    """Total candidates drawn by our fitter and planes found, over all frames."""
    drawn = 0
    original = plane_fitting._Detector.candidates

    def counting(self, free_idx):
        nonlocal drawn
        drawn += plane_fitting._BATCH
        return original(self, free_idx)

    plane_fitting._Detector.candidates = counting
    try:
        n_planes = sum(len(lightweight_plane_fit(p, n, i, params)[0]) for i, (p, n, _) in enumerate(frames))
    finally:
        plane_fitting._Detector.candidates = original
    return drawn, n_planes


def run_method(frames, fit) -> tuple[float, list[dict[str, float]]]:
    """Best-of-REPEATS total seconds over the frames, and the metrics of each frame."""
    best = np.inf
    for _ in range(REPEATS):
        start = time.perf_counter()
        preds = [fit(i, p, n) for i, (p, n, _) in enumerate(frames)]
        best = min(best, time.perf_counter() - start)
    return best, [plane_segmentation_metrics(gt, pred) for (_, _, gt), pred in zip(frames, preds)]


def main() -> int:
    follow_thread_policy()
    rng = np.random.default_rng(SEED)
    frames = [synthetic_frame(rng) for _ in range(N_FRAMES)]
    params = fitter_params(Ch3PlanarnerfParams())
    drawn, n_planes = count_candidates(frames, params)
    gt_planes = sum(len(np.unique(gt[gt > 0])) for _, _, gt in frames)

    per_plane = round(drawn / max(n_planes, 1))
    rows = []
    ours_time, ours_metrics = run_method(frames, lambda i, p, n: lightweight_plane_fit(p, n, SEED + i, params)[1])
    rows.append(("lightweight_plane_fit (ours, Θ of §3.4.4)", None, ours_time, ours_metrics))
    for iters in (*PYRANSAC_ITERATIONS, per_plane):
        t, m = run_method(frames, lambda i, p, n, iters=iters: repeated_pyransac3d(p, params.epsilon, iters, SEED + i))
        rows.append((f"pyransac3d Plane().fit repeated, maxIteration={iters}", iters, t, m))

    mean = {k: np.mean([x[k] for x in ours_metrics]) for k in ("voi", "sc", "ri")}
    ok = False
    lines = [
        "# Plane fitting: f_Θ (Eq. (3.6)) vs repeated pyransac3d",
        "",
        f"{N_FRAMES} synthetic partial views of a box room with a cabinet, {N_POINTS} points each, "
        f"{DEPTH_NOISE * 1e3:.0f} mm depth noise, {OUTLIER_FRAC:.0%} outliers, normals with "
        f"{NORMAL_NOISE_DEG:.0f}° noise; {gt_planes} visible GT planes in all. Distance threshold "
        f"ε = {params.epsilon} m for both; pyransac3d stops below {MIN_POINTS} inliers. "
        f"Ours drew {drawn} candidates for {n_planes} planes "
        f"({per_plane} per plane, incl. the final unsuccessful search). "
        f"Time: total over the frames, best of {REPEATS}.",
        "",
        "| method | ms / frame | speed-up of ours | VOI (bits) ↓ | SC ↑ | RI ↑ |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, iters, t, m in rows:
        voi, sc, ri = (np.mean([x[k] for x in m]) for k in ("voi", "sc", "ri"))
        lines.append(f"| {name} | {t / N_FRAMES * 1e3:.2f} | {t / ours_time:.1f}x | {voi:.3f} | {sc:.3f} | {ri:.3f} |")
        if iters == GATED_ITERATIONS:
            ok = t / ours_time >= MIN_SPEEDUP and mean["voi"] <= voi and mean["sc"] >= sc
    lines += [
        "",
        f"Pass (>= {MIN_SPEEDUP:.0f}x faster than maxIteration={GATED_ITERATIONS} at <= VOI and >= SC): {ok}",
    ]
    text = "\n".join(lines) + "\n"
    publish(text, "plane_fitting")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
