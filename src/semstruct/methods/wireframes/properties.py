"""The metric "unit tests" of §7.2.2, run as an experiment over many random buildings.

Every metric is turned into a dissimilarity ``d(a, b)`` (``a`` the prediction, ``b`` the
reference): lower-is-better metrics as they are, higher-is-better scores in [0, 1] as
``1 − score``. Each property test below takes one random building ``x`` and returns
whether ``d`` behaved as the property asks, with the numbers it compared:

* identity of indiscernibles: d(x, x) = 0;
* symmetry: d(x, y) = d(y, x) for another building y; near symmetry for y a slightly noisy x;
* triangle inequality d(x, z) ≤ d(x, y) + d(y, z) for three random buildings (randother),
  for y, z successive noisy copies of x (add_noise), and for y, z = x minus one, two
  vertices (del1_del2);
* monotonicity: d(x_k, x) does not decrease as vertices are deleted one by one, as edges
  are deleted one by one, and as wrong edges are added one by one (with the text's example:
  adding E1 and E2 together scores no better than adding either alone);
* smoothness: moving one vertex in equal small increments changes d by increments whose
  standard deviation is at most their mean (a step function fails, so does a metric that
  does not react at all).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from semstruct.core.progress import tqdm

from semstruct.data.synth.buildings import random_building
from semstruct.data.synth.corruptions import add_wrong_edges, delete_vertex, move_vertices
from semstruct.metrics.wireframe import MetricSpec
from semstruct.types.wireframe import Wireframe

PROPERTIES = (
    "identity_of_indiscernibles",
    "symmetry",
    "near_symmetry",
    "triangle_inequality_randother",
    "triangle_inequality_add_noise",
    "triangle_inequality_del1_del2",
    "monotonic_when_deleting_verts",
    "monotonic_when_deleting_edges",
    "monotonic_when_adding_wrong_edges",
    "smoothness",
)

ABS_TOL = 1e-9
REL_TOL = 1e-6
NEAR_SYMMETRY_TOL = 0.1  # relative gap allowed between d(x, y) and d(y, x) for y close to x
NOISE_SEVERITY = 0.2  # move_vertices severity of the "noisy copy" in near symmetry and add_noise


@dataclass(frozen=True, kw_only=True)
class PropertySettings:
    """Sizes of the property tests: monotonicity ``steps`` and the smoothness path.

    §7.2's smoothness path comes from :func:`semstruct.chapters.ch7_wireframes.property_settings`;
    only ``steps`` (no chapter parameter) has a default.
    """

    steps: int = 3
    smoothness_steps: int
    smoothness_step: float


def dissimilarity(spec: MetricSpec, pred: Wireframe, gt: Wireframe) -> float:
    """``spec`` as a dissimilarity: its value if lower is better, else ``1 − value``."""
    value = float(spec.fn(pred, gt))
    return 1.0 - value if spec.higher_is_better else value


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= ABS_TOL + REL_TOL * max(abs(a), abs(b))


def _non_decreasing(values: list[float]) -> bool:
    return all(b >= a - ABS_TOL - REL_TOL * abs(a) for a, b in zip(values, values[1:]))


def _noisy(x: Wireframe, rng: np.random.Generator) -> Wireframe:
    return move_vertices(x, rng, NOISE_SEVERITY).wireframe


def _without_vertex(x: Wireframe, rng: np.random.Generator) -> Wireframe:
    # the smallest severity deletes exactly one vertex
    return delete_vertex(x, rng, 1e-3).wireframe


def _with_wrong_edge(x: Wireframe, rng: np.random.Generator) -> Wireframe:
    return add_wrong_edges(x, rng, 1e-3).wireframe


def _without_edge(x: Wireframe, rng: np.random.Generator) -> Wireframe:
    return Wireframe(x.vertices, np.delete(x.edges, rng.integers(x.n_edges), axis=0))


Test = Callable[[Callable[[Wireframe, Wireframe], float], Wireframe, np.random.Generator, PropertySettings], tuple[bool, str]]


def _identity(d, x, rng, settings):
    value = d(x, x)
    return abs(value) <= ABS_TOL, f"d(x,x)={value:.3g}"


def _symmetry(d, x, rng, settings):
    y = random_building(rng)
    a, b = d(x, y), d(y, x)
    return _close(a, b), f"d(x,y)={a:.4g} d(y,x)={b:.4g}"


def _near_symmetry(d, x, rng, settings):
    y = _noisy(x, rng)
    a, b = d(x, y), d(y, x)
    return abs(a - b) <= ABS_TOL + NEAR_SYMMETRY_TOL * max(abs(a), abs(b)), f"d(x,y)={a:.4g} d(y,x)={b:.4g}"


def _triangle(d, x, y, z):
    xz, xy, yz = d(x, z), d(x, y), d(y, z)
    return xz <= xy + yz + ABS_TOL + REL_TOL * abs(xz), f"d(x,z)={xz:.4g} d(x,y)+d(y,z)={xy + yz:.4g}"


def _triangle_randother(d, x, rng, settings):
    return _triangle(d, x, random_building(rng), random_building(rng))


def _triangle_add_noise(d, x, rng, settings):
    y = _noisy(x, rng)
    return _triangle(d, x, y, _noisy(y, rng))


def _triangle_del1_del2(d, x, rng, settings):
    y = _without_vertex(x, rng)
    return _triangle(d, x, y, _without_vertex(y, rng))


def _monotonic(d, x, rng, step, n_steps):
    chain = [x]
    for _ in range(n_steps):
        chain.append(step(chain[-1], rng))
    values = [d(w, x) for w in chain]
    return _non_decreasing(values), "d=" + ",".join(f"{v:.4g}" for v in values)


def _monotonic_deleting_verts(d, x, rng, settings):
    return _monotonic(d, x, rng, _without_vertex, min(settings.steps, x.n_vertices - 2))


def _monotonic_deleting_edges(d, x, rng, settings):
    return _monotonic(d, x, rng, _without_edge, min(settings.steps, x.n_edges - 1))


def _monotonic_adding_wrong_edges(d, x, rng, settings):
    ok, detail = _monotonic(d, x, rng, _with_wrong_edge, settings.steps)
    # §7.2.2's example: E1 and E2 together must not score better than either alone
    x1 = _with_wrong_edge(x, rng)  # x + E1 (new edges are appended)
    x12 = _with_wrong_edge(x1, rng)  # x + E1 + E2
    x2 = Wireframe(x.vertices, np.concatenate([x.edges, x12.edges[-1:]]))  # x + E2
    both, one, two = d(x12, x), d(x1, x), d(x2, x)
    ok_pair = both >= max(one, two) - ABS_TOL - REL_TOL * abs(both)
    return ok and ok_pair, f"{detail}; E1={one:.4g} E2={two:.4g} E1+E2={both:.4g}"


def _smoothness(d, x, rng, settings):
    vertex = int(rng.integers(x.n_vertices))
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    values = []
    for k in range(settings.smoothness_steps + 1):
        moved = move_vertices(x, rng, 0.0, indices=[vertex], offsets=direction[None] * (k * settings.smoothness_step))
        values.append(d(moved.wireframe, x))
    diffs = np.diff(values)
    mean, std = float(diffs.mean()), float(diffs.std())
    return mean > ABS_TOL and std <= mean, f"mean step={mean:.3g} std={std:.3g}"


TESTS: dict[str, Test] = dict(
    zip(
        PROPERTIES,
        (
            _identity,
            _symmetry,
            _near_symmetry,
            _triangle_randother,
            _triangle_add_noise,
            _triangle_del1_del2,
            _monotonic_deleting_verts,
            _monotonic_deleting_edges,
            _monotonic_adding_wrong_edges,
            _smoothness,
        ),
    )
)


def check_properties(
    metrics: dict[str, MetricSpec],
    rng: np.random.Generator,
    trials: int,
    settings: PropertySettings,
    *,
    progress: bool = True,
) -> pd.DataFrame:
    """Run every property test on ``trials`` random buildings for every metric.

    Every metric sees the same buildings and the same corrupted copies: the random state
    of each (trial, property) pair is seeded from one draw of ``rng``.

    Returns
    -------
    pd.DataFrame
        One row per (metric, property, trial) with columns ``metric, property, trial,
        passed, detail``.
    """
    base_seed = int(rng.integers(2**31))
    rows = []
    cases = [(t, p) for t in range(trials) for p in PROPERTIES]
    for trial, prop in tqdm(cases, desc="metric properties", disable=not progress):
        seed = (base_seed, trial, PROPERTIES.index(prop))
        x = random_building(np.random.default_rng(seed))
        for name, spec in metrics.items():
            d = lambda a, b, spec=spec: dissimilarity(spec, a, b)  # noqa: E731
            passed, detail = TESTS[prop](d, x, np.random.default_rng(seed + (1,)), settings)
            rows.append({"metric": name, "property": prop, "trial": trial, "passed": bool(passed), "detail": detail})
    return pd.DataFrame(rows)


def pass_rates(results: pd.DataFrame) -> pd.DataFrame:
    """Metric × property table of the fraction of trials that passed."""
    table = results.pivot_table(index="metric", columns="property", values="passed", aggfunc="mean")
    return table.reindex(columns=list(PROPERTIES))
