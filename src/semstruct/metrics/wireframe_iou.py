"""Edge IoU: intersection over union of two unions of prisms around edges (§7.2.3).

§7.2.3 defines the metric on "cylinders with a fixed radius" around every edge and
proposes three approximations: mesh booleans, voxels and point sampling. The S23DR-2025
reference (hoho2025 ``metric_helper.compute_mesh_iou_VOLUME``) approximates every
cylinder by ``trimesh.primitives.Cylinder(..., sections=6)`` placed by a transform whose
linear part is *not* orthonormal, so each solid is an affine image of a regular hexagonal
prism. The three methods here all measure exactly those solids; the fast ones differ from
the mesh one only by their discretisation error, never by the shape they integrate.

Geometry of one edge ``p1 -> p2`` of length ``L`` (``d`` its unit direction):
the linear part is ``M = [m0, m1, d]`` with ``m0 = e_x, m1 = -e_x × d`` when
``|d_x| < |d_y|`` and ``m0 = e_y × d, m1 = e_y`` otherwise; the solid is
``{(p1 + p2)/2 + M @ (u, v, w) : (u, v) in H_r, |w| <= L/2}`` with ``H_r`` the regular
hexagon of circumradius ``r`` with a vertex on the ``u`` axis (the profile trimesh
revolves). Its volume is ``|det M| * (3√3/2) r² L``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from semstruct.metrics.wireframe_input import _check_wireframe
from semstruct.types.wireframe import canonical_edges

__all__ = ["edge_iou", "edge_prism_meshes", "IOU_METHODS"]

IOU_METHODS = ("mesh", "voxel", "points")

# trimesh's Cylinder primitive with sections=6: a hexagon with vertices at angles 0, 60°, ...
_SECTIONS = 6
_HEX_AREA = 1.5 * np.sqrt(3.0)  # area of the unit-circumradius hexagon
_SQRT3_2 = np.sqrt(3.0) / 2.0
# Reference drops edges shorter than this (get_one_primitive).
_MIN_EDGE_LENGTH = 1e-6


@dataclass(frozen=True)
class _Prisms:
    """P hexagonal prisms: centres (P,3), linear parts (P,3,3), inverses (P,3,3),
    half lengths (P,), volumes (P,), axis-aligned bounds (P,2,3), corners (P,12,3)."""

    centres: np.ndarray
    linear: np.ndarray
    inverse: np.ndarray
    half: np.ndarray
    volume: np.ndarray
    bounds: np.ndarray
    corners: np.ndarray


def _edge_frames(p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transforms of the reference's ``get_one_primitive`` for edges of length >= 1e-6.

    Returns (centres (K,3), linear parts (K,3,3), lengths (K,)) for the K kept edges.
    """
    # Orient every edge by its geometry (lexicographically smaller endpoint first): the
    # solid does not depend on the direction (the hexagon is symmetric under the sign
    # flips that reversing causes), but the sample lines of "points" are fixed in the
    # primitive's frame, and this keeps them independent of vertex numbering.
    diff = p2 - p1
    first = np.argmax(diff != 0, axis=1)
    swap = diff[np.arange(len(diff)), first] < 0
    p1, p2 = np.where(swap[:, None], p2, p1), np.where(swap[:, None], p1, p2)
    diff = p2 - p1
    length = np.linalg.norm(diff, axis=1)
    keep = length >= _MIN_EDGE_LENGTH
    p1, p2, diff, length = p1[keep], p2[keep], diff[keep], length[keep]
    d = diff / length[:, None]
    k = len(d)
    lin = np.zeros((k, 3, 3))
    lin[:, :, 2] = d
    # Replicates the reference exactly: only one of the identity columns is replaced by a
    # cross product, so M is generally not orthonormal and the hexagon is sheared. This
    # decides the solid (and its volume), so the fast methods must use the same M.
    use_x = np.abs(d[:, 0]) < np.abs(d[:, 1])
    ex = np.broadcast_to(np.array([1.0, 0.0, 0.0]), d.shape)
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), d.shape)
    lin[:, :, 0] = np.where(use_x[:, None], ex, np.cross(ey, d))
    lin[:, :, 1] = np.where(use_x[:, None], -np.cross(ex, d), ey)
    return (p1 + p2) / 2.0, lin, length


def _prisms(vertices: np.ndarray, edges: np.ndarray, radius: float) -> _Prisms:
    edges = canonical_edges(edges)  # duplicates and direction do not change the solid
    seg = vertices[edges]
    centres, lin, length = _edge_frames(seg[:, 0], seg[:, 1])
    half = length / 2.0
    volume = np.abs(np.linalg.det(lin)) * _HEX_AREA * radius**2 * length
    angles = 2.0 * np.pi * np.arange(_SECTIONS) / _SECTIONS
    hexagon = radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (6, 2)
    corners = np.concatenate(
        [
            np.concatenate([hexagon, np.full((_SECTIONS, 1), s)], axis=1)
            for s in (-1.0, 1.0)
        ]
    )  # (12, 3) with w in units of the half length
    local = corners[None, :, :] * np.stack(
        [np.ones_like(half), np.ones_like(half), half], axis=1
    )[:, None, :]
    world = centres[:, None, :] + np.einsum("pij,pkj->pki", lin, local)
    bounds = np.stack([world.min(axis=1), world.max(axis=1)], axis=1)
    return _Prisms(centres, lin, np.linalg.inv(lin), half, volume, bounds, world)


def _inside(local: np.ndarray, half: np.ndarray, radius: float) -> np.ndarray:
    """Membership in the canonical prism, for local coordinates (..., 3) and half
    lengths broadcastable to local[..., 0]: the 6 side half-spaces and the 2 caps."""
    au = np.abs(local[..., 0])
    av = np.abs(local[..., 1])
    apothem = _SQRT3_2 * radius
    return (
        (np.abs(local[..., 2]) <= half)
        & (av <= apothem)
        & (_SQRT3_2 * au + 0.5 * av <= apothem)
    )


def _union_bounds(bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return bounds[:, 0].min(axis=0), bounds[:, 1].max(axis=0)


def _boxes_disjoint(a: _Prisms, b: _Prisms) -> bool:
    amin, amax = _union_bounds(a.bounds)
    bmin, bmax = _union_bounds(b.bounds)
    return bool(np.any(amax < bmin) or np.any(amin > bmax))


# ----------------------------------------------------------------------------- mesh


def _prism_meshes(p: _Prisms, radius: float) -> list:
    """The reference's ``trimesh.primitives.Cylinder(sections=6)`` of every prism."""
    import trimesh  # heavy import, only needed by the mesh method

    out = []
    for centre, lin, half in zip(p.centres, p.linear, p.half):
        transform = np.eye(4)
        transform[:3, :3] = lin
        transform[:3, 3] = centre
        out.append(trimesh.primitives.Cylinder(radius=radius, height=2.0 * half, transform=transform, sections=_SECTIONS))
    return out


def edge_prism_meshes(vertices, edges, radius: float) -> list:
    """The solids the mesh edge IoU unites: one 6-sided ``trimesh`` prism per edge of length >= 1e-6.

    Parameters
    ----------
    vertices
        (N, 3)
    edges
        (M, 2)
    radius : float
        > 0

    Returns
    -------
    list
        A list of ``trimesh.primitives.Cylinder`` (one per distinct non-degenerate edge).
    """
    v, e = _check_wireframe(vertices, edges, "wireframe")
    if not radius > 0:
        raise ValueError(f"radius must be > 0, got {radius}")
    return _prism_meshes(_prisms(v, e, radius), radius) if len(e) else []


def _iou_mesh(a: _Prisms, b: _Prisms, radius: float) -> float:
    import trimesh  # heavy import, only needed by this method

    prims_a, prims_b = _prism_meshes(a, radius), _prism_meshes(b, radius)
    union_a = trimesh.boolean.union(prims_a, engine="manifold")
    union_b = trimesh.boolean.union(prims_b, engine="manifold")
    if union_a.is_volume and union_b.is_volume:
        inter = trimesh.boolean.intersection([union_a, union_b], engine="manifold").volume
    else:
        # Reference fallback: union of the pairwise intersections of primitives whose
        # bounding boxes overlap.
        pieces = []
        for pa, (amin, amax) in zip(prims_a, a.bounds):
            for pb, (bmin, bmax) in zip(prims_b, b.bounds):
                if np.any(amax < bmin) or np.any(amin > bmax):
                    continue
                piece = trimesh.boolean.intersection([pa, pb], engine="manifold")
                if piece.is_volume and piece.volume > 0:
                    pieces.append(piece)
        inter = trimesh.boolean.union(pieces, engine="manifold").volume if pieces else 0.0
    union = union_a.volume + union_b.volume - inter
    return float(inter / union) if union > 0 else 0.0


# --------------------------------------------------------------------- line clipping

# Slab k of the canonical prism is |S_k @ (u, v, w)| <= gamma_k: the caps, then the three
# pairs of opposite hexagon sides.
_SLABS = np.array(
    [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [_SQRT3_2, 0.5, 0.0], [_SQRT3_2, -0.5, 0.0]]
)


def _clip_line_families(
    base: np.ndarray, span: np.ndarray, direction: np.ndarray, gamma: np.ndarray, params: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Parameter intervals where lines lie inside convex prisms, for families of lines.

    Family f holds the lines ``x(t) = base_f + span_f @ s + t * direction_f`` for the
    shared parameters ``s`` in ``params`` (K, D), expressed in the slab frame of its
    prism: slab k is ``|x_k(t)| <= gamma_f,k``. Everything is affine in ``s``, so the
    slab crossings come from one small matrix product per family; float32 keeps the
    (F, 4, K) temporaries small (t is needed to ~1e-6 relative, far below the sampling
    error).

    Parameters
    ----------
    base : np.ndarray
        (F, 4) slab coordinates of each family's reference line at t = 0.
    span : np.ndarray
        (F, 4, D) derivative of the slab coordinates with respect to s.
    direction : np.ndarray
        (F, 4) derivative with respect to t.
    gamma : np.ndarray
        (F, 4) slab half-widths.
    params : np.ndarray
        (K, D).

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        (t0, t1), each (F, K) float32; empty intervals have t0 >= t1.
    """
    # A line parallel to a slab (|direction| ~ 0) gets direction 1e-12: its interval is
    # then ~[-1e12, 1e12] * gamma (inside) or empty, which is what it should be.
    direction = np.where(np.abs(direction) < 1e-12, 1e-12, direction)
    inv = -1.0 / direction
    # slab k is crossed at t = centre ± halfwidth, centre = -(base + span @ s) / direction
    centre = ((span * inv[:, :, None]).astype(np.float32) @ params.T.astype(np.float32)) + (
        (base * inv)[:, :, None].astype(np.float32)
    )
    halfwidth = np.abs(gamma * inv)[:, :, None].astype(np.float32)
    lo = centre - halfwidth
    hi = centre + halfwidth
    t0 = np.maximum(np.maximum(lo[:, 0], lo[:, 1]), np.maximum(lo[:, 2], lo[:, 3]))
    t1 = np.minimum(np.minimum(hi[:, 0], hi[:, 1]), np.minimum(hi[:, 2], hi[:, 3]))
    return t0, t1


def _sweep(line, t0, t1, side, lo, hi, weight) -> tuple[float, float]:
    """Weighted exact 1-D coverage integrals along lines.

    Parameters
    ----------
    line, t0, t1, side
        (n,) intervals [t0, t1) of side 0 or 1 on line ``line``.
    lo, hi
        (L,) the range of every line; intervals lie inside it.
    weight
        (L,) weight of every line.

    Returns
    -------
    tuple[float, float]
        (inter, union): sum over lines of weight * the integral of 1/c(t) over the points
        covered by both sides, resp. by any interval; c(t) is the number of intervals
        covering t.
    """
    n = len(line)
    lid = np.concatenate([line, line])
    pos = np.concatenate([t0, t1]).astype(np.float64)
    # one float key sorts by line, then by position (normalised into [0, 2] per line)
    width = (hi - lo).astype(np.float64)
    width = np.where(width > 0, width, 1.0)
    order = np.argsort(4.0 * lid + 2.0 * (pos - lo[lid]) / width[lid])
    lid, pos = lid[order], pos[order]
    # coverage of side 0 in the low 32 bits, of side 1 in the high bits: one cumsum
    step = np.where(side == 0, 1, 1 << 32)
    count = np.cumsum(np.concatenate([step, -step])[order])[:-1]
    ca, cb = count & 0xFFFFFFFF, count >> 32
    seg_lid = lid[:-1]
    # between lines nothing covers, so a segment there has weight 0 whatever its length
    inv = weight[seg_lid] * np.diff(pos) / np.maximum(ca + cb, 1)
    inv = np.where(seg_lid == lid[1:], inv, 0.0)
    return float(inv[(ca > 0) & (cb > 0)].sum()), float(inv.sum())


# --------------------------------------------------------------------------- points


def _segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """(n,) distances between segments [p1, q1] and [p2, q2], each (n, 3), by the clamped
    closest-point parameters (Ericson, Real-Time Collision Detection, §5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p1 + d1 * s[:, None] - p2 - d2 * t[:, None], axis=1)


def _outer_radius(p: _Prisms, radius: float) -> np.ndarray:
    """(P,) largest distance of a prism's points from its axis: the sheared hexagon's
    farthest vertex (distance from the axis is convex, so a vertex attains it)."""
    angles = 2.0 * np.pi * np.arange(_SECTIONS) / _SECTIONS
    hexagon = radius * np.stack([np.cos(angles), np.sin(angles)])  # (2, 6)
    return np.linalg.norm(p.linear[:, :, :2] @ hexagon, axis=1).max(axis=1)


def _touching_pairs(p: _Prisms, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j), i != j, of prisms that may intersect: bounding boxes overlap
    and the axes are closer than the sum of the cross-sections' outer radii."""
    lo, hi = p.bounds[:, 0], p.bounds[:, 1]
    overlap = np.all((lo[:, None, :] <= hi[None, :, :]) & (hi[:, None, :] >= lo[None, :, :]), -1)
    np.fill_diagonal(overlap, False)
    i, j = np.nonzero(overlap)
    outer = _outer_radius(p, radius)
    axis = p.linear[:, :, 2] * p.half[:, None]
    near = _segment_distance(
        p.centres[i] - axis[i], p.centres[i] + axis[i], p.centres[j] - axis[j], p.centres[j] + axis[j]
    ) <= (outer[i] + outer[j]) * (1.0 + 1e-9)
    return i[near], j[near]


def _concat(a: _Prisms, b: _Prisms) -> tuple[_Prisms, np.ndarray]:
    both = _Prisms(*(np.concatenate([getattr(a, f), getattr(b, f)]) for f in _Prisms.__dataclass_fields__))
    side = np.concatenate([np.zeros(len(a.half), np.int64), np.ones(len(b.half), np.int64)])
    return both, side


@lru_cache(maxsize=8)
def _fibonacci_lattice(n: int, seed: int) -> np.ndarray:
    """(F, 2) shifted Fibonacci lattice in [0, 1)², F the first Fibonacci number >= n.

    A rank-1 lattice with golden-ratio generator, well spread in every direction; for the
    chord integrals below (continuous, with kinks along arbitrary directions) it gave
    about half the error of a scrambled Sobol set of the same size on houses. The shift
    (fixed seed) breaks alignment with the geometry. Cached, read-only."""
    a, b = 1, 2
    while b < n:
        a, b = b, a + b
    shift = np.random.default_rng(seed).random(2)
    i = np.arange(b)
    pts = np.stack([(i / b + shift[0]) % 1.0, (i * a / b + shift[1]) % 1.0], axis=1)
    pts.setflags(write=False)
    return pts


# Direction of the integration lines in a primitive's unit frame (hexagon of
# circumradius 1, caps at w = ±1): across the hexagon at an angle to all six sides while
# rising from cap to cap, so that no line runs parallel to a face of its own primitive or
# of a nearly parallel one (a predicted edge close to its GT edge). Chord lengths then
# vary continuously from line to line.
_LINE_DIRECTION = np.array([np.cos(0.3), np.sin(0.3), 1.0])


def _iou_points(a: _Prisms, b: _Prisms, radius: float, n_lines: int, seed: int) -> float:
    """Quasi-random line sampling of vol(A ∩ B) / vol(A ∪ B) over the primitives.

    Each primitive i is crossed by K parallel lines in a fixed oblique direction of its
    unit frame, through the points of a Fibonacci lattice on the bounding box of its
    footprint in the plane w = 0 (the "points" of this method). Along each line the
    coverage c(t) by all primitives of either side is integrated exactly by clipping the
    line against the neighbouring prisms. Since vol(U) = sum_i ∫_i 1/c, and lines through
    a common plane carry a uniform measure,

        vol(U)     ≈ sum_i volume_i * sum_k ∫_chord_ik 1/c dt / sum_k |chord_ik|,
        vol(A ∩ B) ≈ the same with 1/c restricted to points covered by both sides.

    Normalising by the summed chord lengths (whose exact integral is volume_i) removes
    the sampling error of each primitive's own volume. In effect this is point sampling
    with one dimension integrated exactly (Rao–Blackwellised); the remaining integrand
    is continuous across lines wherever no face is parallel to them, which converges far
    faster than point membership (measured on houses: 3-D Sobol points inside the
    primitives, 4x as many as lines here, still had 3x the error).
    """
    both, side = _concat(a, b)
    n_prism = len(side)
    g = _LINE_DIRECTION
    # bounding box of the unit footprint: hexagon swept along g for w in [-1, 1]
    extent = np.array([1.0 + abs(g[0]), _SQRT3_2 + abs(g[1])])
    unit = (2.0 * _fibonacci_lattice(n_lines, seed) - 1.0) * extent
    k = len(unit)

    # unit frame of prism i -> world: x = c_i + M_i diag(r, r, h_i) q
    scale = np.stack([np.full(n_prism, radius), np.full(n_prism, radius), both.half], 1)
    frame = both.linear * scale[:, None, :]
    # family (i, j): the lines of prism i in the slab frame of prism j; j = i gives chords
    pi, pj = _touching_pairs(both, radius)
    pi = np.concatenate([np.arange(n_prism), pi])
    pj = np.concatenate([np.arange(n_prism), pj])
    slab_inv = _SLABS @ both.inverse[pj]  # (F, 4, 3)
    base = np.einsum("fij,fj->fi", slab_inv, both.centres[pi] - both.centres[pj])
    span = slab_inv @ frame[pi]
    direction = span @ g
    gamma = np.empty((len(pi), 4))
    gamma[:, 0] = both.half[pj]
    gamma[:, 1:] = _SQRT3_2 * radius
    t0, t1 = _clip_line_families(base, span[:, :, :2], direction, gamma, unit)
    lo, hi = t0[:n_prism].ravel(), t1[:n_prism].ravel()  # own chords, line id = i * k + q
    hi = np.maximum(hi, lo)  # lines missing their own primitive: empty chord
    line = pi[n_prism:, None] * k + np.arange(k)[None, :]
    t0 = np.maximum(t0[n_prism:], lo[line])
    t1 = np.minimum(t1[n_prism:], hi[line])
    keep = t0 < t1
    chord_sum = (hi - lo).reshape(n_prism, k).sum(axis=1, dtype=np.float64)
    inter, union = _sweep(
        np.concatenate([np.arange(n_prism * k), line[keep]]),
        np.concatenate([lo, t0[keep]]),
        np.concatenate([hi, t1[keep]]),
        np.concatenate([np.repeat(side, k), np.broadcast_to(side[pj[n_prism:]][:, None], keep.shape)[keep]]),
        lo,
        hi,
        np.repeat(both.volume / chord_sum, k),
    )
    return inter / union if union > 0 else 0.0


# ---------------------------------------------------------------------------- voxel

# A fixed generic rotation of the voxel lattice: buildings are full of axis-aligned
# edges, and an axis-aligned lattice would sample their cross-sections at the same
# offsets all along the edge, so the discretisation error would not average out.
_LATTICE_ROTATION = np.linalg.qr(np.array([[0.9, 0.3, -0.2], [0.1, 0.8, 0.5], [-0.3, 0.4, 0.7]]))[0]

def _ragged_ranges(start: np.ndarray, stop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For integer ranges [start_i, stop_i), the (owner i, value) of every member."""
    size = np.maximum(stop - start, 0)
    owner = np.repeat(np.arange(len(size)), size)
    value = np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size) + start[owner]
    return owner, value


def _iou_voxel(a: _Prisms, b: _Prisms, radius: float, spacing: float) -> float:
    """Counts of voxel centres of a regular lattice (pitch ``spacing``, rotated by
    ``_LATTICE_ROTATION``) inside A, inside B and inside both.

    The voxelisation is exact (centre-in-solid, for the same prisms) but run-length
    encoded, so that time and memory scale with lattice columns, not voxels: for each
    prism, the rows of its footprint (in the lattice xy plane) are cut by the projections
    of its 18 edges to find the columns it covers; each column's centre line is clipped
    against the prism analytically, giving a contiguous range of voxel indices (prisms
    are convex); a sweep over the per-column ranges counts the voxels in A, B and A ∩ B.
    """
    both, side = _concat(a, b)
    rot = _LATTICE_ROTATION  # rows: lattice axes in world coordinates
    g = both.corners @ rot.T / spacing - 0.5  # lattice coordinates, voxel centres at integers
    # rows j of each prism's footprint (exact, from the corners), and on each row a
    # conservative x-range: the prism lies within distance `outer` of its axis, so its
    # footprint lies in the projected axis segment dilated by `outer`; extra columns are
    # clipped away below
    prism, j = _ragged_ranges(np.ceil(g[:, :, 1].min(1)).astype(np.int64), np.floor(g[:, :, 1].max(1)).astype(np.int64) + 1)
    axis = (both.linear[:, :, 2] * both.half[:, None]) @ rot[:2].T / spacing  # (P, 2)
    start = both.centres @ rot[:2].T / spacing - 0.5 - axis
    outer = _outer_radius(both, radius) / spacing
    dx, dy = 2.0 * axis[:, 0], 2.0 * axis[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.clip((j - start[prism, 1]) / dy[prism], 0.0, 1.0)
        half_width = outer * np.hypot(dx, dy) / np.abs(dy)
    frac = np.where(np.isfinite(frac), frac, 0.0)
    x_mid = start[prism, 0] + frac * dx[prism]
    x_lo = np.maximum(x_mid - half_width[prism], g[prism, :, 0].min(axis=1))
    x_hi = np.minimum(x_mid + half_width[prism], g[prism, :, 0].max(axis=1))
    row, i = _ragged_ranges(np.ceil(x_lo).astype(np.int64), np.floor(x_hi).astype(np.int64) + 1)

    # Clip each column's centre line, world point rot.T @ ((i, j, t) + .5) * h, to its
    # prism. Slab coordinates are affine in (i, j, t), so the crossing parameters are
    # too: t = c0 + i ci + j cj ± w, with per-prism (P, 4) coefficients.
    slab_inv = _SLABS @ both.inverse  # (P, 4, 3)
    beta = slab_inv @ rot[2]  # (P, 4) rate of change along the column
    beta = np.where(np.abs(beta) < 1e-12, 1e-12, beta)
    a0 = np.einsum("pij,pj->pi", slab_inv, 0.5 * spacing * (rot[0] + rot[1]) - both.centres)
    c0, ci, cj = -a0 / beta, -(slab_inv @ rot[0]) * spacing / beta, -(slab_inv @ rot[1]) * spacing / beta
    w = np.empty_like(beta)
    w[:, 0] = both.half
    w[:, 1:] = _SQRT3_2 * radius
    w = np.abs(w / beta)
    row_base = c0[prism] + j[:, None] * cj[prism]  # (R, 4)
    prism = prism[row]
    centre = row_base[row] + i[:, None] * ci[prism]
    lo, hi = centre - w[prism], centre + w[prism]
    t0 = np.maximum(np.maximum(lo[:, 0], lo[:, 1]), np.maximum(lo[:, 2], lo[:, 3]))
    t1 = np.minimum(np.minimum(hi[:, 0], hi[:, 1]), np.minimum(hi[:, 2], hi[:, 3]))
    j = j[row]
    # voxel k has its centre at t = (k + .5) h; half-open index ranges [k0, k1)
    k0 = np.ceil(t0 / spacing - 0.5).astype(np.int64)
    k1 = np.floor(t1 / spacing - 0.5).astype(np.int64) + 1
    keep = k0 < k1
    i, j, k0, k1, s = i[keep], j[keep], k0[keep], k1[keep], side[prism[keep]]
    if len(k0) == 0:
        return 0.0
    # sweep all columns at once: one int64 key orders by column, then by voxel index
    i, j, kmin = i - i.min(), j - j.min(), k0.min()
    span = k1.max() - kmin + 1
    col = i * (j.max() + 1) + j
    key = np.concatenate([col * span + (k0 - kmin), col * span + (k1 - kmin)])
    # coverage of side 0 in the low 32 bits, of side 1 in the high bits: one cumsum
    step = np.where(s == 0, 1, 1 << 32)
    order = np.argsort(key)  # ties only create zero-length segments
    key, count = key[order], np.cumsum(np.concatenate([step, -step])[order])[:-1]
    length = np.diff(key)  # between columns the coverage is 0, so those never count
    ca, cb = count & 0xFFFFFFFF, count >> 32
    n_a = int(length[ca > 0].sum())
    n_b = int(length[cb > 0].sum())
    n_ab = int(length[(ca > 0) & (cb > 0)].sum())
    union = n_a + n_b - n_ab
    return n_ab / union if union > 0 else 0.0


# ----------------------------------------------------------------------------- public


def edge_iou(
    pred_vertices,
    pred_edges,
    gt_vertices,
    gt_edges,
    radius: float,
    method: str = "mesh",
    *,
    n_lines: int = 55,
    spacing: float | None = None,
    seed: int = 0,
) -> float:
    """IoU of the unions of radius-``radius`` hexagonal prisms around edges (§7.2.3).

    Each edge of length >= 1e-6 becomes the 6-sided prism of the S23DR-2025 reference
    (see the module docstring); IoU = vol(A ∩ B) / (vol(A) + vol(B) - vol(A ∩ B)).
    Duplicate edges and edge direction do not change the solids.

    Parameters
    ----------
    pred_vertices
        (N, 3) predicted vertex positions.
    pred_edges
        (M, 2) predicted edges, vertex indices, any direction.
    gt_vertices
        (N', 3) ground-truth vertex positions.
    gt_edges
        (M', 2) ground-truth edges.
    radius : float
        prism circumradius, in the vertices' units (> 0).
    method : str, optional
        ``"mesh"``: manifold3d booleans of the trimesh primitives, as the
        reference (~50 ms for two 17-edge houses). ``"voxel"``: exact count of the
        voxel centres of a regular lattice of pitch ``spacing`` (rotated by a fixed
        generic rotation) inside each solid, run-length encoded per lattice column.
        ``"points"``: quasi-random sampling, ``n_lines`` sample lines per primitive
        with the coverage along each line integrated exactly (see
        :func:`_iou_points`); deterministic for a given ``seed``.
    n_lines : int, optional
        sample lines per primitive for ``"points"``, rounded up to a Fibonacci
        number (the default 55 is one).
    spacing : float, optional
        lattice pitch for ``"voxel"``; default ``radius / 1.75`` (measured on
        the benchmark houses: max |voxel − mesh| 0.006 at radius/1.75, 0.011 at
        radius/1.5, 0.03 at radius/1; cost grows as 1/spacing²).
    seed : int, optional
        lattice shift of ``"points"``.

    Returns
    -------
    float
        IoU in [0, 1]; 0.0 when either side has no edge of non-zero length or the two
        unions' bounding boxes do not overlap (as the reference).
    """
    pv, pe = _check_wireframe(pred_vertices, pred_edges, "pred")
    gv, ge = _check_wireframe(gt_vertices, gt_edges, "gt")
    if not np.isfinite(radius) or radius <= 0:
        raise ValueError(f"radius must be a positive finite number, got {radius}")
    if method not in IOU_METHODS:
        raise ValueError(f"method must be one of {IOU_METHODS}, got {method!r}")
    a, b = _prisms(pv, pe, radius), _prisms(gv, ge, radius)
    if len(a.half) == 0 or len(b.half) == 0 or _boxes_disjoint(a, b):
        return 0.0
    if method == "mesh":
        return _iou_mesh(a, b, radius)
    if method == "points":
        if n_lines < 1:
            raise ValueError(f"n_lines must be >= 1, got {n_lines}")
        return _iou_points(a, b, radius, n_lines, seed)
    spacing = radius / 1.75 if spacing is None else spacing
    if not np.isfinite(spacing) or spacing <= 0:
        raise ValueError(f"spacing must be a positive finite number, got {spacing}")
    return _iou_voxel(a, b, radius, spacing)
