import dataclasses

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from semstruct.data.synth.buildings import ROOF_TYPES, random_building
from semstruct.data.synth.corruptions import (
    CORRUPTIONS,
    Corrupted,
    add_wrong_edges,
    corrupt,
    delete_vertex,
    duplicate_vertices,
    fig7_6_wireframes,
    move_vertices,
    remove_fraction,
    split_and_drop_pieces,
    split_and_perturb_edges,
    split_edges,
)
from semstruct.types.wireframe import Wireframe, canonical_edges
from semstruct.types.wireframe_pool import EditLog

SEVERITIES = (0.1, 0.5, 1.0)


def house(seed: int, roof: str | None = None) -> Wireframe:
    return random_building(np.random.default_rng(1000 + seed), roof)


def n_components(wf: Wireframe) -> int:
    adjacency = coo_matrix((np.ones(wf.n_edges), (wf.edges[:, 0], wf.edges[:, 1])), shape=(wf.n_vertices,) * 2)
    return connected_components(adjacency, directed=False)[0]


def point_segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(P, S) distance of every point (P, 3) to every segment (S, 2, 3)."""
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    t = np.clip(np.einsum("psk,sk->ps", points[:, None] - a[None], ab) / (ab**2).sum(-1), 0, 1)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - closest, axis=-1)


def point_line_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    d = (b - a) / np.linalg.norm(b - a)
    r = point - a
    return float(np.linalg.norm(r - (r @ d) * d))


def contains_rows(big: np.ndarray, small: np.ndarray) -> bool:
    """Every row of ``small`` (K, 3) equals some row of ``big`` (N, 3)."""
    return bool((np.abs(big[None] - small[:, None]).max(-1) < 1e-12).any(1).all())


def check_bookkeeping(before: Wireframe, result: Corrupted) -> None:
    log, after = result.log, result.wireframe
    added = log.split_vertices_added + log.vertices_duplicated
    assert after.n_vertices == before.n_vertices + added - log.vertices_deleted
    assert after.n_edges == before.n_edges + log.split_vertices_added + log.edges_added - log.edges_deleted


@pytest.mark.parametrize("name", sorted(CORRUPTIONS))
def test_severity_zero_is_identity(name):
    wf = house(0)
    out = corrupt(wf, np.random.default_rng(0), name, 0.0)
    assert isinstance(out, Corrupted)
    np.testing.assert_array_equal(out.wireframe.vertices, wf.vertices)
    np.testing.assert_array_equal(out.wireframe.edges, wf.edges)
    assert out.log == EditLog()
    assert all(getattr(out.log, f.name) == 0 for f in dataclasses.fields(EditLog))


@pytest.mark.parametrize("name", sorted(CORRUPTIONS))
@pytest.mark.parametrize("severity", [-0.01, 1.01, float("nan")])
def test_severity_out_of_range_raises(name, severity):
    with pytest.raises(ValueError, match="severity"):
        CORRUPTIONS[name](house(0), np.random.default_rng(0), severity)


@pytest.mark.parametrize("name", sorted(CORRUPTIONS))
@pytest.mark.parametrize("severity", SEVERITIES)
def test_deterministic_and_does_something(name, severity):
    wf = house(1)
    a = corrupt(wf, np.random.default_rng(5), name, severity)
    b = corrupt(wf, np.random.default_rng(5), name, severity)
    np.testing.assert_array_equal(a.wireframe.vertices, b.wireframe.vertices)
    np.testing.assert_array_equal(a.wireframe.edges, b.wireframe.edges)
    assert a.log == b.log
    assert a.log != EditLog()
    check_bookkeeping(wf, a)
    # input untouched (pure function)
    np.testing.assert_array_equal(wf.vertices, house(1).vertices)


def test_registry_and_dispatch():
    from semstruct.chapters import CORRUPTION_NAMES

    # the parameter schema offers exactly the registered corruptions
    assert set(CORRUPTIONS) == set(CORRUPTION_NAMES) and len(CORRUPTIONS) == 8
    with pytest.raises(ValueError, match="unknown corruption 'melt'.*delete_vertex"):
        corrupt(house(0), np.random.default_rng(0), "melt", 0.5)


def test_edit_log_addition():
    a = EditLog(vertices_deleted=1, edges_deleted=3, displacement_sum=0.5)
    b = EditLog(edges_deleted=2, edges_added=4, split_vertices_added=2, split_displacement_sum=0.25)
    c = a + b
    assert c == EditLog(
        vertices_deleted=1, edges_deleted=5, edges_added=4, split_vertices_added=2, displacement_sum=0.5,
        split_displacement_sum=0.25,
    )
    assert sum([a, b], EditLog()) == c
    with pytest.raises(TypeError):
        a + 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.edges_deleted = 0


def test_composed_logs_keep_bookkeeping():
    wf = house(2)
    rng = np.random.default_rng(0)
    out, log = wf, EditLog()
    for name in ("split_edges", "delete_vertex", "add_wrong_edges", "duplicate_vertices", "split_and_drop_pieces"):
        step = corrupt(out, rng, name, 0.6)
        out, log = step.wireframe, log + step.log
    check_bookkeeping(wf, Corrupted(out, log))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("severity", SEVERITIES)
def test_delete_vertex(seed, severity):
    wf = house(seed)
    out = delete_vertex(wf, np.random.default_rng(seed), severity)
    log = out.log
    assert log.vertices_deleted == max(1, int(np.floor(severity * 3 + 0.5)))
    assert out.wireframe.n_vertices == wf.n_vertices - log.vertices_deleted
    kept = (np.abs(wf.vertices[:, None] - out.wireframe.vertices[None]).max(-1) < 1e-12).any(1)
    assert kept.sum() == out.wireframe.n_vertices
    deleted = np.flatnonzero(~kept)
    touching = np.isin(wf.edges, deleted).any(1)
    assert log.edges_deleted == touching.sum()
    # the surviving edges are exactly the original edges not touching a deleted vertex, by position
    as_positions = lambda w: {tuple(sorted(map(tuple, np.round(s, 9)))) for s in w.segments()}  # noqa: E731
    expected = Wireframe(wf.vertices, wf.edges[~touching])
    assert as_positions(out.wireframe) == as_positions(expected)
    assert log == EditLog(vertices_deleted=len(deleted), edges_deleted=int(touching.sum()))


def covers_original(wf: Wireframe, out: Wireframe) -> np.ndarray:
    """Check every new vertex lies on an original edge and every new edge inside one.

    Returns (M_out, M) booleans: new edge k lies inside original edge e.
    """
    d = point_segment_distance(out.vertices, wf.segments())
    assert (d.min(1) < 1e-9).all()
    on = d < 1e-9
    inside = on[out.edges[:, 0]] & on[out.edges[:, 1]]
    assert inside.any(1).all()
    return inside


@pytest.mark.parametrize("roof", ROOF_TYPES)
@pytest.mark.parametrize("severity", SEVERITIES)
def test_split_edges_keeps_geometry_and_topology(roof, severity):
    wf = house(3, roof)
    out = split_edges(wf, np.random.default_rng(1), severity)
    new, log = out.wireframe, out.log
    assert log.edges_split == max(1, int(np.floor(severity * 0.5 * wf.n_edges + 0.5)))
    assert 1 * log.edges_split <= log.split_vertices_added <= 3 * log.edges_split
    assert log == EditLog(edges_split=log.edges_split, split_vertices_added=log.split_vertices_added)
    np.testing.assert_array_equal(new.vertices[: wf.n_vertices], wf.vertices)
    assert new.n_edges == wf.n_edges + log.split_vertices_added
    assert np.isclose(new.edge_lengths().sum(), wf.edge_lengths().sum(), rtol=0, atol=1e-9)
    covers_original(wf, new)
    assert n_components(new) == 1
    assert len(canonical_edges(new.edges)) == new.n_edges
    # split vertices are interior chain links of degree 2
    degree = np.bincount(new.edges.ravel(), minlength=new.n_vertices)
    assert (degree[wf.n_vertices :] == 2).all()


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("severity", SEVERITIES)
def test_split_and_perturb_edges(seed, severity):
    wf = house(seed)
    out = split_and_perturb_edges(wf, np.random.default_rng(seed), severity)
    new, log = out.wireframe, out.log
    assert new.n_vertices == wf.n_vertices + log.split_vertices_added
    assert new.n_edges == wf.n_edges + log.split_vertices_added
    np.testing.assert_array_equal(new.vertices[: wf.n_vertices], wf.vertices)
    assert n_components(new) == 1
    assert log.vertices_moved == 0 and log.displacement_sum == 0.0
    # walk each chain of split vertices back to the original edge it replaced
    original = {tuple(e) for e in canonical_edges(wf.edges)}
    kept = {tuple(e) for e in canonical_edges(new.edges) if max(e) < wf.n_vertices}
    replaced = original - kept
    assert len(replaced) == log.edges_split
    adjacency = {}
    for i, j in new.edges:
        adjacency.setdefault(i, []).append(j)
        adjacency.setdefault(j, []).append(i)
    total, max_ratio = 0.0, 0.0
    for v in range(wf.n_vertices, new.n_vertices):
        assert len(adjacency[v]) == 2
    visited = set()
    for start in range(wf.n_vertices, new.n_vertices):
        if start in visited:
            continue
        chain, ends = [start], []
        for nxt in adjacency[start]:
            prev, cur = start, nxt
            while cur >= wf.n_vertices:
                chain.append(cur)
                prev, cur = cur, [x for x in adjacency[cur] if x != prev][0]
            ends.append(cur)
        visited.update(chain)
        a, b = wf.vertices[ends[0]], wf.vertices[ends[1]]
        assert tuple(sorted(ends)) in replaced
        length = np.linalg.norm(b - a)
        for v in chain:
            dist = point_line_distance(new.vertices[v], a, b)
            total += dist
            max_ratio = max(max_ratio, dist / length)
    assert np.isclose(total, log.split_displacement_sum, rtol=1e-9, atol=1e-9)
    assert log.split_displacement_sum > 0
    assert max_ratio <= severity * 0.15 + 1e-12


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("severity", SEVERITIES)
def test_split_and_drop_pieces(seed, severity):
    wf = house(seed)
    out = split_and_drop_pieces(wf, np.random.default_rng(seed), severity)
    new, log = out.wireframe, out.log
    assert contains_rows(new.vertices, wf.vertices)
    np.testing.assert_array_equal(new.vertices[: wf.n_vertices], wf.vertices)
    assert log.vertices_deleted == 0 and log.edges_added == 0
    assert log.edges_split <= log.edges_deleted <= log.split_vertices_added
    assert new.edge_lengths().sum() < wf.edge_lengths().sum() - 1e-6
    assert new.n_edges == wf.n_edges + log.split_vertices_added - log.edges_deleted
    inside = covers_original(wf, new)
    # only smaller pieces are dropped, so every original edge keeps at least its longest piece (>= 1/4 of it)
    assert inside.any(0).all()
    kept_length = inside.T.astype(float) @ new.edge_lengths()
    assert (kept_length >= wf.edge_lengths() / 4 - 1e-9).all()
    assert len(canonical_edges(new.edges)) == new.n_edges


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("severity", SEVERITIES)
def test_remove_fraction(seed, severity):
    wf = house(seed)
    out = remove_fraction(wf, np.random.default_rng(seed), severity)
    new, log = out.wireframe, out.log
    assert log.vertices_deleted == max(1, int(np.floor(severity * 0.3 * wf.n_vertices + 0.5)))
    assert new.n_vertices == wf.n_vertices - log.vertices_deleted
    assert new.n_edges == wf.n_edges - log.edges_deleted
    assert contains_rows(wf.vertices, new.vertices)
    kept = (np.abs(wf.vertices[:, None] - new.vertices[None]).max(-1) < 1e-12).any(1)
    incident = int((~kept[wf.edges].all(1)).sum())
    remaining = wf.n_edges - incident
    direct = min(remaining, max(1, int(np.floor(severity * 0.3 * remaining + 0.5))))
    assert log.edges_deleted == incident + direct
    segments = lambda w: {tuple(sorted(map(tuple, s))) for s in w.segments()}  # noqa: E731
    assert segments(new) < segments(wf)
    assert log == EditLog(vertices_deleted=log.vertices_deleted, edges_deleted=log.edges_deleted)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("severity", SEVERITIES)
def test_add_wrong_edges(seed, severity):
    wf = house(seed)
    out = add_wrong_edges(wf, np.random.default_rng(seed), severity)
    new, log = out.wireframe, out.log
    assert log.edges_added == max(1, int(np.floor(severity * 0.3 * wf.n_edges + 0.5)))
    assert new.n_edges == wf.n_edges + log.edges_added
    np.testing.assert_array_equal(new.vertices, wf.vertices)
    np.testing.assert_array_equal(new.edges[: wf.n_edges], wf.edges)
    assert len(canonical_edges(new.edges)) == new.n_edges
    assert log == EditLog(edges_added=log.edges_added)


def test_add_wrong_edges_saturates_on_complete_graph():
    triangle = Wireframe(np.eye(3), [[0, 1], [1, 2]])
    out = add_wrong_edges(triangle, np.random.default_rng(0), 1.0)
    assert out.log.edges_added == 1
    assert {tuple(e) for e in canonical_edges(out.wireframe.edges)} == {(0, 1), (1, 2), (0, 2)}
    full = add_wrong_edges(out.wireframe, np.random.default_rng(0), 1.0)
    assert full.log == EditLog()


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("severity", SEVERITIES)
def test_duplicate_vertices(seed, severity):
    wf = house(seed)
    out = duplicate_vertices(wf, np.random.default_rng(seed), severity)
    new, log = out.wireframe, out.log
    n_dup = max(1, int(np.floor(severity * 0.2 * wf.n_vertices + 0.5)))
    assert log.vertices_duplicated == n_dup == log.vertices_moved
    assert new.n_vertices == wf.n_vertices + n_dup
    assert new.n_edges == wf.n_edges
    np.testing.assert_array_equal(new.vertices[: wf.n_vertices], wf.vertices)
    # each copy sits near exactly one original and has taken over some but not all of its edges
    copies = new.vertices[wf.n_vertices :]
    d = np.linalg.norm(copies[:, None] - wf.vertices[None], axis=-1)
    source = d.argmin(1)
    assert np.isclose(d.min(1).sum(), log.displacement_sum, rtol=1e-12)
    scale = np.median(wf.edge_lengths())
    assert (d.min(1) <= severity * 0.1 * scale + 1e-12).all() and (d.min(1) > 0).all()
    degree_before = np.bincount(wf.edges.ravel(), minlength=wf.n_vertices)
    degree_after = np.bincount(new.edges.ravel(), minlength=new.n_vertices)
    for c, s in enumerate(source, start=wf.n_vertices):
        assert degree_after[c] >= 1 and degree_after[s] >= 1
        assert degree_after[c] + degree_after[s] == degree_before[s]
    # rewiring only swapped endpoints for copies
    mapped = np.where(new.edges >= wf.n_vertices, source[np.maximum(new.edges - wf.n_vertices, 0)], new.edges)
    np.testing.assert_array_equal(mapped, wf.edges)


@pytest.mark.parametrize("severity", SEVERITIES)
def test_move_vertices_random(severity):
    wf = house(4)
    out = move_vertices(wf, np.random.default_rng(0), severity)
    new, log = out.wireframe, out.log
    moved = np.linalg.norm(new.vertices - wf.vertices, axis=1)
    assert (moved > 0).sum() == log.vertices_moved == max(1, int(np.floor(severity * 0.25 * wf.n_vertices + 0.5)))
    assert np.isclose(moved.sum(), log.displacement_sum, rtol=1e-12)
    scale = np.median(wf.edge_lengths())
    assert severity * 0.25 * scale - 1e-12 <= moved[moved > 0].min()
    assert moved.max() <= severity * 0.5 * scale + 1e-12
    np.testing.assert_array_equal(new.edges, wf.edges)


def test_move_vertices_explicit_offsets():
    wf = house(5)
    indices = np.array([3, 0, 7])
    offsets = np.array([[0.1, 0.0, 0.0], [0.0, -0.2, 0.3], [0.0, 0.0, 0.0]])
    for severity in (0.0, 0.7):
        out = move_vertices(wf, np.random.default_rng(0), severity, indices=indices, offsets=offsets)
        expected = wf.vertices.copy()
        expected[indices] += offsets
        np.testing.assert_array_equal(out.wireframe.vertices, expected)
        assert out.log.vertices_moved == 2
        assert out.log.displacement_sum == pytest.approx(np.linalg.norm(offsets, axis=1).sum(), abs=1e-15)
        assert out.log == EditLog(vertices_moved=2, displacement_sum=out.log.displacement_sum)


def test_move_vertices_small_increments_accumulate():
    wf = house(6)
    step = np.array([[0.05, 0.0, 0.0]])
    current, total = wf, EditLog()
    for _ in range(10):
        out = move_vertices(current, np.random.default_rng(0), 0.0, indices=[2], offsets=step)
        current, total = out.wireframe, total + out.log
    np.testing.assert_allclose(current.vertices[2], wf.vertices[2] + [0.5, 0, 0], atol=1e-12)
    assert total.vertices_moved == 10 and total.displacement_sum == pytest.approx(0.5)


def test_move_vertices_given_indices_random_offsets():
    wf = house(6)
    out = move_vertices(wf, np.random.default_rng(0), 0.5, indices=[1, 4])
    changed = np.flatnonzero(np.linalg.norm(out.wireframe.vertices - wf.vertices, axis=1) > 0)
    np.testing.assert_array_equal(changed, [1, 4])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"offsets": np.zeros((1, 3))}, "require indices"),
        ({"indices": [1, 1], "offsets": np.zeros((2, 3))}, "distinct"),
        ({"indices": [99], "offsets": np.zeros((1, 3))}, "lie in"),
        ({"indices": [1], "offsets": np.zeros((2, 3))}, "shape"),
    ],
)
def test_move_vertices_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        move_vertices(house(0), np.random.default_rng(0), 0.5, **kwargs)


def test_empty_and_edgeless_wireframes_are_left_alone():
    points = Wireframe(np.eye(3), np.zeros((0, 2)))
    for name in ("split_edges", "split_and_perturb_edges", "split_and_drop_pieces"):
        out = corrupt(points, np.random.default_rng(0), name, 1.0)
        assert out.log == EditLog()
        np.testing.assert_array_equal(out.wireframe.vertices, points.vertices)


@pytest.mark.parametrize("seed", range(5))
def test_fig7_6_wireframes(seed):
    gt = house(seed)
    wfs = fig7_6_wireframes(gt, np.random.default_rng(seed))
    assert list(wfs) == ["WF1", "WF2", "WF3", "WF4"]
    for result in wfs.values():
        check_bookkeeping(gt, result)
    wf1, wf2, wf3, wf4 = (wfs[k] for k in ("WF1", "WF2", "WF3", "WF4"))
    # WF1: only splits, geometry and topology intact
    assert wf1.log == EditLog(edges_split=wf1.log.edges_split, split_vertices_added=wf1.log.split_vertices_added)
    assert np.isclose(wf1.wireframe.edge_lengths().sum(), gt.edge_lengths().sum())
    # WF2: same GT vertices (plus split ones), parts of edges removed
    assert wf2.log.vertices_deleted == 0 and wf2.log.edges_deleted > 0 and wf2.log.edges_added == 0
    assert contains_rows(wf2.wireframe.vertices, gt.vertices)
    # WF3: one vertex and its edges missing
    assert wf3.log.vertices_deleted == 1 and wf3.log.edges_deleted >= 1
    assert wf3.log.edges_added == wf3.log.split_vertices_added == wf3.log.vertices_moved == 0
    # WF4: exactly one vertex is (near) a GT vertex, no GT edge survives
    v4 = wf4.wireframe.vertices
    d = np.linalg.norm(v4[:, None] - gt.vertices[None], axis=-1)
    assert (d.min(1) < 1e-12).sum() == 1
    assert np.sort(d.min(1))[1] > 0.1 * gt.diameter()
    assert wf4.log.edges_deleted == gt.n_edges
    assert wf4.log.vertices_deleted == gt.n_vertices - 4 and wf4.log.vertices_moved == 3
    assert wf4.log.edges_added == wf4.wireframe.n_edges == 3
    moved = v4[d.min(1) > 1e-12]
    assert wf4.log.displacement_sum >= 3 * gt.diameter() * 0.25
    assert n_components(wf4.wireframe) == 1 and len(moved) == 3


def test_fig7_6_rejects_tiny_ground_truth():
    with pytest.raises(ValueError, match="fig7_6_wireframes"):
        fig7_6_wireframes(Wireframe(np.zeros((1, 3)), np.zeros((0, 2))), np.random.default_rng(0))
