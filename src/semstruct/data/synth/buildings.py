"""Procedural house wireframes standing in for the S23DR / Building3D ground truth of §7.2.2.

Pool 3 of §7.2.2 corrupts ground-truth wireframes of Pools 1 and 2 (S23DR and Building3D
roofs). Those models are not available here, so this module draws houses the way a roof
modeller would: eave lines, ridges, rakes (the sloped edges of gable ends), hips and
valleys, **plus the walls** — the vertical wall corners down to the ground and the ground
outline. S23DR wireframes are roof-only; the walls are kept here because a roof-only gable
would have just 6 vertices and 7 edges, too few to corrupt in interesting ways, and the
walls make every house a single connected graph of 10–26 vertices and 15–39 edges.

Coordinates are right-handed, Z up, in metres; the ground is ``z = 0``. Every house is
built in a local frame (ridge of the main body along +X), centred on its footprint's
bounding box, then rotated by a random yaw about Z and translated in XY.
"""

from __future__ import annotations

import numpy as np

from semstruct.types.wireframe import Wireframe

ROOF_TYPES = ("gable", "hip", "flat", "l_shaped", "dormer")

_EAVE_HEIGHT = (2.7, 6.5)  # one to two storeys
_FLAT_HEIGHT = (3.0, 10.0)
_PITCH_DEG = (25.0, 45.0)
_TRANSLATION = 50.0  # |x|, |y| of the footprint centre, metres
_SCENE_GAP = 3.0  # minimum free space between neighbouring houses of a scene, metres


class _Builder:
    """Accumulates named points and edges of one house."""

    def __init__(self) -> None:
        self.points: list[tuple[float, float, float]] = []
        self.edges: list[tuple[int, int]] = []

    def point(self, x: float, y: float, z: float) -> int:
        self.points.append((float(x), float(y), float(z)))
        return len(self.points) - 1

    def edge(self, a: int, b: int) -> None:
        self.edges.append((a, b))

    def chain(self, *indices: int) -> None:
        for a, b in zip(indices[:-1], indices[1:]):
            self.edge(a, b)

    def walls(self, footprint: np.ndarray, tops: list[int]) -> None:
        """Ground outline under ``footprint`` (K, 2) and a vertical edge to each of ``tops``."""
        ground = [self.point(x, y, 0.0) for x, y in footprint]
        self.chain(*ground, ground[0])
        for g, t in zip(ground, tops):
            self.edge(g, t)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.points, dtype=np.float64), np.array(self.edges, dtype=np.int64)


def _pitch_slope(rng: np.random.Generator) -> float:
    return float(np.tan(np.radians(rng.uniform(*_PITCH_DEG))))


def _rect(length: float, width: float) -> np.ndarray:
    return np.array([[0.0, 0.0], [length, 0.0], [length, width], [0.0, width]])


def _gable(rng: np.random.Generator) -> _Builder:
    width = rng.uniform(6.0, 12.0)
    length = rng.uniform(1.1 * width, 20.0)
    return _gable_body(rng, length, width, n_dormers=0)


def _gable_body(rng: np.random.Generator, length: float, width: float, n_dormers: int) -> _Builder:
    """A gable roof (ridge along X) on a ``length`` x ``width`` box, with wall dormers on y = 0.

    Each dormer's front wall is flush with the facade, so it interrupts the south eave; its
    own gable roof runs back (along +Y) into the main slope, meeting it in two valleys.
    """
    b = _Builder()
    eave = rng.uniform(*_EAVE_HEIGHT)
    slope = _pitch_slope(rng)
    rise = 0.5 * width * slope
    c = [b.point(x, y, eave) for x, y in _rect(length, width)]
    r0 = b.point(0.0, 0.5 * width, eave + rise)
    r1 = b.point(length, 0.5 * width, eave + rise)
    b.chain(c[0], r0, c[3])
    b.chain(c[1], r1, c[2])
    b.edge(r0, r1)
    b.edge(c[2], c[3])
    south = [c[0]]
    slot = length / max(n_dormers, 1)
    for k in range(n_dormers):
        dormer_width = rng.uniform(1.2, 2.2)
        # keep >= 1 m to the slot boundary so dormers never touch each other or a gable end
        play = 0.5 * slot - 0.5 * dormer_width - 1.0
        cx = (k + 0.5) * slot + rng.uniform(-play, play)
        wall = rng.uniform(0.3, 0.4) * rise  # dormer eave above the main eave
        peak = wall + rng.uniform(0.15, 0.25) * rise  # dormer ridge, below the main ridge
        x0, x1 = cx - 0.5 * dormer_width, cx + 0.5 * dormer_width
        foot0, foot1 = b.point(x0, 0.0, eave), b.point(x1, 0.0, eave)
        top0, top1 = b.point(x0, 0.0, eave + wall), b.point(x1, 0.0, eave + wall)
        front = b.point(cx, 0.0, eave + peak)
        # where the dormer's eaves and ridge run into the main slope z = eave + y * slope
        back0 = b.point(x0, wall / slope, eave + wall)
        back1 = b.point(x1, wall / slope, eave + wall)
        back = b.point(cx, peak / slope, eave + peak)
        b.chain(foot0, top0, front, top1, foot1)
        b.chain(foot0, back0, back, back1, foot1)
        b.edge(top0, back0)
        b.edge(top1, back1)
        b.edge(front, back)
        south += [foot0, foot1]
    south.append(c[1])
    for a, z in zip(south[0::2], south[1::2]):
        b.edge(a, z)
    b.walls(_rect(length, width), c)
    return b


def _dormer(rng: np.random.Generator) -> _Builder:
    width = rng.uniform(6.0, 12.0)
    length = rng.uniform(max(1.1 * width, 8.0), 20.0)
    n_dormers = 2 if length >= 10.0 and rng.random() < 0.5 else 1
    return _gable_body(rng, length, width, n_dormers)


def _hip(rng: np.random.Generator) -> _Builder:
    b = _Builder()
    width = rng.uniform(6.0, 12.0)
    length = rng.uniform(1.25 * width, 20.0)  # ridge length length - width >= width / 4
    eave = rng.uniform(*_EAVE_HEIGHT)
    ridge = eave + 0.5 * width * _pitch_slope(rng)
    c = [b.point(x, y, eave) for x, y in _rect(length, width)]
    r0 = b.point(0.5 * width, 0.5 * width, ridge)
    r1 = b.point(length - 0.5 * width, 0.5 * width, ridge)
    b.chain(*c, c[0])
    b.edge(r0, r1)
    for corner, end in zip(c, (r0, r1, r1, r0)):
        b.edge(corner, end)
    b.walls(_rect(length, width), c)
    return b


def _l_footprint(rng: np.random.Generator) -> tuple[np.ndarray, float, float, float, float]:
    """An L footprint: main wing ``L1 x W1`` and a narrower wing ``W2`` wide, ``L2`` long.

    The narrow wing is flush with the main wing's +X end and extends it in +Y. Returns
    the six counter-clockwise corners (6, 2) and ``(L1, W1, W2, L2)``.
    """
    w1 = rng.uniform(6.0, 10.0)
    w2 = rng.uniform(0.6, 0.9) * w1
    l1 = rng.uniform(max(1.1 * w1, w2 + 4.0), 20.0)
    l2 = rng.uniform(3.0, 20.0 - w1)
    corners = np.array([[0, 0], [l1, 0], [l1, w1 + l2], [l1 - w2, w1 + l2], [l1 - w2, w1], [0, w1]], dtype=np.float64)
    return corners, l1, w1, w2, l2


def _l_shaped(rng: np.random.Generator) -> _Builder:
    """Two gable wings; the lower, narrower wing's ridge dies into the main roof in two valleys."""
    b = _Builder()
    footprint, l1, w1, w2, l2 = _l_footprint(rng)
    eave = rng.uniform(*_EAVE_HEIGHT)
    slope = _pitch_slope(rng)
    main_ridge = eave + 0.5 * w1 * slope
    wing_ridge = eave + 0.5 * w2 * slope
    corners = [b.point(x, y, eave) for x, y in footprint]
    joint = b.point(l1, w1, eave)  # the wing's east eave meets the main east gable here
    m0 = b.point(0.0, 0.5 * w1, main_ridge)
    m1 = b.point(l1, 0.5 * w1, main_ridge)
    # the wing ridge meets the main north slope z = eave + (w1 - y) * slope at its own height
    valley_top = b.point(l1 - 0.5 * w2, w1 - 0.5 * w2, wing_ridge)
    wing_end = b.point(l1 - 0.5 * w2, w1 + l2, wing_ridge)
    b.edge(corners[0], corners[1])
    b.chain(corners[0], m0, corners[5])
    b.chain(corners[1], m1, joint)
    b.edge(m0, m1)
    b.edge(corners[5], corners[4])
    b.chain(joint, corners[2], wing_end, corners[3], corners[4])
    b.edge(valley_top, wing_end)
    b.edge(valley_top, joint)
    b.edge(valley_top, corners[4])
    b.walls(footprint, corners)
    return b


def _inset(polygon: np.ndarray, distance: float) -> np.ndarray:
    """Offset a counter-clockwise rectilinear polygon (K, 2) inward by ``distance``."""
    d = np.roll(polygon, -1, axis=0) - polygon
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    leaving = np.stack([-d[:, 1], d[:, 0]], axis=1)  # inward normal of the edge leaving each corner
    arriving = np.roll(leaving, 1, axis=0)
    return polygon + distance * (leaving + arriving)


def _flat(rng: np.random.Generator) -> _Builder:
    """A flat roof on a rectangular or L footprint, with a parapet step.

    The parapet is always drawn on rectangles (a plain box would have only 8 vertices) and
    on half of the L footprints: the wall top ring, an inset roof ring lower down, and a
    short step edge between matching corners.
    """
    b = _Builder()
    if rng.random() < 0.5:
        footprint = _rect(rng.uniform(6.0, 20.0), rng.uniform(6.0, 16.0))
        parapet = True
    else:
        footprint = _l_footprint(rng)[0]
        parapet = bool(rng.random() < 0.5)
    roof = rng.uniform(*_FLAT_HEIGHT)
    top_height = roof + (rng.uniform(0.4, 1.0) if parapet else 0.0)
    tops = [b.point(x, y, top_height) for x, y in footprint]
    b.chain(*tops, tops[0])
    if parapet:
        inner = [b.point(x, y, roof) for x, y in _inset(footprint, rng.uniform(0.25, 0.5))]
        b.chain(*inner, inner[0])
        for t, i in zip(tops, inner):
            b.edge(t, i)
    b.walls(footprint, tops)
    return b


_MAKERS = {"gable": _gable, "hip": _hip, "flat": _flat, "l_shaped": _l_shaped, "dormer": _dormer}


def _local_building(rng: np.random.Generator, roof: str | None) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) vertices centred on the footprint's bounding box in XY, and (M, 2) edges."""
    if roof is None:
        roof = ROOF_TYPES[int(rng.integers(len(ROOF_TYPES)))]
    if roof not in _MAKERS:
        raise ValueError(f"unknown roof type {roof!r}; allowed: {', '.join(ROOF_TYPES)}")
    vertices, edges = _MAKERS[roof](rng).arrays()
    lo, hi = vertices[:, :2].min(axis=0), vertices[:, :2].max(axis=0)
    vertices[:, :2] -= 0.5 * (lo + hi)
    return vertices, edges


def _yaw(vertices: np.ndarray, angle: float, shift_xy: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = vertices.copy()
    out[:, 0] = c * vertices[:, 0] - s * vertices[:, 1] + shift_xy[0]
    out[:, 1] = s * vertices[:, 0] + c * vertices[:, 1] + shift_xy[1]
    return out


def random_building(rng: np.random.Generator, roof: str | None = None) -> Wireframe:
    """A random house wireframe (roof plus walls, see the module docstring).

    Roof types (``ROOF_TYPES``): ``gable`` (two slopes and a ridge), ``hip`` (four slopes,
    ridge shorter than the body), ``flat`` (flat roof outline, with a parapet step on all
    rectangles and half of the L footprints), ``l_shaped`` (two gable wings joined with two
    valley lines), ``dormer`` (a gable roof with one or two small gabled wall dormers).
    Footprint sides are 6–20 m, eave heights 2.7–6.5 m (flat roofs 3–10 m), pitches
    25–45°; the house is rotated by a uniform yaw about Z and its footprint centre placed
    uniformly in ``[-50, 50]^2`` m. The graph is connected, has no duplicate vertices
    (all pairwise distances > 0.1 m) and no duplicate or degenerate edges.

    Parameters
    ----------
    rng : np.random.Generator
        source of every random draw; the result is a deterministic function of it.
    roof : str, optional
        one of ``ROOF_TYPES``, or None to draw one uniformly.

    Returns
    -------
    Wireframe
        Wireframe with 10–26 vertices (metres, ``z >= 0``) and 15–39 edges.

    Raises
    ------
    ValueError
        if ``roof`` is not None and not in ``ROOF_TYPES``.
    """
    vertices, edges = _local_building(rng, roof)
    angle = rng.uniform(0.0, 2.0 * np.pi)
    shift = rng.uniform(-_TRANSLATION, _TRANSLATION, size=2)
    return Wireframe(_yaw(vertices, angle, shift), edges)


def random_scene(rng: np.random.Generator, n_edges_target: int = 200) -> Wireframe:
    """Random houses on the ground plane ``z = 0``, merged into one wireframe (for benchmarks).

    Houses of uniformly drawn roof types are added until the total edge count reaches
    ``n_edges_target``; they are laid out on a square grid whose cell is wider than any
    house's bounding circle plus a 3 m gap, each randomly yawed and jittered inside its
    cell, so no two houses overlap. The result has one connected component per house.

    Parameters
    ----------
    rng : np.random.Generator
        source of every random draw.
    n_edges_target : int, optional
        minimum number of edges, >= 1.

    Returns
    -------
    Wireframe
        Wireframe with at least ``n_edges_target`` edges.

    Raises
    ------
    ValueError
        if ``n_edges_target < 1``.
    """
    if int(n_edges_target) != n_edges_target or n_edges_target < 1:
        raise ValueError(f"n_edges_target must be a positive integer, got {n_edges_target!r}")
    houses: list[tuple[np.ndarray, np.ndarray]] = []
    total = 0
    while total < n_edges_target:
        houses.append(_local_building(rng, None))
        total += len(houses[-1][1])
    radii = np.array([np.linalg.norm(v[:, :2], axis=1).max() for v, _ in houses])
    cell = 2.0 * radii.max() + _SCENE_GAP
    n_cols = int(np.ceil(np.sqrt(len(houses))))
    all_vertices, all_edges, offset = [], [], 0
    for k, ((vertices, edges), radius) in enumerate(zip(houses, radii)):
        play = 0.5 * cell - radius - 0.5 * _SCENE_GAP
        centre = cell * np.array([k % n_cols, k // n_cols], dtype=np.float64) + rng.uniform(-play, play, size=2)
        all_vertices.append(_yaw(vertices, rng.uniform(0.0, 2.0 * np.pi), centre))
        all_edges.append(edges + offset)
        offset += len(vertices)
    return Wireframe(np.concatenate(all_vertices), np.concatenate(all_edges))
