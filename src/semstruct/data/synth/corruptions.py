"""Corruptions of ground-truth wireframes: Pool 3 of §7.2.2 and the examples of Figs. 7.6, 7.8.

Every public corruption is a pure function ``f(wf, rng, severity) -> Corrupted``:
``severity`` in [0, 1] scales how many vertices or edges are touched and how far things
move, ``severity == 0`` returns an identical copy with an all-zero log. The returned
:class:`EditLog` counts exactly what was done; it is the ground truth a simulated rater
sees. Counting conventions, which make the bookkeeping identities

    n_vertices_after = n_vertices + split_vertices_added + vertices_duplicated - vertices_deleted
    n_edges_after    = n_edges + split_vertices_added + edges_added - edges_deleted

hold for every corruption and for sums of logs of chained corruptions:

* splitting an edge into ``k`` pieces counts once in ``edges_split`` and ``k - 1`` times
  in ``split_vertices_added``; the pieces are not counted as added edges, and pieces
  dropped afterwards count in ``edges_deleted``;
* deleting a vertex also counts every edge incident to it in ``edges_deleted``;
* a duplicated vertex counts in ``vertices_duplicated`` and, since its copy is placed at
  an offset, in ``vertices_moved`` and ``displacement_sum``; edges reconnected to the
  copy keep their identity (one endpoint now the copy) and are neither added nor deleted.

Sizes are relative to the wireframe's length scale, the median length of its
non-degenerate edges (1 m if there are none), so houses and scenes corrupt alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from semstruct.types.wireframe import Wireframe, canonical_edges
from semstruct.types.wireframe_pool import EditLog

MAX_DELETED_VERTICES = 3  # delete_vertex at severity 1
SPLIT_FRACTION = 0.5  # fraction of edges split at severity 1
PIECES = (2, 4)  # an edge is split into 2-4 pieces
PERTURB_FRACTION = 0.15  # split-vertex offset, as a fraction of the edge length, at severity 1
REMOVE_FRACTION = 0.3  # fraction of vertices and of edges removed at severity 1
ADD_FRACTION = 0.3  # wrong edges added at severity 1, as a fraction of the edge count
DUPLICATE_FRACTION = 0.2  # fraction of vertices duplicated at severity 1
DUPLICATE_OFFSET = 0.1  # duplicate offset at severity 1, in length scales
MOVE_FRACTION = 0.25  # fraction of vertices moved at severity 1
MOVE_DISTANCE = 0.5  # movement at severity 1, in length scales


@dataclass(frozen=True)
class Corrupted:
    """A corrupted wireframe and the log of the edits that produced it."""

    wireframe: Wireframe
    log: EditLog


def _check_severity(severity: float) -> float:
    severity = float(severity)
    if not 0.0 <= severity <= 1.0:
        raise ValueError(f"severity must be in [0, 1], got {severity}")
    return severity


def _count(severity: float, at_full: float, available: int) -> int:
    """Items to touch: 0 at severity 0, else ``round(severity * at_full)`` clipped to [1, available]."""
    if severity == 0.0 or available == 0:
        return 0
    return int(min(available, max(1, np.floor(severity * at_full + 0.5))))


def _length_scale(wf: Wireframe) -> float:
    lengths = wf.edge_lengths()
    lengths = lengths[lengths > 0]
    return float(np.median(lengths)) if len(lengths) else 1.0


def _unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) directions uniform on the sphere."""
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _identity(wf: Wireframe) -> Corrupted:
    return Corrupted(Wireframe(wf.vertices.copy(), wf.edges.copy()), EditLog())


def _remove_vertices(wf: Wireframe, indices: np.ndarray) -> tuple[Wireframe, EditLog]:
    """Delete vertices ``indices`` (K,) and every edge touching them, re-indexing the rest."""
    keep = np.ones(wf.n_vertices, dtype=bool)
    keep[indices] = False
    new_index = np.cumsum(keep) - 1
    edge_keep = keep[wf.edges].all(axis=1)
    out = Wireframe(wf.vertices[keep], new_index[wf.edges[edge_keep]])
    return out, EditLog(vertices_deleted=int((~keep).sum()), edges_deleted=int((~edge_keep).sum()))


def _remove_edges(wf: Wireframe, rows: np.ndarray) -> tuple[Wireframe, EditLog]:
    """Delete edge rows ``rows`` (K,), keeping every vertex."""
    keep = np.ones(wf.n_edges, dtype=bool)
    keep[rows] = False
    return Wireframe(wf.vertices.copy(), wf.edges[keep]), EditLog(edges_deleted=int((~keep).sum()))


def _apply_moves(wf: Wireframe, indices: np.ndarray, offsets: np.ndarray) -> tuple[Wireframe, EditLog]:
    """Add ``offsets`` (K, 3) to vertices ``indices`` (K,) (distinct)."""
    vertices = wf.vertices.copy()
    vertices[indices] += offsets
    norms = np.linalg.norm(offsets, axis=1)
    log = EditLog(vertices_moved=int((norms > 0).sum()), displacement_sum=float(norms.sum()))
    return Wireframe(vertices, wf.edges.copy()), log


def _absent_pairs(wf: Wireframe) -> np.ndarray:
    """(P, 2) all vertex pairs ``i < j`` not joined by an edge in either direction."""
    n = wf.n_vertices
    connected = np.zeros((n, n), dtype=bool)
    edges = canonical_edges(wf.edges)
    connected[edges[:, 0], edges[:, 1]] = True
    i, j = np.triu_indices(n, k=1)
    absent = ~connected[i, j]
    return np.stack([i[absent], j[absent]], axis=1)


def _split(
    wf: Wireframe,
    rng: np.random.Generator,
    severity: float,
    perturb: bool,
) -> tuple[Wireframe, EditLog, list[np.ndarray]]:
    """Split ``round(severity * SPLIT_FRACTION * M)`` random non-degenerate edges into 2–4 chained pieces.

    Split points sit at jittered even spacing along the edge; with ``perturb`` each is
    moved perpendicular to the edge by a uniform distance up to
    ``severity * PERTURB_FRACTION * length``. Returns the new wireframe, its log and, per
    split edge, the (k,) row indices of its pieces in the new edge array.
    """
    lengths = wf.edge_lengths()
    candidates = np.flatnonzero(lengths > 0)
    n_split = _count(severity, SPLIT_FRACTION * wf.n_edges, len(candidates))
    chosen = np.sort(rng.choice(candidates, size=n_split, replace=False))
    is_chosen = np.zeros(wf.n_edges, dtype=bool)
    is_chosen[chosen] = True
    new_points: list[np.ndarray] = []
    new_edges: list[np.ndarray] = [wf.edges[~is_chosen]]
    pieces: list[np.ndarray] = []
    next_vertex, next_row, offset_sum = wf.n_vertices, int((~is_chosen).sum()), 0.0
    for row in chosen:
        i, j = wf.edges[row]
        a, b = wf.vertices[i], wf.vertices[j]
        k = int(rng.integers(PIECES[0], PIECES[1] + 1))
        # jitter of +-0.3/k keeps the split parameters strictly increasing inside (0, 1)
        t = (np.arange(1, k) + rng.uniform(-0.3, 0.3, size=k - 1)) / k
        points = a + t[:, None] * (b - a)
        if perturb:
            direction = _unit_vectors(rng, k - 1)
            axis = (b - a) / lengths[row]
            direction -= (direction @ axis)[:, None] * axis
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            distance = rng.uniform(0.0, severity * PERTURB_FRACTION * lengths[row], size=k - 1)
            points = points + distance[:, None] * direction
            offset_sum += float(distance.sum())
        chain = np.concatenate([[i], np.arange(next_vertex, next_vertex + k - 1), [j]])
        new_points.append(points)
        new_edges.append(np.stack([chain[:-1], chain[1:]], axis=1))
        pieces.append(np.arange(next_row, next_row + k))
        next_vertex += k - 1
        next_row += k
    vertices = np.concatenate([wf.vertices, *new_points]) if new_points else wf.vertices.copy()
    out = Wireframe(vertices, np.concatenate(new_edges))
    log = EditLog(
        edges_split=n_split,
        split_vertices_added=next_vertex - wf.n_vertices,
        split_displacement_sum=offset_sum,
    )
    return out, log, pieces


def delete_vertex(wf: Wireframe, rng: np.random.Generator, severity: float) -> Corrupted:
    """Delete random vertices and all their edges (§7.2.2 Pool 3, first operation).

    Deletes ``max(1, round(severity * 3))`` distinct vertices (one for severity <= 1/6, as
    in Pool 3 and Fig. 7.6 WF3), then re-indexes the remaining vertices in their order.

    Parameters
    ----------
    wf : Wireframe
        wireframe with N vertices, M edges.
    rng : np.random.Generator
        source of the random choice.
    severity : float
        in [0, 1].

    Returns
    -------
    Corrupted
        Corrupted with ``N - vertices_deleted`` vertices; ``edges_deleted`` counts the
        edge rows that touched a deleted vertex.
    """
    severity = _check_severity(severity)
    n = _count(severity, MAX_DELETED_VERTICES, wf.n_vertices)
    if n == 0:
        return _identity(wf)
    return Corrupted(*_remove_vertices(wf, rng.choice(wf.n_vertices, size=n, replace=False)))


def split_and_perturb_edges(wf: Wireframe, rng: np.random.Generator, severity: float) -> Corrupted:
    """Split edges into chained pieces and move the split vertices off the line (§7.2.2, Fig. 7.8 "deformed edges").

    ``round(severity * 0.5 * M)`` (at least one) random non-degenerate edges are each
    replaced by a chain of 2–4 edges; each new vertex is moved perpendicular to its edge
    by a uniform distance up to ``severity * 0.15 * edge length``. Original vertices do
    not move and the chain keeps the topology: the edge's endpoints stay connected.

    Returns
    -------
    Corrupted
        Corrupted with ``N + split_vertices_added`` vertices; ``split_displacement_sum`` is
        the exact total distance of the new vertices from their edge lines.
    """
    severity = _check_severity(severity)
    if severity == 0.0:
        return _identity(wf)
    out, log, _ = _split(wf, rng, severity, perturb=True)
    return Corrupted(out, log)


def split_and_drop_pieces(wf: Wireframe, rng: np.random.Generator, severity: float) -> Corrupted:
    """Split edges into collinear pieces and delete some of the smaller ones (§7.2.2; Fig. 7.6 WF2).

    ``round(severity * 0.5 * M)`` (at least one) random non-degenerate edges are each split
    into ``k`` in 2–4 collinear pieces of unequal length; of each, ``max(1, round(severity
    * (k - 1)))`` pieces are deleted, drawn among all but the longest. Every vertex stays
    (Fig. 7.6: "removed parts of the edges, but same vertices"), so split vertices whose
    both pieces were dropped are left isolated.

    Returns
    -------
    Corrupted
        Corrupted with ``N + split_vertices_added`` vertices and a strictly smaller total
        edge length; ``edges_deleted`` counts the dropped pieces.
    """
    severity = _check_severity(severity)
    if severity == 0.0:
        return _identity(wf)
    split, log, pieces = _split(wf, rng, severity, perturb=False)
    if not pieces:
        return Corrupted(split, log)
    lengths = split.edge_lengths()
    dropped = []
    for rows in pieces:
        smaller = rows[np.argsort(lengths[rows])[:-1]]
        n_drop = _count(severity, len(smaller), len(smaller))
        dropped.append(rng.choice(smaller, size=n_drop, replace=False))
    out, drop_log = _remove_edges(split, np.concatenate(dropped))
    return Corrupted(out, log + drop_log)


def split_edges(wf: Wireframe, rng: np.random.Generator, severity: float) -> Corrupted:
    """Split edges into collinear pieces, keeping everything (Fig. 7.6 WF1).

    ``round(severity * 0.5 * M)`` (at least one) random non-degenerate edges are each
    replaced by a chain of 2–4 collinear edges: "edges split into several, maintaining
    geometrical and topological accuracy" — the union of the segments is unchanged.

    Returns
    -------
    Corrupted
        Corrupted with ``N + split_vertices_added`` vertices and
        ``M + split_vertices_added`` edges.
    """
    severity = _check_severity(severity)
    if severity == 0.0:
        return _identity(wf)
    out, log, _ = _split(wf, rng, severity, perturb=False)
    return Corrupted(out, log)


def remove_fraction(wf: Wireframe, rng: np.random.Generator, severity: float) -> Corrupted:
    """Remove a fraction of the vertices (with their edges) and of the edges (§7.2.2; Fig. 7.8 "edge deletion").

    First ``round(severity * 0.3 * N)`` (at least one) random vertices are deleted with their
    edges, then ``round(severity * 0.3 * M')`` (at least one if any is left) of the ``M'``
    remaining edges; vertices left without edges stay.

    Returns
    -------
    Corrupted
        Corrupted; ``edges_deleted`` counts both the incident and the directly removed edges.
    """
    severity = _check_severity(severity)
    n_vertices = _count(severity, REMOVE_FRACTION * wf.n_vertices, wf.n_vertices)
    if n_vertices == 0:
        return _identity(wf)
    out, log = _remove_vertices(wf, rng.choice(wf.n_vertices, size=n_vertices, replace=False))
    n_edges = _count(severity, REMOVE_FRACTION * out.n_edges, out.n_edges)
    out, edge_log = _remove_edges(out, rng.choice(out.n_edges, size=n_edges, replace=False))
    return Corrupted(out, log + edge_log)


def add_wrong_edges(wf: Wireframe, rng: np.random.Generator, severity: float) -> Corrupted:
    """Add edges between vertex pairs that are not yet connected (§7.2.2; Fig. 7.8 "edge addition").

    Adds ``round(severity * 0.3 * M)`` (at least one, at most the number of unconnected
    pairs) distinct new edges, drawn uniformly among unconnected pairs, appended after the
    existing edge rows.

    Returns
    -------
    Corrupted
        Corrupted with ``M + edges_added`` edges and no duplicate edges beyond those of ``wf``.
    """
    severity = _check_severity(severity)
    if severity == 0.0:
        return _identity(wf)
    pairs = _absent_pairs(wf)
    n = _count(severity, ADD_FRACTION * wf.n_edges, len(pairs))
    if n == 0:
        return _identity(wf)
    added = pairs[np.sort(rng.choice(len(pairs), size=n, replace=False))]
    return Corrupted(Wireframe(wf.vertices.copy(), np.concatenate([wf.edges, added])), EditLog(edges_added=n))


def duplicate_vertices(wf: Wireframe, rng: np.random.Generator, severity: float) -> Corrupted:
    """Duplicate vertices at a small offset, moving some of their edges to the copy (Fig. 7.8 "vertex duplication").

    ``round(severity * 0.2 * N)`` (at least one) distinct vertices are drawn among those of
    degree >= 2 (among all vertices if there are none). Each gets a copy, appended after
    the existing vertices and offset in a uniform direction by a distance uniform in
    ``severity * [0.05, 0.1]`` length scales; of its ``d`` incident edge rows a random
    ``r`` in ``[1, d - 1]`` are reconnected to the copy (none if ``d < 2``).

    Returns
    -------
    Corrupted
        Corrupted with ``N + vertices_duplicated`` vertices and the same number of edges;
        ``vertices_moved`` and ``displacement_sum`` describe the copies' offsets.
    """
    severity = _check_severity(severity)
    degree = np.bincount(wf.edges.ravel(), minlength=wf.n_vertices)
    candidates = np.flatnonzero(degree >= 2)
    if len(candidates) == 0:
        candidates = np.arange(wf.n_vertices)
    n = _count(severity, DUPLICATE_FRACTION * wf.n_vertices, len(candidates))
    if n == 0:
        return _identity(wf)
    chosen = rng.choice(candidates, size=n, replace=False)
    max_offset = severity * DUPLICATE_OFFSET * _length_scale(wf)
    offsets = _unit_vectors(rng, n) * rng.uniform(0.5 * max_offset, max_offset, size=n)[:, None]
    edges = wf.edges.copy()
    for copy, vertex in enumerate(chosen, start=wf.n_vertices):
        rows, ends = np.nonzero(edges == vertex)
        if len(rows) >= 2:
            moved = rng.choice(len(rows), size=int(rng.integers(1, len(rows))), replace=False)
            edges[rows[moved], ends[moved]] = copy
    vertices = np.concatenate([wf.vertices, wf.vertices[chosen] + offsets])
    norms = np.linalg.norm(offsets, axis=1)
    log = EditLog(vertices_duplicated=n, vertices_moved=int((norms > 0).sum()), displacement_sum=float(norms.sum()))
    return Corrupted(Wireframe(vertices, edges), log)


def move_vertices(
    wf: Wireframe,
    rng: np.random.Generator,
    severity: float,
    *,
    indices: np.ndarray | None = None,
    offsets: np.ndarray | None = None,
) -> Corrupted:
    """Move vertices by random or given offsets (Fig. 7.8 "random movement"; the smoothness test of §7.2.2).

    Random mode (``offsets`` None): ``round(severity * 0.25 * N)`` (at least one) distinct
    vertices — or exactly ``indices`` if given — are moved in uniform directions by
    distances uniform in ``severity * [0.25, 0.5]`` length scales.
    Explicit mode: vertex ``indices[k]`` is moved by ``offsets[k]``, whatever the
    severity (which is still validated), e.g. to move one vertex in small increments.

    Parameters
    ----------
    wf : Wireframe
        wireframe with N vertices.
    rng : np.random.Generator
        source of the random choices (unused in explicit mode).
    severity : float
        in [0, 1].
    indices : np.ndarray, optional
        optional (K,) distinct vertex indices in ``[0, N)``.
    offsets : np.ndarray, optional
        optional (K, 3) offsets in metres; requires ``indices``.

    Returns
    -------
    Corrupted
        Corrupted with the same edges; ``vertices_moved`` counts the non-zero offsets and
        ``displacement_sum`` is the sum of their norms.

    Raises
    ------
    ValueError
        on a bad severity, ``offsets`` without ``indices``, repeated or
        out-of-range indices, or an offsets shape other than (K, 3).
    """
    severity = _check_severity(severity)
    if indices is not None:
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        if len(np.unique(indices)) != len(indices):
            raise ValueError("move_vertices: indices must be distinct")
        if len(indices) and (indices.min() < 0 or indices.max() >= wf.n_vertices):
            raise ValueError(f"move_vertices: indices must lie in [0, {wf.n_vertices - 1}]")
    if offsets is not None:
        if indices is None:
            raise ValueError("move_vertices: offsets require indices")
        offsets = np.asarray(offsets, dtype=np.float64)
        if offsets.shape != (len(indices), 3) or not np.all(np.isfinite(offsets)):
            raise ValueError(
                f"move_vertices: offsets must be finite with shape ({len(indices)}, 3), got {offsets.shape}"
            )
        return Corrupted(*_apply_moves(wf, indices, offsets))
    if severity == 0.0:
        return _identity(wf)
    if indices is None:
        n = _count(severity, MOVE_FRACTION * wf.n_vertices, wf.n_vertices)
        indices = rng.choice(wf.n_vertices, size=n, replace=False)
    max_distance = severity * MOVE_DISTANCE * _length_scale(wf)
    distance = rng.uniform(0.5 * max_distance, max_distance, size=len(indices))
    return Corrupted(*_apply_moves(wf, indices, _unit_vectors(rng, len(indices)) * distance[:, None]))


CORRUPTIONS: dict[str, Callable[..., Corrupted]] = {
    f.__name__: f
    for f in (
        delete_vertex,
        split_and_perturb_edges,
        split_and_drop_pieces,
        split_edges,
        remove_fraction,
        add_wrong_edges,
        duplicate_vertices,
        move_vertices,
    )
}


def corrupt(wf: Wireframe, rng: np.random.Generator, name: str, severity: float) -> Corrupted:
    """Apply the corruption called ``name`` (a key of ``CORRUPTIONS``) at ``severity``.

    Raises
    ------
    ValueError
        for an unknown name (listing the known ones) or a bad severity.
    """
    if name not in CORRUPTIONS:
        raise ValueError(f"unknown corruption {name!r}; known: {', '.join(CORRUPTIONS)}")
    return CORRUPTIONS[name](wf, rng, severity)


def _one_correct_vertex(gt: Wireframe, rng: np.random.Generator) -> Corrupted:
    """Fig. 7.6 WF4: one GT vertex kept in place, a few others moved far away, the rest deleted.

    Keeps one random vertex; moves ``min(3, N - 1)`` others to random points outside the
    GT's bounding sphere (0.25–0.75 diameters beyond it, so none lands near a GT vertex);
    deletes the remaining vertices and every GT edge; joins the survivors in a random path.
    """
    n = gt.n_vertices
    order = rng.permutation(n)
    anchor, far, dropped = order[0], order[1 : 1 + min(3, n - 1)], order[1 + min(3, n - 1) :]
    centre = gt.vertices.mean(axis=0)
    radius = np.linalg.norm(gt.vertices - centre, axis=1).max()
    reach = radius + rng.uniform(0.25, 0.75, size=len(far)) * max(gt.diameter(), _length_scale(gt))
    targets = centre + _unit_vectors(rng, len(far)) * reach[:, None]
    moved, log = _apply_moves(gt, far, targets - gt.vertices[far])
    moved, edge_log = _remove_edges(moved, np.arange(moved.n_edges))
    kept, vertex_log = _remove_vertices(moved, dropped)
    path = rng.permutation(kept.n_vertices)
    added = np.stack([path[:-1], path[1:]], axis=1)
    out = Wireframe(kept.vertices, added)
    return Corrupted(out, log + edge_log + vertex_log + EditLog(edges_added=len(added)))


def fig7_6_wireframes(gt: Wireframe, rng: np.random.Generator) -> dict[str, Corrupted]:
    """The four corruptions of Fig. 7.6, in the order human experts rank them (best first).

    * ``"WF1"``: edges split into several, keeping geometry and topology —
      :func:`split_edges` at severity 1 (half of the edges split);
    * ``"WF2"``: parts of edges removed, same vertices — :func:`split_and_drop_pieces` at
      severity 0.5;
    * ``"WF3"``: one vertex and its edges missing — :func:`delete_vertex` at severity 0.1;
    * ``"WF4"``: only one correct vertex — one GT vertex kept, up to three others moved
      outside the GT's bounding sphere, the rest and all GT edges deleted, and the
      survivors joined by a random path of new edges.

    Parameters
    ----------
    gt : Wireframe
        ground truth with at least 2 vertices and 1 edge.
    rng : np.random.Generator
        source of every random draw, consumed in the order WF1..WF4.

    Raises
    ------
    ValueError
        if ``gt`` is too small.
    """
    if gt.n_vertices < 2 or gt.n_edges < 1:
        raise ValueError(f"fig7_6_wireframes needs >= 2 vertices and >= 1 edge, got {gt.n_vertices} and {gt.n_edges}")
    return {
        "WF1": split_edges(gt, rng, 1.0),
        "WF2": split_and_drop_pieces(gt, rng, 0.5),
        "WF3": delete_vertex(gt, rng, 0.1),
        "WF4": _one_correct_vertex(gt, rng),
    }
