"""Procedural objects with a canonical front and back (Ch. 4 stand-in for MVImgNet objects).

OrientDream (§4.3) is about the Janus problem: a text-to-3D model that does not know which
way it is looking paints a face on every side. That can only be seen on objects with a
recognisable front, so every object here has one: creatures and birds look forward (eyes,
nose, beak at the front, tail at the back), cars have their windshield and headlights at
the front, chairs their backrest at the back, and so on (:data:`FRONT_PARTS`,
:data:`BACK_PARTS`).

Canonical pose, the same for every object (as COLMAP normalisation gives MVImgNet's
objects a consistent frame): the object faces **+y**, up is **+z**, its own right-hand
side is +x, the centre of its bounding box is the origin and it is scaled so that its
farthest vertex lies on the unit sphere. A camera at azimuth 0 on the +y axis therefore
always sees the front.

Objects are unions of closed trimesh primitives (spheres, capsules, boxes, cylinders,
cones, a torus); the union is not booleaned, so the mesh is watertight part by part (every
edge has exactly two faces) with parts interpenetrating where they join.
"""

from __future__ import annotations

import numpy as np
import trimesh

from semstruct.types.procedural_object import CATEGORIES, ProceduralObject

FRONT_PARTS = {
    "bunny": ("eyes", "nose"),
    "cat": ("eyes", "nose"),
    "dog": ("eyes", "nose"),
    "bird": ("eyes", "beak"),
    "car": ("windshield", "headlights"),
    "chair": ("front_legs",),
    "lamp": ("shade", "bulb"),
    "mug": ("logo",),
}
"""Parts of each category that lie in front (centroid y > 0 in the canonical pose)."""

BACK_PARTS = {
    "bunny": ("tail",),
    "cat": ("tail",),
    "dog": ("tail",),
    "bird": ("tail",),
    "car": ("taillights",),
    "chair": ("backrest", "back_legs"),
    "lamp": ("pole",),
    "mug": (),
}
"""Parts of each category that lie behind (centroid y < 0 in the canonical pose)."""

#: Named body colours (RGB); captions use the name.
PALETTE = {
    "red": (200, 40, 40),
    "orange": (230, 130, 30),
    "yellow": (230, 200, 40),
    "green": (60, 160, 70),
    "blue": (50, 90, 200),
    "purple": (130, 60, 170),
    "pink": (235, 140, 180),
    "brown": (130, 85, 50),
    "white": (235, 235, 230),
    "grey": (130, 130, 135),
    "black": (40, 40, 45),
    "wooden": (165, 115, 65),
}

_BODY_COLOURS = {
    "bunny": ("white", "brown", "grey", "pink", "black", "orange"),
    "cat": ("orange", "black", "white", "grey", "brown"),
    "dog": ("brown", "black", "white", "grey", "yellow"),
    "bird": ("red", "blue", "yellow", "green", "black", "orange"),
    "car": ("red", "blue", "yellow", "green", "white", "black", "grey"),
    "chair": ("wooden", "red", "blue", "green", "black", "white"),
    "lamp": ("red", "blue", "green", "yellow", "black", "white"),
    "mug": ("red", "blue", "green", "yellow", "white", "black", "pink"),
}
_PATTERNS = ("plain", "striped", "spotted")
_PATTERN_P = (0.6, 0.2, 0.2)
_SPHERE_SUBDIV = 2
_SECTIONS = 16
_COLOUR_JITTER = 12  # ± per channel, so two "red" objects are not identical
_HEADLIGHT, _TAILLIGHT = (255, 250, 190), (220, 20, 20)


class _Parts:
    """Accumulates closed primitives, each with a part name and an RGB colour."""

    def __init__(self) -> None:
        self.pieces: list[tuple[trimesh.Trimesh, str, np.ndarray]] = []

    def add(self, mesh: trimesh.Trimesh, part: str, colour) -> None:
        self.pieces.append((mesh, part, np.asarray(colour, dtype=np.float64)))

    def sphere(self, centre, radii, part: str, colour) -> None:
        """Ellipsoid with semi-axes ``radii`` (3,) along x, y, z."""
        m = trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIV)
        m.apply_scale(np.broadcast_to(np.asarray(radii, float), 3))
        self.add(m.apply_translation(centre), part, colour)

    def capsule(self, a, b, radius: float, part: str, colour) -> None:
        """Capsule whose axis runs from point ``a`` to point ``b``."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        m = trimesh.creation.capsule(height=np.linalg.norm(b - a), radius=radius, count=[10, 10])
        m.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], b - a))
        self.add(m.apply_translation((a + b) / 2), part, colour)

    def cylinder(self, a, b, radius: float, part: str, colour) -> None:
        """Closed cylinder from point ``a`` to point ``b``."""
        m = trimesh.creation.cylinder(radius=radius, segment=[a, b], sections=_SECTIONS)
        self.add(m.subdivide(), part, colour)

    def cone(self, base, tip, radius: float, part: str, colour) -> None:
        """Closed cone with its base circle centred at ``base`` and its apex at ``tip``."""
        base, tip = np.asarray(base, float), np.asarray(tip, float)
        m = trimesh.creation.cone(radius=radius, height=np.linalg.norm(tip - base), sections=_SECTIONS)
        m.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], tip - base))
        self.add(m.apply_translation(base), part, colour)

    def box(self, centre, extents, part: str, colour, tilt_x: float = 0.0) -> None:
        """Box of ``extents`` (3,), rotated by ``tilt_x`` radians about the x axis, centred at ``centre``."""
        # Subdivided so that stripes and spots have faces to land on.
        m = trimesh.creation.box(extents=extents).subdivide().subdivide()
        m.apply_transform(trimesh.transformations.rotation_matrix(tilt_x, [1, 0, 0]))
        self.add(m.apply_translation(centre), part, colour)

    def torus(self, centre, major: float, minor: float, part: str, colour) -> None:
        """Torus in the ``x–z`` plane (axis along y) centred at ``centre``."""
        m = trimesh.creation.torus(major_radius=major, minor_radius=minor, major_sections=16, minor_sections=8)
        m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        self.add(m.apply_translation(centre), part, colour)

    def build(self) -> tuple[trimesh.Trimesh, np.ndarray, np.ndarray, tuple[str, ...]]:
        """Mesh (normalised to the canonical pose), face colours (F, 3) float, face parts (F,), part names."""
        names = tuple(dict.fromkeys(p[1] for p in self.pieces))
        offsets = np.cumsum([0] + [len(m.vertices) for m, _, _ in self.pieces])
        vertices = np.concatenate([m.vertices for m, _, _ in self.pieces])
        faces = np.concatenate([m.faces + o for (m, _, _), o in zip(self.pieces, offsets)])
        colours = np.concatenate([np.tile(c, (len(m.faces), 1)) for m, _, c in self.pieces])
        parts = np.concatenate([np.full(len(m.faces), names.index(p), np.int32) for m, p, _ in self.pieces])
        vertices = vertices - (vertices.min(0) + vertices.max(0)) / 2
        vertices = vertices / np.linalg.norm(vertices, axis=1).max()
        return trimesh.Trimesh(vertices, faces, process=False), colours, parts, names


def _jitter(rng: np.random.Generator, name: str) -> np.ndarray:
    return np.clip(np.asarray(PALETTE[name], float) + rng.uniform(-_COLOUR_JITTER, _COLOUR_JITTER, 3), 0, 255)


def _darker(colour: np.ndarray, factor: float) -> np.ndarray:
    return colour * factor


def _creature(category: str, rng: np.random.Generator, body: np.ndarray, p: _Parts) -> None:
    """Quadruped: body along y, head at the front (+y), tail at the back (−y), legs down."""
    length = {"bunny": 0.45, "cat": 0.55, "dog": 0.6}[category] * rng.uniform(0.9, 1.1)
    width, height = length * rng.uniform(0.5, 0.6), length * rng.uniform(0.5, 0.6)
    leg_len = {"bunny": 0.12, "cat": 0.3, "dog": 0.35}[category] * rng.uniform(0.85, 1.15)
    z_body = leg_len + height * 0.6
    p.sphere((0, 0, z_body), (width, length, height), "body", body)
    r_head = length * {"bunny": 0.55, "cat": 0.5, "dog": 0.5}[category] * rng.uniform(0.9, 1.1)
    head = np.array([0.0, length * 0.95, z_body + height * 0.9])
    p.sphere(head, r_head, "head", body)
    eye_colour = (20, 20, 20) if body.mean() > 90 else (240, 220, 60)
    for sx in (-1, 1):
        p.sphere(head + r_head * np.array([0.4 * sx, 0.82, 0.3]), r_head * 0.18, "eyes", eye_colour)
    nose_colour = (240, 120, 150) if category != "dog" else (25, 20, 20)
    if category == "dog":
        muzzle = head + r_head * np.array([0, 0.8, -0.3])
        p.sphere(muzzle, r_head * np.array([0.45, 0.55, 0.4]), "head", body)
        p.sphere(muzzle + r_head * np.array([0, 0.55, 0.1]), r_head * 0.16, "nose", nose_colour)
    else:
        p.sphere(head + r_head * np.array([0, 0.97, 0.0]), r_head * 0.13, "nose", nose_colour)
    ear_colour = _darker(body, 0.8)
    for sx in (-1, 1):
        if category == "bunny":
            base = head + r_head * np.array([0.4 * sx, -0.1, 0.8])
            tip = base + np.array([0.15 * sx, -0.1, 1.0]) * r_head * rng.uniform(1.6, 2.2)
            p.capsule(base, tip, r_head * 0.22, "ears", ear_colour)
        elif category == "cat":
            base = head + r_head * np.array([0.5 * sx, 0.0, 0.7])
            p.cone(base, base + r_head * np.array([0.15 * sx, 0, 0.7]), r_head * 0.35, "ears", ear_colour)
        else:
            side = head + r_head * np.array([0.95 * sx, -0.1, 0.1])
            p.sphere(side, r_head * np.array([0.2, 0.35, 0.6]), "ears", ear_colour)
    for sx in (-1, 1):
        for sy in (-1, 1):
            top = np.array([sx * width * 0.6, sy * length * 0.6, z_body])
            p.capsule(top, top * [1, 1, 0] + [0, 0, leg_len * 0.3], width * 0.25, "legs", body)
    rump = np.array([0.0, -length, z_body + height * 0.2])
    if category == "bunny":
        p.sphere(rump + [0, -0.05, 0], length * 0.28, "tail", (245, 245, 240))
    else:
        up = 0.9 if category == "cat" else 0.5
        tail_len = length * (1.2 if category == "cat" else 0.8) * rng.uniform(0.8, 1.2)
        p.capsule(rump, rump + tail_len * np.array([0, -np.sqrt(1 - up**2), up]), length * 0.08, "tail", body)


def _bird(rng: np.random.Generator, body: np.ndarray, p: _Parts) -> None:
    length = 0.5 * rng.uniform(0.9, 1.1)
    p.sphere((0, 0, 0.35), (length * 0.55, length, length * 0.6), "body", body)
    r_head = length * 0.45
    head = np.array([0.0, length * 0.85, 0.35 + length * 0.7])
    p.sphere(head, r_head, "head", body)
    for sx in (-1, 1):
        p.sphere(head + r_head * np.array([0.55 * sx, 0.7, 0.25]), r_head * 0.16, "eyes", (20, 20, 20))
    beak_base = head + [0, r_head * 0.8, -r_head * 0.1]
    beak_tip = beak_base + [0, r_head * rng.uniform(0.8, 1.3), -r_head * 0.2]
    p.cone(beak_base, beak_tip, r_head * 0.3, "beak", (240, 150, 30))
    for sx in (-1, 1):
        wing = (sx * length * 0.55, -length * 0.1, 0.4)
        p.sphere(wing, (0.06, length * 0.75, length * 0.35), "wings", _darker(body, 0.75))
    tail_root = np.array([0, -length * 0.8, 0.4])
    tail = (length * 0.45, length * 0.8, 0.04)
    p.box(tail_root + [0, -length * 0.35, 0.1], tail, "tail", _darker(body, 0.7), tilt_x=-0.35)
    for sx in (-1, 1):
        p.cylinder((sx * 0.1, 0.05, 0.0), (sx * 0.1, 0.05, 0.2), 0.025, "legs", (230, 150, 40))


def _car(rng: np.random.Generator, body: np.ndarray, p: _Parts) -> None:
    length, width, h = rng.uniform(1.6, 2.0), rng.uniform(0.8, 0.95), rng.uniform(0.35, 0.45)
    wheel_r = 0.2
    z0 = wheel_r * 0.9
    p.box((0, 0, z0 + h / 2), (width, length, h), "body", body)
    cabin_len, cabin_h = length * rng.uniform(0.45, 0.55), rng.uniform(0.3, 0.4)
    cabin_y = -length * 0.08
    p.box((0, cabin_y, z0 + h + cabin_h / 2), (width * 0.85, cabin_len, cabin_h), "cabin", _darker(body, 0.85))
    # Windshield: a thin slanted glass slab leaning back from the cabin's front edge.
    tilt = 0.6
    front = cabin_y + cabin_len / 2
    glass = (width * 0.8, 0.03, cabin_h / np.cos(tilt))
    p.box((0, front + 0.07, z0 + h + cabin_h / 2 - 0.02), glass, "windshield", (150, 200, 235), tilt_x=-tilt)
    for sx in (-1, 1):
        p.box((sx * width * 0.33, length / 2, z0 + h * 0.6), (width * 0.2, 0.04, h * 0.25), "headlights", _HEADLIGHT)
        p.box((sx * width * 0.35, -length / 2, z0 + h * 0.65), (width * 0.18, 0.04, h * 0.2), "taillights", _TAILLIGHT)
        for sy in (-1, 1):
            c = np.array([sx * width / 2, sy * length * 0.32, wheel_r])
            p.cylinder(c - [0.09 * sx, 0, 0], c + [0.06 * sx, 0, 0], wheel_r, "wheels", (30, 30, 30))


def _chair(rng: np.random.Generator, body: np.ndarray, p: _Parts) -> None:
    w, d, seat_z, t = rng.uniform(0.8, 1.0), rng.uniform(0.8, 1.0), rng.uniform(0.8, 1.0), 0.08
    leg = 0.08
    p.box((0, 0, seat_z), (w, d, t), "seat", body)
    back_h = rng.uniform(0.8, 1.1)
    p.box((0, -d / 2 + t / 2, seat_z + t / 2 + back_h / 2), (w, t, back_h), "backrest", body)
    legs = _darker(body, 0.75)
    for sx in (-1, 1):
        for sy, part in ((1, "front_legs"), (-1, "back_legs")):
            x, y = sx * (w / 2 - leg), sy * (d / 2 - leg)
            p.box((x, y, (seat_z - t / 2) / 2), (leg, leg, seat_z - t / 2), part, legs)


def _lamp(rng: np.random.Generator, body: np.ndarray, p: _Parts) -> None:
    """Desk lamp: pole at the back, arm reaching forward, shade and bulb at the front."""
    pole_y, h = -0.35, rng.uniform(1.2, 1.5)
    reach = rng.uniform(0.6, 0.8)
    p.cylinder((0, -0.1, 0), (0, -0.1, 0.06), rng.uniform(0.3, 0.4), "base", _darker(body, 0.6))
    p.cylinder((0, pole_y, 0.05), (0, pole_y, h), 0.04, "pole", (170, 170, 175))
    p.cylinder((0, pole_y, h), (0, pole_y + reach, h), 0.035, "arm", (170, 170, 175))
    shade_top = np.array([0, pole_y + reach, h + 0.02])
    p.cone(shade_top - [0, 0, 0.35], shade_top, 0.25, "shade", body)
    p.sphere(shade_top - [0, 0, 0.33], 0.09, "bulb", (255, 245, 170))


def _mug(rng: np.random.Generator, body: np.ndarray, p: _Parts) -> None:
    """Mug with the handle on its right-hand side (+x) and a logo on the front (+y)."""
    r, h = rng.uniform(0.35, 0.45), rng.uniform(0.8, 1.1)
    p.cylinder((0, 0, 0), (0, 0, h), r, "cup", body)
    p.cylinder((0, 0, h - 0.04), (0, 0, h + 0.001), r * 0.85, "coffee", (70, 40, 20))
    p.torus((r + 0.12, 0, h * 0.5), h * 0.25, 0.05, "handle", body)
    logo = (255 - body) * 0.8 + 25
    p.box((0, r, h * 0.5), (r * 0.9, 0.05, h * 0.35), "logo", logo)


def _pattern_colours(
    pattern: str, rng: np.random.Generator, centroids: np.ndarray, base: np.ndarray
) -> np.ndarray:
    """(P, 3) colours of body faces with centroids (P, 3): stripes across the front–back axis or random spots."""
    if pattern == "plain":
        return np.tile(base, (len(centroids), 1))
    if pattern == "striped":
        period = rng.uniform(0.12, 0.2)
        on = np.floor(centroids[:, 1] / period).astype(int) % 2 == 0
    else:
        centres = centroids[rng.choice(len(centroids), size=min(len(centroids), 6), replace=False)]
        dist = np.linalg.norm(centroids[:, None] - centres[None], axis=2).min(1)
        on = dist < rng.uniform(0.08, 0.14)
    accent = _darker(base, 0.45) if base.mean() > 90 else np.minimum(base + 110, 255)
    return np.where(on[:, None], accent, base)


_MAKERS = {"bird": _bird, "car": _car, "chair": _chair, "lamp": _lamp, "mug": _mug}
# The part that carries the object's colour, pattern and caption.
_PATTERNED_PART = {
    "bunny": "body", "cat": "body", "dog": "body", "bird": "body",
    "car": "body", "chair": "seat", "lamp": "shade", "mug": "cup",
}


def make_object(category: str, rng: np.random.Generator) -> ProceduralObject:
    """A random object of ``category`` in the canonical pose (front +y, up +z, inside the unit sphere).

    Proportions, the body colour (from :data:`PALETTE`) and a body pattern (plain 60 %,
    striped 20 %, spotted 20 %; wooden chairs get wood grain stripes) are drawn from
    ``rng``, the only source of randomness. The caption names the pattern, colour and
    category: ``"a red bunny"``, ``"a spotted white dog"``, ``"a wooden chair"``.
    """
    if category not in CATEGORIES:
        raise ValueError(f"unknown category {category!r}; expected one of {CATEGORIES}")
    colour_name = str(rng.choice(_BODY_COLOURS[category]))
    pattern = str(rng.choice(_PATTERNS, p=_PATTERN_P))
    if colour_name == "wooden":
        pattern = "grain"
    body = _jitter(rng, colour_name)
    parts = _Parts()
    if category in ("bunny", "cat", "dog"):
        _creature(category, rng, body, parts)
    else:
        _MAKERS[category](rng, body, parts)
    mesh, colours, face_parts, names = parts.build()

    target = face_parts == names.index(_PATTERNED_PART[category])
    centroids = mesh.triangles_center[target]
    if pattern == "grain":
        # Wood grain: thin alternating bands along x.
        on = np.floor(centroids[:, 0] / 0.05).astype(int) % 2 == 0
        colours[target] = np.where(on[:, None], _darker(body, 0.85), body)
    else:
        colours[target] = _pattern_colours(pattern, rng, centroids, body)
    adjective = "" if pattern in ("plain", "grain") else pattern + " "
    words = f"{adjective}{colour_name} {category}"
    article = "an" if words[0] in "aeiou" else "a"
    return ProceduralObject(
        mesh=mesh,
        face_colors=np.clip(np.round(colours), 0, 255).astype(np.uint8),
        face_parts=face_parts,
        part_names=names,
        category=category,
        caption=f"{article} {words}",
    )


def random_object(rng: np.random.Generator, categories: tuple[str, ...] = CATEGORIES) -> ProceduralObject:
    """:func:`make_object` of a category drawn uniformly from ``categories``."""
    return make_object(str(rng.choice(categories)), rng)


def plain_textures(obj: ProceduralObject) -> ProceduralObject:
    """``obj`` with every part in one colour (its faces' median): no stripes, spots or grain.

    The simplified look of synthetic 3D-asset renders (Objaverse, which MVDream fine-tunes
    on, §4.4.5) next to the textured "captured" objects. Shape and parts are kept; the
    caption loses its pattern word (``"a striped orange cat"`` → ``"an orange cat"``).
    """
    colours = obj.face_colors.copy()
    for part in np.unique(obj.face_parts):
        faces = obj.face_parts == part
        colours[faces] = np.median(obj.face_colors[faces], axis=0).astype(np.uint8)
    words = [w for w in obj.caption.split()[1:] if w not in _PATTERNS]
    caption = f"{'an' if words[0][0] in 'aeiou' else 'a'} {' '.join(words)}"
    return ProceduralObject(obj.mesh, colours, obj.face_parts, obj.part_names, obj.category, caption)
