"""Procedural indoor scenes with ground-truth plane instances.

Stand-in for the ScanNet scenes with PlanarRecon plane annotations that Ch. 2, Ch. 3 and
§7.1 evaluate on: a room (floor, ceiling, wall segments) furnished with objects built from
planar parts, plus non-planar clutter.

Plane instances follow §3.4 / §7.1 (and PlanarRecon's ground truth): id 0 is non-planar,
ids 1..K are planar *instances*. Every distinct planar surface gets its own id — each wall
segment, each face of each box, the floor (one id) and the ceiling (one id) — and coplanar
faces of different objects get different ids (instances, not infinite planes). Table legs
are thin boxes whose four side faces are planar instances like any other box face.

Geometry conventions: world right-handed, Z up, metres. The room footprint is axis-aligned
with a corner at the origin and the floor at ``z = 0``. Faces that could never be seen (the
bottom of an object standing on the floor, the back of a door against its wall, faces
hidden inside an assembly) are left out, so no two faces of different ids overlap
coplanarly (which would make ray-cast plane labels ambiguous). Big planar faces are split
into a grid of cells of at most ``_CELL`` metres, so that vertex-based plane metrics
(PlanarRecon's: labels on GT vertices) have enough samples; a room has ~3k–10k faces.
"""

from __future__ import annotations

import numpy as np
import trimesh

from semstruct.render.textures import MATERIAL_IDS
from semstruct.types.plane_scene import PlaneScene

ROOM_SHAPES = ("rect", "l_shaped")
FURNITURE_KINDS = ("table", "bed", "cabinet", "shelf", "steps")

_CELL = 0.3  # max grid cell of subdivided planar faces, metres
_WALL_GAP = 0.03  # furniture keeps this far from walls, so faces never touch a wall
_OBJECT_GAP = 0.15  # free space between footprints of neighbouring objects
_PLACEMENT_TRIES = 100


def canonical_planes(normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Planes (K, 4) in the fixed convention from normals (K, 3) and offsets (K,) of ``n·x = d``.

    Normalises ``n`` and flips ``(n, d)`` so that ``d ≥ 0``; for ``d == 0`` (up to 1e-12)
    the first non-zero component of ``n`` is made positive.
    """
    normals = np.asarray(normals, dtype=np.float64)
    offsets = np.asarray(offsets, dtype=np.float64)
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    n, d = normals / norm, offsets / norm[:, 0]
    zero = np.abs(d) < 1e-12
    d = np.where(zero, 0.0, d)
    first = n[np.arange(len(n)), np.argmax(np.abs(n) > 1e-12, axis=1)]
    flip = np.where(zero, first < 0, d < 0)
    sign = np.where(flip, -1.0, 1.0)
    return np.concatenate([n * sign[:, None], (d * sign)[:, None]], axis=1)


class _Builder:
    """Accumulates pieces: triangles with a piece-local plane group (−1 = non-planar) and a material."""

    def __init__(self) -> None:
        self.pieces: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []

    def add(self, vertices: np.ndarray, faces: np.ndarray, groups: np.ndarray, material: int) -> None:
        """Append a piece: vertices (V, 3), faces (F, 3) into them, groups (F,) in 0.. or −1."""
        piece = (np.asarray(vertices, np.float64), np.asarray(faces, np.int64), np.asarray(groups, np.int64), material)
        self.pieces.append(piece)

    def quad(self, p0, u, v, material: int, cell: float = _CELL) -> None:
        """A planar parallelogram ``p0 + s·u + t·v`` (s, t in [0, 1]), normal ``u × v``, one plane group."""
        p0, u, v = (np.asarray(a, dtype=np.float64) for a in (p0, u, v))
        nu = max(1, int(np.ceil(np.linalg.norm(u) / cell)))
        nv = max(1, int(np.ceil(np.linalg.norm(v) / cell)))
        s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
        verts = p0 + s.reshape(-1, 1) * u + t.reshape(-1, 1) * v
        idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
        a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
        faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        self.add(verts, faces, np.zeros(len(faces)), material)

    def polygon(self, vertices: np.ndarray, faces: np.ndarray, material: int) -> None:
        """A planar polygon given as its own triangulation, one plane group."""
        self.add(vertices, faces, np.zeros(len(faces)), material)

    def box(self, lo, hi, material: int, skip: tuple[str, ...] = ()) -> None:
        """Axis-aligned box faces (outward normals), each its own plane group; ``skip`` names faces to leave out."""
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        hx, hy, hz = np.array([x1 - x0, 0, 0]), np.array([0, y1 - y0, 0]), np.array([0, 0, z1 - z0])
        sides = {
            "-x": ((x0, y0, z0), hz, hy), "+x": ((x1, y0, z0), hy, hz),
            "-y": ((x0, y0, z0), hx, hz), "+y": ((x0, y1, z0), hz, hx),
            "-z": ((x0, y0, z0), hy, hx), "+z": ((x0, y0, z1), hx, hy),
        }
        for name, (p0, u, v) in sides.items():
            if name not in skip:
                self.quad(p0, u, v, material)

    def nonplanar(self, mesh: trimesh.Trimesh, material: int, planar_caps: bool = False) -> None:
        """A mesh whose faces are non-planar, except (``planar_caps``) the faces with normal +z, one plane group."""
        groups = np.full(len(mesh.faces), -1)
        if planar_caps:
            groups[mesh.face_normals[:, 2] > 1 - 1e-9] = 0
        self.add(mesh.vertices, mesh.faces, groups, material)

    def extend(self, other: "_Builder", transform: np.ndarray) -> None:
        """Append all pieces of ``other`` moved by the 4×4 rigid ``transform``."""
        for verts, faces, groups, material in other.pieces:
            self.add(verts @ transform[:3, :3].T + transform[:3, 3], faces, groups, material)

    def scene(self, **extra) -> PlaneScene:
        """Concatenate the pieces, number plane groups 1..K in order and fit their planes."""
        vertex_offsets = np.cumsum([0] + [len(p[0]) for p in self.pieces])
        group_counts = [int(p[2].max()) + 1 if (p[2] >= 0).any() else 0 for p in self.pieces]
        group_offsets = np.cumsum([0] + group_counts)
        vertices = np.concatenate([p[0] for p in self.pieces])
        faces = np.concatenate([p[1] + o for p, o in zip(self.pieces, vertex_offsets)])
        groups = np.concatenate([np.where(p[2] < 0, -1, p[2] + o) for p, o in zip(self.pieces, group_offsets)])
        materials = np.concatenate([np.full(len(p[1]), p[3], np.int32) for p in self.pieces])
        n_groups = int(group_offsets[-1])
        tri = vertices[faces]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        # Area-weighted normal of each group, offset from the mean of its vertices.
        normals = np.zeros((n_groups, 3))
        np.add.at(normals, groups[groups >= 0], cross[groups >= 0])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        sums = np.zeros(n_groups)
        np.add.at(sums, groups[groups >= 0], np.einsum("fvi,fi->f", tri[groups >= 0], normals[groups[groups >= 0]]))
        counts = np.bincount(groups[groups >= 0], minlength=n_groups) * 3
        planes = canonical_planes(normals, sums / counts)
        mesh = trimesh.Trimesh(vertices, faces, process=False)
        return PlaneScene(
            mesh=mesh,
            face_plane_ids=(groups + 1).astype(np.int32),
            planes=planes,
            face_material=materials,
            **extra,
        )


def _footprint(shape: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Counter-clockwise outline (V, 2) and its cover by axis-aligned rectangles (R, 4)."""
    if shape == "rect":
        w, d = rng.uniform(3.0, 8.0, 2)
        return np.array([[0, 0], [w, 0], [w, d], [0, d]], float), np.array([[0, 0, w, d]], float)
    w, d = rng.uniform(4.0, 8.0, 2)
    nw, nd = w * rng.uniform(0.3, 0.6), d * rng.uniform(0.3, 0.6)  # the notch cut from corner (w, d)
    outline = np.array([[0, 0], [w, 0], [w, d - nd], [w - nw, d - nd], [w - nw, d], [0, d]], float)
    return outline, np.array([[0, 0, w, d - nd], [0, d - nd, w - nw, d]], float)


def _shell(builder: _Builder, outline: np.ndarray, height: float) -> None:
    """Floor (one plane), ceiling (one plane) and one plane per wall segment."""
    xs, ys = np.unique(outline[:, 0]), np.unique(outline[:, 1])

    def breaks(b: np.ndarray) -> np.ndarray:
        # Grid lines through every outline coordinate, so the grid conforms to the notch.
        parts = [np.linspace(a, c, max(1, int(np.ceil((c - a) / _CELL))) + 1)[:-1] for a, c in zip(b[:-1], b[1:])]
        return np.concatenate([*parts, b[-1:]])

    gx, gy = breaks(xs), breaks(ys)
    cx, cy = np.meshgrid((gx[:-1] + gx[1:]) / 2, (gy[:-1] + gy[1:]) / 2, indexing="ij")
    inside = inside_outline(np.stack([cx.ravel(), cy.ravel()], 1), outline)
    idx = np.arange(len(gx) * len(gy)).reshape(len(gx), len(gy))
    a, b, c, d = (m.ravel()[inside] for m in (idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]))
    up = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    for z, faces, material in ((0.0, up, "floor_planks"), (height, up[:, ::-1], "ceiling_white")):
        verts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], 1)
        used = np.unique(faces)
        remap = np.full(len(verts), -1)
        remap[used] = np.arange(len(used))
        builder.polygon(verts[used], remap[faces], MATERIAL_IDS[material])
    for p, q in zip(outline, np.roll(outline, -1, axis=0)):
        # (0, 0, h) × edge points into the room for a counter-clockwise outline.
        builder.quad((*p, 0.0), (0.0, 0.0, height), (*(q - p), 0.0), MATERIAL_IDS["wall_plaster"])


def inside_outline(points: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """(P,) bool: even–odd point-in-polygon test of 2D ``points`` (P, 2) against ``outline`` (V, 2)."""
    x, y = points[:, 0:1], points[:, 1:2]
    p, q = outline[None], np.roll(outline, -1, axis=0)[None]
    crosses = (p[..., 1] > y) != (q[..., 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = p[..., 0] + (y - p[..., 1]) * (q[..., 0] - p[..., 0]) / (q[..., 1] - p[..., 1])
    return (crosses & (x < xi)).sum(axis=1) % 2 == 1


def _table(rng: np.random.Generator) -> tuple[_Builder, tuple[float, float], list]:
    w, d, h, t, leg = rng.uniform(0.8, 1.6), rng.uniform(0.6, 1.0), rng.uniform(0.7, 0.78), 0.04, 0.05
    b = _Builder()
    b.box((-w / 2, -d / 2, h - t), (w / 2, d / 2, h), MATERIAL_IDS["furniture_wood"])
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * (w / 2 - 0.05 - leg / 2), sy * (d / 2 - 0.05 - leg / 2)
            # Top and bottom would be coplanar with the table top's underside and the floor.
            lo, hi = (x - leg / 2, y - leg / 2, 0), (x + leg / 2, y + leg / 2, h - t)
            b.box(lo, hi, MATERIAL_IDS["metal"], skip=("-z", "+z"))
    return b, (w / 2, d / 2), [(h, w / 2 - 0.1, d / 2 - 0.1)]


def _bed(rng: np.random.Generator) -> tuple[_Builder, tuple[float, float], list]:
    w, length, head = rng.uniform(1.0, 1.9), rng.uniform(1.9, 2.1), 0.06
    b = _Builder()
    back = length / 2 - head
    b.box((-w / 2, -length / 2, 0), (w / 2, back, 0.3), MATERIAL_IDS["furniture_wood"], skip=("-z", "+y"))
    mattress = (-w / 2 + 0.03, -length / 2 + 0.03, 0.3), (w / 2 - 0.03, back, 0.5)
    b.box(*mattress, MATERIAL_IDS["fabric"], skip=("-z", "+y"))
    b.box((-w / 2, back, 0), (w / 2, length / 2, rng.uniform(0.8, 1.1)), MATERIAL_IDS["furniture_wood"], skip=("-z",))
    return b, (w / 2, length / 2), []


def _cabinet(rng: np.random.Generator) -> tuple[_Builder, tuple[float, float], list]:
    w, d, h = rng.uniform(0.5, 1.2), rng.uniform(0.4, 0.6), rng.uniform(0.8, 1.2)
    b = _Builder()
    b.box((-w / 2, -d / 2, 0), (w / 2, d / 2, h), MATERIAL_IDS["painted_board"], skip=("-z",))
    return b, (w / 2, d / 2), [(h, w / 2 - 0.1, d / 2 - 0.1)]


def _shelf(rng: np.random.Generator) -> tuple[_Builder, tuple[float, float], list]:
    w, d, h, t = rng.uniform(0.8, 1.4), rng.uniform(0.3, 0.4), rng.uniform(1.2, 2.0), 0.025
    wood = MATERIAL_IDS["furniture_wood"]
    b = _Builder()
    for sx in (-1, 1):
        x0 = sx * w / 2 - (t if sx > 0 else 0)
        b.box((x0, -d / 2, 0), (x0 + t, d / 2, h), wood, skip=("-z",))
    inner = (-w / 2 + t, w / 2 - t)
    b.box((inner[0], d / 2 - t, 0), (inner[1], d / 2, h), wood, skip=("-z", "-x", "+x"))
    for z in np.linspace(0.05, h - t, int(rng.integers(3, 6))):
        # Ends touch the side boards, backs touch the back board: leave those faces out.
        b.box((inner[0], -d / 2, z), (inner[1], d / 2 - t, z + t), wood, skip=("-x", "+x", "+y"))
    return b, (w / 2, d / 2), []


def _steps(rng: np.random.Generator) -> tuple[_Builder, tuple[float, float], list]:
    """Two steps as one extruded L profile: risers, treads, back and sides are distinct planes."""
    w, s, r = rng.uniform(0.6, 1.2), rng.uniform(0.25, 0.35), rng.uniform(0.15, 0.2)
    m = MATERIAL_IDS["painted_board"]
    b = _Builder()
    ex = np.array([w, 0, 0])
    b.quad((-w / 2, -s, 0), ex, (0, 0, r), m)  # lower riser
    b.quad((-w / 2, -s, r), (0, s, 0), ex, m)  # lower tread
    b.quad((-w / 2, 0, r), ex, (0, 0, r), m)  # upper riser
    b.quad((-w / 2, 0, 2 * r), (0, s, 0), ex, m)  # upper tread
    b.quad((-w / 2, s, 0), (0, 0, 2 * r), ex, m)  # back
    profile = np.array([[-s, 0], [s, 0], [s, 2 * r], [0, 2 * r], [0, r], [-s, r]])
    fan = np.array([[4, 5, 0], [4, 0, 1], [4, 1, 2], [4, 2, 3]])  # star-shaped from the reflex vertex
    for sx, faces in ((-1, fan), (1, fan[:, ::-1])):
        b.polygon(np.column_stack([np.full(6, sx * w / 2), profile]), faces, m)
    return b, (w / 2, s), []


_MAKERS = {"table": _table, "bed": _bed, "cabinet": _cabinet, "shelf": _shelf, "steps": _steps}


def _cylinder(radius: float, height: float, sections: int = 24, cap: bool = True) -> trimesh.Trimesh:
    """Open-bottom cylinder standing on ``z = 0`` (a bottom cap would lie in the supporting plane)."""
    a = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    ring = np.column_stack([radius * np.cos(a), radius * np.sin(a)])
    bottom, top = np.column_stack([ring, np.zeros(sections)]), np.column_stack([ring, np.full(sections, height)])
    verts = np.vstack([bottom, top, [[0, 0, height]]])
    i, j = np.arange(sections), (np.arange(sections) + 1) % sections
    faces = [np.stack([i, j, j + sections], 1), np.stack([i, j + sections, i + sections], 1)]
    if cap:
        faces.append(np.stack([np.full(sections, 2 * sections), i + sections, j + sections], 1))
    return trimesh.Trimesh(verts, np.concatenate(faces), process=False)


def _cone(radius: float, height: float, sections: int = 24) -> trimesh.Trimesh:
    """Open cone, base circle on ``z = 0``, apex at ``z = height``."""
    a = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    verts = np.vstack([np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(sections)]), [[0, 0, height]]])
    i, j = np.arange(sections), (np.arange(sections) + 1) % sections
    return trimesh.Trimesh(verts, np.stack([i, j, np.full(sections, sections)], 1), process=False)


def _clutter(kind: str, rng: np.random.Generator) -> tuple[_Builder, float]:
    """A non-planar object standing on ``z = 0`` and its footprint radius."""
    b = _Builder()
    if kind == "sphere":
        r = rng.uniform(0.08, 0.25)
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=r).apply_translation((0, 0, r))
        b.nonplanar(sphere, MATERIAL_IDS["ceramic"])
        return b, r
    if kind == "cylinder":
        r = rng.uniform(0.08, 0.2)
        b.nonplanar(_cylinder(r, rng.uniform(0.2, 0.6)), MATERIAL_IDS["plastic"], planar_caps=True)
        return b, r
    h, shade = rng.uniform(1.2, 1.6), rng.uniform(0.15, 0.25)
    b.nonplanar(_cylinder(0.015, h, 12, cap=False), MATERIAL_IDS["metal"])
    b.nonplanar(_cone(shade, 0.3).apply_translation((0, 0, h - 0.15)), MATERIAL_IDS["lamp_shade"])
    return b, shade


def _rigid(yaw: float, x: float, y: float, z: float = 0.0) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    t = np.eye(4)
    t[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    t[:3, 3] = (x, y, z)
    return t


def _try_place(
    rng: np.random.Generator, half: tuple[float, float], rects: np.ndarray, taken: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray] | None:
    """A transform for a footprint of half extents ``half`` inside one rectangle, clear of ``taken`` boxes."""
    for _ in range(_PLACEMENT_TRIES):
        yaw = rng.integers(4) * np.pi / 2 + rng.uniform(-0.3, 0.3)
        c, s = abs(np.cos(yaw)), abs(np.sin(yaw))
        ex, ey = c * half[0] + s * half[1], s * half[0] + c * half[1]
        x0, y0, x1, y1 = rects[rng.integers(len(rects))]
        lo_x, hi_x, lo_y, hi_y = x0 + ex + _WALL_GAP, x1 - ex - _WALL_GAP, y0 + ey + _WALL_GAP, y1 - ey - _WALL_GAP
        if lo_x >= hi_x or lo_y >= hi_y:
            continue
        x, y = rng.uniform(lo_x, hi_x), rng.uniform(lo_y, hi_y)
        box = np.array([x - ex, y - ey, x + ex, y + ey])
        clear = [
            box[0] >= t[2] + _OBJECT_GAP or box[2] <= t[0] - _OBJECT_GAP
            or box[1] >= t[3] + _OBJECT_GAP or box[3] <= t[1] - _OBJECT_GAP
            for t in taken
        ]
        if all(clear):
            return _rigid(yaw, x, y), box
    return None


def _door(rng, outline: np.ndarray, wall: int) -> tuple[_Builder, np.ndarray, np.ndarray] | None:
    """A thin door box against wall segment ``wall`` (world frame), its floor box (4,) and its corners (4, 2)."""
    p, q = outline[wall], outline[(wall + 1) % len(outline)]
    length = np.linalg.norm(q - p)
    width, thick, height = 0.9, 0.04, rng.uniform(2.0, 2.1)
    if length < width + 0.4:
        return None
    u = (q - p) / length
    inward = np.array([-u[1], u[0]])
    s = rng.uniform(0.2, length - width - 0.2)
    b = _Builder()
    b.box((0, 0, 0), (width, thick, height), MATERIAL_IDS["door_panel"], skip=("-y", "-z"))
    t = np.eye(4)
    t[:2, 0], t[:2, 1], t[:2, 3] = u, inward, p + s * u
    start, end = p + s * u, p + (s + width) * u
    corners = np.array([start, end, start + thick * inward, end + thick * inward])
    footprint = np.concatenate([corners.min(0), corners.max(0)])
    builder = _Builder()
    builder.extend(b, t)
    return builder, footprint, corners


def random_room(
    rng: np.random.Generator,
    *,
    shape: str | None = None,
    n_furniture: int | None = None,
    clutter: bool = True,
) -> PlaneScene:
    """A random furnished room with ground-truth plane instances (§3.4, §7.1 stand-in for ScanNet).

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness: the same seed gives the same scene.
    shape : {"rect", "l_shaped"} or None
        Footprint; ``None`` draws one. Sides are 3–8 m (L-shaped: 4–8 m with a notch of
        30–60 % of each side cut from one corner), height 2.5–3 m.
    n_furniture : int or None
        Number of floor furniture items (tables, beds, cabinets, shelves, steps) to
        *attempt*; ``None`` draws 3–7. Items that do not fit after ``_PLACEMENT_TRIES``
        random placements are skipped, so small rooms may hold fewer. One or two doors are
        added on walls in addition.
    clutter : bool
        Add 2–5 non-planar objects (spheres, cylinders, lamps), on the floor or on table
        and cabinet tops. Cylinder top caps are planar instances; everything else of the
        clutter has plane id 0.

    Returns
    -------
    PlaneScene
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if shape is None:
        shape = ROOM_SHAPES[int(rng.integers(len(ROOM_SHAPES)))]
    if shape not in ROOM_SHAPES:
        raise ValueError(f"shape must be one of {ROOM_SHAPES} or None, got {shape!r}")
    if n_furniture is None:
        n_furniture = int(rng.integers(3, 8))
    if not isinstance(n_furniture, (int, np.integer)) or isinstance(n_furniture, bool) or n_furniture < 0:
        raise ValueError(f"n_furniture must be a non-negative int or None, got {n_furniture!r}")

    outline, rects = _footprint(shape, rng)
    height = float(rng.uniform(2.5, 3.0))
    room = _Builder()
    _shell(room, outline, height)

    taken: list[np.ndarray] = []
    obstacles: list[np.ndarray] = []
    for wall in rng.permutation(len(outline))[: int(rng.integers(1, 3))]:
        door = _door(rng, outline, int(wall))
        if door is not None:
            builder, footprint, corners = door
            room.extend(builder, np.eye(4))
            obstacles.append(footprint)
            # Keep the swing area in front of the door clear of furniture.
            inward = corners[2] - corners[0]
            inward = inward / np.linalg.norm(inward)
            swing = np.vstack([corners, corners + 0.8 * inward])
            taken.append(np.concatenate([swing.min(0), swing.max(0)]))

    tops: list[tuple[np.ndarray, float, float, float]] = []
    for _ in range(n_furniture):
        kind = FURNITURE_KINDS[int(rng.integers(len(FURNITURE_KINDS)))]
        builder, half, surfaces = _MAKERS[kind](rng)
        placed = _try_place(rng, half, rects, taken)
        if placed is None:
            continue
        transform, box = placed
        room.extend(builder, transform)
        taken.append(box)
        obstacles.append(box)
        tops.extend((transform, *surface) for surface in surfaces)

    if clutter:
        for _ in range(int(rng.integers(2, 6))):
            kind = ("sphere", "cylinder", "lamp")[int(rng.integers(3))]
            builder, radius = _clutter(kind, rng)
            if kind != "lamp" and tops and rng.random() < 0.5:
                # On a table or cabinet top, away from its edges; one object per top.
                transform, z, hx, hy = tops.pop(int(rng.integers(len(tops))))
                x, y = rng.uniform(-1, 1) * max(hx - radius, 0), rng.uniform(-1, 1) * max(hy - radius, 0)
                local = _rigid(rng.uniform(0, 2 * np.pi), x, y, z)
                room.extend(builder, transform @ local)
                continue
            placed = _try_place(rng, (radius, radius), rects, taken)
            if placed is not None:
                room.extend(builder, placed[0])
                taken.append(placed[1])
                obstacles.append(placed[1])

    return room.scene(footprint=outline, obstacles=np.array(obstacles).reshape(-1, 4), height=height)
