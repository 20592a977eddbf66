"""Composite objects whose parts a prompt can name (Ch. 5 stand-in for EA3D's generated scenes).

EA3D (§5.3) localises a prompt-defined part of a text-to-3D object — "a ladybug on a
leaf", "a white bunny wearing a red hat", "a pear with its stem" (Figs. 5.1, 5.3–5.5) —
and edits it. A composite here is a **support** (the object an item sits on: a leaf, a
bunny, a pear) plus one or two **items** (the prompt-nameable nouns: a ladybug, a hat, a
stem …), assembled from the primitives of :mod:`semstruct.data.synth.objects` into one
:class:`~semstruct.types.procedural_object.ProceduralObject` whose ``part_names`` are those nouns,
support first. An item's own sub-parts (a ladybug's spots and head, a hat's brim) are
merged into its noun, because the noun is what a text prompt names and what the 3D mask
of §5.3.1 has to cover.

The canonical pose is that of :mod:`semstruct.data.synth.objects` (front +y, up +z, bounding
box centred at the origin, farthest vertex on the unit sphere): the leaf points its tip
forward, the bunny looks forward. Items sit on top of their support, so they are seen from
the orbit cameras of :mod:`semstruct.render.object_views` (elevation −10°…60°).
:func:`render_composite_views` renders colour and per-pixel part ids, the ground truth of
the per-view masks ``S_i`` and of the 3D masks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from semstruct.data.synth.objects import PALETTE, _jitter, _Parts, make_object, plain_textures
from semstruct.render.object_views import render_object
from semstruct.render.raycast import cast_pixels
from semstruct.types.procedural_object import ProceduralObject

__all__ = [
    "SUPPORT_ITEMS",
    "SUPPORTS",
    "ITEM_NOUNS",
    "MAX_ITEMS",
    "CompositeObject",
    "make_composite",
    "parse_composite_spec",
    "random_composite",
    "render_composite_views",
]

SUPPORT_ITEMS: dict[str, tuple[str, ...]] = {
    "leaf": ("ladybug", "mouse", "bird", "mug"),
    "bunny": ("hat", "crown"),
    "pear": ("stem", "candle"),
}
"""Items allowed on each support."""

SUPPORTS = tuple(SUPPORT_ITEMS)
ITEM_NOUNS = tuple(dict.fromkeys(i for items in SUPPORT_ITEMS.values() for i in items))

MAX_ITEMS = {"leaf": 2, "bunny": 1, "pear": 1}
"""Items a support holds at once: a leaf has a front and a back anchor, a bunny one head, a pear one top."""

_HAT_COLOURS = ("red", "blue", "green", "yellow", "purple", "black", "pink", "orange")
_GOLD = (215, 175, 50)
_LEAF_HALF = (0.42, 0.85, 0.035)  # semi-axes of the leaf blade (raw units, before normalisation)
_ITEM_RADIUS = 0.3  # every leaf item fits in a disc of this radius around its anchor


@dataclass(frozen=True)
class CompositeObject:
    """A support with items on it, as one part-labelled object.

    Attributes
    ----------
    obj : ProceduralObject
        Canonical pose; ``obj.part_names == (support, *items)``, ``obj.category`` is the
        support noun and ``obj.caption`` is :attr:`caption`.
    support : str
        One of :data:`SUPPORTS`.
    items : tuple of str
        Item nouns, in the order they were requested.
    item_phrases : tuple of str
        How the caption names each item: ``"a ladybug"``, ``"a red hat"``, ``"its stem"``.
    caption : str
        ``"a ladybug on a leaf"``, ``"a white bunny wearing a red hat"``, ``"a pear with its stem"``.
    """

    obj: ProceduralObject
    support: str
    items: tuple[str, ...]
    item_phrases: tuple[str, ...]
    caption: str


class _Assembly:
    """:class:`_Parts` plus whole meshes that keep their own per-face colours (the bunny, Ch. 4 items)."""

    def __init__(self) -> None:
        self.parts = _Parts()
        self._face_colours: dict[int, np.ndarray] = {}

    def add_coloured(self, mesh: trimesh.Trimesh, face_colours: np.ndarray, part: str) -> None:
        self._face_colours[len(self.parts.pieces)] = np.asarray(face_colours, dtype=np.float64)
        self.parts.add(mesh, part, (0, 0, 0))

    def build(self) -> tuple[trimesh.Trimesh, np.ndarray, np.ndarray, tuple[str, ...]]:
        mesh, colours, face_parts, names = self.parts.build()
        offsets = np.cumsum([0] + [len(m.faces) for m, _, _ in self.parts.pieces])
        for piece, face_colours in self._face_colours.items():
            colours[offsets[piece] : offsets[piece + 1]] = face_colours
        return mesh, colours, face_parts, names


def _dome(p: _Parts, base_centre, radii, part: str, colour) -> None:
    """Half ellipsoid with semi-axes ``radii`` standing on a flat base centred at ``base_centre``."""
    m = trimesh.creation.icosphere(subdivisions=2)
    m.vertices[:, 2] = np.maximum(m.vertices[:, 2], 0.0)
    m.apply_scale(np.asarray(radii, float))
    p.add(m.apply_translation(base_centre), part, colour)


def _leaf_top(x: float, y: float) -> float:
    """Height of the leaf's upper surface at ``(x, y)`` (raw units)."""
    rx, ry, rz = _LEAF_HALF
    taper = 1.0 - 0.35 * max(y / ry, 0.0)
    inside = max(1.0 - (x / (rx * taper)) ** 2 - (y / ry) ** 2, 0.0)
    return rz * np.sqrt(inside) - 0.08 * (y / ry) ** 2


def _leaf(rng: np.random.Generator, a: _Assembly) -> None:
    """Flat green blade along y, tapering to a tip at the front and drooping at both ends, with a midrib."""
    rx, ry, rz = _LEAF_HALF
    green = _jitter(rng, "green") * rng.uniform(0.8, 1.0)
    blade = trimesh.creation.icosphere(subdivisions=3)
    v = blade.vertices * [rx, ry, rz]
    v[:, 0] *= 1.0 - 0.35 * np.maximum(v[:, 1] / ry, 0.0)
    v[:, 2] -= 0.08 * (v[:, 1] / ry) ** 2
    a.parts.add(trimesh.Trimesh(v, blade.faces, process=False), "leaf", green)
    rib = np.minimum(green * 1.35 + 20, 255)
    ys = np.linspace(-ry * 1.1, ry * 0.9, 5)
    for y0, y1 in zip(ys[:-1], ys[1:]):
        a.parts.capsule((0, y0, _leaf_top(0, y0) + 0.005), (0, y1, _leaf_top(0, y1) + 0.005), 0.018, "leaf", rib)


def _ladybug(rng: np.random.Generator, a: _Assembly, anchor: np.ndarray) -> str:
    s = rng.uniform(0.9, 1.1)
    base = np.array([anchor[0], anchor[1], _leaf_top(*anchor) - 0.01])
    radii = np.array([0.17, 0.22, 0.12]) * s
    _dome(a.parts, base, radii, "ladybug", _jitter(rng, "red"))
    black = (25, 25, 25)
    a.parts.sphere(base + [0, radii[1] * 0.95, 0.03 * s], 0.085 * s, "ladybug", black)
    for _ in range(rng.integers(5, 8)):
        # A spot on the upper half of the shell, half sunk into it.
        az, el = rng.uniform(0, 2 * np.pi), rng.uniform(0.35, 1.2)
        d = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        a.parts.sphere(base + radii * d, 0.035 * s, "ladybug", black)
    return "a ladybug"


def _mouse(rng: np.random.Generator, a: _Assembly, anchor: np.ndarray) -> str:
    s = rng.uniform(0.95, 1.05)
    grey = _jitter(rng, "grey")
    pink = (215, 150, 160)
    z0 = _leaf_top(*anchor)
    c = np.array([anchor[0], anchor[1] - 0.02 * s, z0 + 0.07 * s])
    a.parts.sphere(c, np.array([0.11, 0.18, 0.09]) * s, "mouse", grey)
    head = c + np.array([0, 0.17, 0.03]) * s
    a.parts.sphere(head, 0.075 * s, "mouse", grey)
    a.parts.cone(head + [0, 0.05 * s, 0], head + [0, 0.13 * s, -0.01 * s], 0.045 * s, "mouse", grey)
    a.parts.sphere(head + np.array([0, 0.13, -0.01]) * s, 0.015 * s, "mouse", pink)
    for sx in (-1, 1):
        a.parts.sphere(head + np.array([0.055 * sx, -0.01, 0.07]) * s, np.array([0.05, 0.015, 0.05]) * s, "mouse", pink)
        a.parts.sphere(head + np.array([0.035 * sx, 0.06, 0.025]) * s, 0.013 * s, "mouse", (20, 20, 20))
    bend = rng.choice([-1.0, 1.0])
    tail = [c + np.array([0, -0.17, -0.03]) * s, c + np.array([0.08 * bend, -0.25, -0.05]) * s,
            c + np.array([0.16 * bend, -0.22, -0.06]) * s]
    for t0, t1 in zip(tail[:-1], tail[1:]):
        a.parts.capsule(t0, t1, 0.014 * s, "mouse", pink)
    return "a mouse"


def _ch4_item(category: str, rng: np.random.Generator, a: _Assembly, anchor: np.ndarray) -> str:
    """A Ch. 4 object in one colour per part, scaled into the item disc and standing on the anchor."""
    obj = plain_textures(make_object(category, rng))
    v = obj.mesh.vertices
    scale = _ITEM_RADIUS * 0.92 / np.linalg.norm(v[:, :2], axis=1).max()
    v = v * scale
    v = v + [anchor[0], anchor[1], _leaf_top(*anchor) - 0.01 - v[:, 2].min()]
    a.add_coloured(trimesh.Trimesh(v, obj.mesh.faces, process=False), obj.face_colors, category)
    return obj.caption


def _head_frame(bunny: ProceduralObject) -> tuple[np.ndarray, float]:
    """Centre (3,) and radius of the bunny's head sphere."""
    verts = bunny.mesh.vertices[np.unique(bunny.mesh.faces[bunny.part_mask("head")])]
    lo, hi = verts.min(0), verts.max(0)
    return (lo + hi) / 2, float((hi - lo)[0] / 2)


def _hat(rng: np.random.Generator, a: _Assembly, head: np.ndarray, r: float, avoid: str) -> str:
    """Top hat: brim and crown with a darker band, resting on top of the head (the ears come through it)."""
    name = str(rng.choice([c for c in _HAT_COLOURS if c != avoid]))
    colour = _jitter(rng, name)
    band = colour * 0.55 if colour.mean() > 90 else np.minimum(colour + 90, 255)
    z = head[2] + 0.8 * r
    centre = head[:2]
    a.parts.cylinder((*centre, z), (*centre, z + 0.08 * r), 0.95 * r, "hat", colour)
    height = rng.uniform(0.6, 0.8) * r
    a.parts.cylinder((*centre, z), (*centre, z + height), 0.5 * r, "hat", colour)
    a.parts.cylinder((*centre, z + 0.07 * r), (*centre, z + 0.22 * r), 0.52 * r, "hat", band)
    return f"{'an' if name[0] in 'aeiou' else 'a'} {name} hat"


def _crown(rng: np.random.Generator, a: _Assembly, head: np.ndarray, r: float, avoid: str) -> str:
    """Gold ring with points and red jewels on top of the head."""
    gold = np.clip(np.asarray(_GOLD, float) + rng.uniform(-10, 10, 3), 0, 255)
    z = head[2] + 0.75 * r
    ring = trimesh.creation.annulus(0.4 * r, 0.5 * r, 0.3 * r, sections=24)
    a.parts.add(ring.apply_translation((*head[:2], z + 0.15 * r)), "crown", gold)
    n = int(rng.integers(5, 8))
    for k in range(n):
        t = 2 * np.pi * (k + 0.5) / n
        d = np.array([np.cos(t), np.sin(t), 0.0])
        base = np.array([*head[:2], z + 0.28 * r]) + 0.45 * r * d
        a.parts.cone(base, base + [0, 0, rng.uniform(0.3, 0.4) * r], 0.09 * r, "crown", gold)
        a.parts.sphere(np.array([*head[:2], z + 0.15 * r]) + 0.5 * r * d, 0.06 * r, "crown", (200, 20, 40))
    return "a golden crown"


def _pear_radius(z: np.ndarray) -> np.ndarray:
    """Profile (radius at height ``z``) of two ellipsoids of revolution joined by a polynomial smooth maximum."""
    def ellipse(a, b, c):
        return a * np.sqrt(np.clip(1.0 - ((z - c) / b) ** 2, 0.0, None))

    r1, r2 = ellipse(0.5, 0.52, 0.0), ellipse(0.3, 0.5, 0.45)
    k = 0.3
    h = np.clip(k - np.abs(r1 - r2), 0.0, None) / k
    # The blend only acts where both bodies exist, so the profile still closes at both poles.
    return np.maximum(r1, r2) + np.where((r1 > 0) & (r2 > 0), h * h * k / 4, 0.0)


_PEAR_BOTTOM, _PEAR_TOP = -0.52, 0.95  # poles of the two ellipsoids' profile


def _pear(rng: np.random.Generator, a: _Assembly) -> None:
    z = np.linspace(_PEAR_BOTTOM, _PEAR_TOP, 40)
    profile = np.stack([_pear_radius(z), z], axis=1)
    profile[[0, -1], 0] = 0.0
    body = trimesh.creation.revolve(profile, sections=24)
    colour = np.clip(np.array([185.0, 195.0, 70.0]) + rng.uniform(-15, 15, 3), 0, 255)
    a.parts.add(trimesh.Trimesh(body.vertices, body.faces, process=False), "pear", colour)


def _stem(rng: np.random.Generator, a: _Assembly) -> str:
    lean = rng.uniform(0.03, 0.08) * rng.choice([-1, 1])
    z = _PEAR_TOP - 0.04
    mid = np.array([lean * 0.4, 0.0, z + 0.13])
    a.parts.capsule((0, 0, z), mid, 0.045, "stem", _jitter(rng, "brown"))
    a.parts.capsule(mid, (lean, rng.uniform(-0.03, 0.03), z + rng.uniform(0.24, 0.3)), 0.04, "stem", _jitter(rng, "brown"))
    return "its stem"


def _candle(rng: np.random.Generator, a: _Assembly) -> str:
    z = _PEAR_TOP - 0.1
    h = rng.uniform(0.3, 0.4)
    a.parts.cylinder((0, 0, z), (0, 0, z + h), 0.1, "candle", (240, 235, 215))
    a.parts.cylinder((0, 0, z + h), (0, 0, z + h + 0.05), 0.012, "candle", (30, 30, 30))
    a.parts.sphere((0, 0, z + h + 0.09), (0.035, 0.035, 0.06), "candle", (250, 170, 40))
    return "a candle"


_LEAF_ITEMS = {
    "ladybug": _ladybug,
    "mouse": _mouse,
    "bird": lambda rng, a, anchor: _ch4_item("bird", rng, a, anchor),
    "mug": lambda rng, a, anchor: _ch4_item("mug", rng, a, anchor),
}


def _check_items(support: str, items) -> tuple[str, ...]:
    if support not in SUPPORT_ITEMS:
        raise ValueError(f"unknown support {support!r}; expected one of {SUPPORTS}")
    if isinstance(items, str) or not isinstance(items, Sequence):
        raise ValueError(f"items must be a tuple of item nouns, e.g. ('ladybug',), got {items!r}")
    items = tuple(items)
    allowed = SUPPORT_ITEMS[support]
    bad = [i for i in items if i not in allowed]
    if bad:
        raise ValueError(f"items {bad} cannot go on a {support}; allowed on a {support}: {allowed}")
    if not 1 <= len(items) <= MAX_ITEMS[support]:
        raise ValueError(f"a {support} holds 1 to {MAX_ITEMS[support]} items, got {len(items)}: {items}")
    if len(set(items)) != len(items):
        raise ValueError(f"items must be distinct nouns, got {items}")
    return items


def _join(phrases: Sequence[str]) -> str:
    return " and ".join(phrases)


def make_composite(support: str, items: Sequence[str], rng: np.random.Generator) -> CompositeObject:
    """A random ``support`` carrying ``items``, in the canonical pose (front +y, up +z, inside the unit sphere).

    Parameters
    ----------
    support : str
        One of :data:`SUPPORTS`.
    items : tuple of str
        1 to ``MAX_ITEMS[support]`` distinct nouns from ``SUPPORT_ITEMS[support]``. Two
        items on a leaf sit on its front and back anchors, ``0.9`` apart with each item
        inside a disc of radius ``0.3`` (raw units), so they never overlap.
    rng : numpy.random.Generator
        The only source of randomness (sizes, colours, spot positions, anchor jitter, the
        bunny and the Ch. 4 items of :func:`~semstruct.data.synth.objects.make_object`).

    Returns
    -------
    CompositeObject
        Captions: ``"a ladybug on a leaf"``, ``"a ladybug and a blue mug on a leaf"``,
        ``"a white bunny wearing a red hat"``, ``"a pear with its stem"``.
    """
    items = _check_items(support, items)
    a = _Assembly()
    if support == "leaf":
        _leaf(rng, a)
        if len(items) == 1:
            anchors = [np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.12, 0.12)])]
        else:
            anchors = [np.array([rng.uniform(-0.04, 0.04), 0.45 + rng.uniform(-0.03, 0.03)]),
                       np.array([rng.uniform(-0.04, 0.04), -0.45 + rng.uniform(-0.03, 0.03)])]
        phrases = tuple(_LEAF_ITEMS[item](rng, a, anchor) for item, anchor in zip(items, anchors))
        caption = f"{_join(phrases)} on a leaf"
    elif support == "bunny":
        bunny = make_object("bunny", rng)
        a.add_coloured(bunny.mesh.copy(), bunny.face_colors, "bunny")
        head, r = _head_frame(bunny)
        colour = next(w for w in bunny.caption.split() if w in PALETTE)
        maker = {"hat": _hat, "crown": _crown}[items[0]]
        phrases = (maker(rng, a, head, r, colour),)
        caption = f"{bunny.caption} wearing {phrases[0]}"
    else:
        _pear(rng, a)
        phrases = ({"stem": _stem, "candle": _candle}[items[0]](rng, a),)
        caption = f"a pear with {phrases[0]}"
    mesh, colours, face_parts, names = a.build()
    obj = ProceduralObject(
        mesh=mesh,
        face_colors=np.clip(np.round(colours), 0, 255).astype(np.uint8),
        face_parts=face_parts,
        part_names=names,
        category=support,
        caption=caption,
    )
    return CompositeObject(obj=obj, support=support, items=items, item_phrases=phrases, caption=caption)


def random_composite(rng: np.random.Generator, supports: Sequence[str] = SUPPORTS, n_items: int = 1) -> CompositeObject:
    """:func:`make_composite` of a support drawn uniformly from those of ``supports`` that hold ``n_items``, with distinct random items."""
    unknown = [s for s in supports if s not in SUPPORT_ITEMS]
    if unknown or not len(supports):
        raise ValueError(f"supports must be a non-empty selection of {SUPPORTS}, got {tuple(supports)}")
    fitting = [s for s in supports if n_items <= MAX_ITEMS[s]]
    if isinstance(n_items, bool) or int(n_items) != n_items or n_items < 1 or not fitting:
        raise ValueError(f"n_items must be between 1 and {max(MAX_ITEMS[s] for s in supports)} for supports {tuple(supports)}, got {n_items!r}")
    support = str(rng.choice(fitting))
    items = tuple(str(i) for i in rng.choice(SUPPORT_ITEMS[support], size=int(n_items), replace=False))
    return make_composite(support, items, rng)


def render_composite_views(
    obj: ProceduralObject, poses: np.ndarray, K: np.ndarray, width: int, height: int
) -> tuple[np.ndarray, np.ndarray]:
    """Colour and part-id views of ``obj`` (any :class:`ProceduralObject`, composites included).

    Parameters
    ----------
    obj : ProceduralObject
    poses : (N, 4, 4) array
        Camera-to-world, OpenCV frame (e.g. :func:`~semstruct.render.object_views.sample_orbit`).
    K : (3, 3) array
        Intrinsics of a ``width × height`` image.
    width, height : int

    Returns
    -------
    color : (N, H, W, 3) uint8
        :func:`~semstruct.render.object_views.render_object` of each pose (white background).
    part_ids : (N, H, W) int16
        ``obj.face_parts`` of the face each pixel ray hits first, −1 on a miss: the
        per-view ground-truth masks ``S_i`` of §5.3.1 are ``part_ids == k``.
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses must have shape (N, 4, 4), got {poses.shape}")
    color = np.empty((len(poses), height, width, 3), dtype=np.uint8)
    part_ids = np.empty((len(poses), height, width), dtype=np.int16)
    for i, pose in enumerate(poses):
        color[i] = render_object(obj, K, pose, width, height)[0]
        face = cast_pixels(obj, K, pose, width, height)[0]
        part_ids[i] = np.where(face >= 0, obj.face_parts[np.maximum(face, 0)], -1).reshape(height, width)
    return color, part_ids


def parse_composite_spec(spec: str) -> tuple[str, tuple[str, ...]]:
    """``"support:item"`` or ``"support:item+item"`` → ``(support, items)``, checked like :func:`make_composite` checks them."""
    if not isinstance(spec, str) or spec.count(":") != 1:
        raise ValueError(f"scene must look like 'support:item' or 'support:item+item', got {spec!r}")
    support, joined = spec.split(":")
    if support not in SUPPORT_ITEMS:
        raise ValueError(f"scene {spec!r}: unknown support {support!r}; expected one of {SUPPORTS}")
    items = tuple(joined.split("+"))
    if any(i not in SUPPORT_ITEMS[support] for i in items) or len(set(items)) != len(items) or len(items) > MAX_ITEMS[support]:
        raise ValueError(
            f"scene {spec!r}: items must be distinct and among {SUPPORT_ITEMS[support]} for support {support!r}, at most {MAX_ITEMS[support]}"
        )
    return support, items
