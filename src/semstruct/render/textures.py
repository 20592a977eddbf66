"""View-consistent procedural textures for the synthetic indoor scenes.

A colour is a deterministic function of the *world* position of a surface point and the
material id of the face it lies on, never of the camera. The same point therefore has the
same colour in every view, which is what photometric losses, multi-view consistency and
colour-based plane cues (§3.4, §7.1) need from synthetic RGB-D footage. There is no
view-dependent shading: the "lighting" is baked into the albedo patterns.

Patterns are built from lattice value noise (a fixed table of corner values, smooth
trilinear interpolation), so no random state is involved and results are identical on
every machine.
"""

from __future__ import annotations

import numpy as np

#: Material table: ``MATERIALS[i]`` is ``(name, pattern, base RGB)`` of material id ``i``.
MATERIALS: tuple[tuple[str, str, tuple[int, int, int]], ...] = (
    ("floor_planks", "planks", (150, 105, 65)),
    ("wall_plaster", "plaster", (214, 205, 188)),
    ("ceiling_white", "plaster", (236, 236, 230)),
    ("furniture_wood", "grain", (120, 78, 45)),
    ("painted_board", "plaster", (72, 110, 150)),
    ("fabric", "weave", (160, 55, 60)),
    ("metal", "brushed", (150, 152, 158)),
    ("plastic", "speckle", (60, 150, 90)),
    ("door_panel", "grain", (175, 140, 95)),
    ("floor_tiles", "checker", (185, 185, 175)),
    ("lamp_shade", "weave", (235, 215, 150)),
    ("ceramic", "speckle", (90, 70, 150)),
)

#: Material ids by name, e.g. ``MATERIAL_IDS["wall_plaster"] == 1``.
MATERIAL_IDS: dict[str, int] = {name: i for i, (name, _, _) in enumerate(MATERIALS)}

_BASE = np.array([m[2] for m in MATERIALS], dtype=np.float64) / 255.0


_PERIOD = 64  # lattice period of the noise table, cells per axis
# A fixed table of lattice values: PCG64 with a fixed seed is stable across numpy versions
# and platforms, so colours are identical everywhere. Gathering from it is ~3× faster than
# hashing lattice coordinates on the fly.
_TABLE = np.random.Generator(np.random.PCG64(20240531)).random(_PERIOD**3, dtype=np.float32)
_WARM = np.array([1.0, -0.3, -1.0], dtype=np.float32)  # direction of the slow hue drift


def value_noise(points: np.ndarray, frequency: float, seed: int = 0) -> np.ndarray:
    """Smooth 3D value noise (P,) float32 in [0, 1) at ``points`` (P, 3), lattice spacing ``1/frequency`` metres.

    Lattice corners take values from a fixed random table (period 64 cells per axis,
    shifted by ``seed``), blended with smoothstep weights, so the noise is C1 and has no
    visible grid seams. At integer lattice points it returns the corner value itself.
    """
    p = (np.asarray(points, dtype=np.float64) * frequency).astype(np.float32)
    cell = np.floor(p)
    f = p - cell
    f = f * f * (3.0 - 2.0 * f)
    c = cell.astype(np.int32) + np.array([17, 31, 47], dtype=np.int32) * np.int32(seed % 64)
    m = _PERIOD - 1
    ix = [(c[:, 0] + o) & m for o in (0, 1)]
    iy = [((c[:, 1] + o) & m) * _PERIOD for o in (0, 1)]
    iz = [((c[:, 2] + o) & m) * _PERIOD**2 for o in (0, 1)]
    lerp_y = []
    for dx in (0, 1):
        lerp_z = []
        for dy in (0, 1):
            xy = ix[dx] + iy[dy]
            v0, v1 = _TABLE[xy + iz[0]], _TABLE[xy + iz[1]]
            lerp_z.append(v0 + (v1 - v0) * f[:, 2])
        lerp_y.append(lerp_z[0] + (lerp_z[1] - lerp_z[0]) * f[:, 1])
    return lerp_y[0] + (lerp_y[1] - lerp_y[0]) * f[:, 0]


def _pattern(name: str, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Brightness factor (P,) around 1 and a slow hue field (P,) in [0, 1) of pattern ``name`` at ``p`` (P, 3).

    ``p`` is float32 (millimetre-exact within tens of metres, plenty for albedo) for speed.
    """
    if name == "plaster":
        coarse = value_noise(p, 1.5, 1)
        return 0.85 + 0.2 * coarse + 0.12 * value_noise(p, 17.0, 2), coarse
    if name == "planks":
        # 15 cm planks along world x; each plank section its own tone, grain along the plank.
        plank = np.floor(p[:, 1] / 0.15)
        section = np.column_stack([plank, np.floor(p[:, 0] / 1.2 + 0.37 * plank), np.zeros(len(p), np.float32)])
        tone = value_noise(section, 1.0, 3)  # integer points: a constant per plank section
        warp = value_noise(p * np.array([0.3, 1.0, 1.0], np.float32), 4.0, 4)
        grain = 0.5 + 0.5 * np.sin(60.0 * p[:, 1] + 8.0 * warp)
        seam = np.where(np.abs(p[:, 1] / 0.15 - np.round(p[:, 1] / 0.15)) < 0.04, 0.6, 1.0)
        return (0.75 + 0.35 * tone + 0.12 * grain) * seam, tone
    if name == "grain":
        # Wood grain: rings around a vertical axis, distorted by noise.
        warp = value_noise(p, 2.0, 5)
        r = np.hypot(p[:, 0], p[:, 1]) + 0.4 * warp + 0.3 * p[:, 2]
        return 0.8 + 0.25 * (0.5 + 0.5 * np.sin(90.0 * r)), warp
    if name == "weave":
        s = np.sin(80.0 * (p[:, 0] + p[:, 1])) * np.sin(80.0 * (p[:, 2] - p[:, 0] + p[:, 1]))
        coarse = value_noise(p, 5.0, 7)
        return 0.85 + 0.12 * s + 0.2 * coarse, coarse
    if name == "brushed":
        streaks = value_noise(p * np.array([40.0, 1.0, 40.0], np.float32), 1.0, 8)
        return 0.8 + 0.3 * streaks, streaks
    if name == "speckle":
        coarse = value_noise(p, 3.0, 10)
        return 0.75 + 0.3 * value_noise(p, 25.0, 9) + 0.1 * coarse, coarse
    if name == "checker":
        q = np.floor(p / 0.5).astype(np.int64)
        coarse = value_noise(p, 10.0, 11)
        return np.where((q[:, 0] + q[:, 1] + q[:, 2]) % 2 == 0, 1.05, 0.65) + 0.1 * coarse, coarse
    raise ValueError(f"unknown texture pattern {name!r}")


def procedural_color(points: np.ndarray, materials: np.ndarray) -> np.ndarray:
    """Colour of surface points from their world position and material id.

    Parameters
    ----------
    points : (P, 3) float array
        World coordinates in metres.
    materials : (P,) int array
        Indices into :data:`MATERIALS`.

    Returns
    -------
    (P, 3) uint8
        RGB colours; a deterministic function of ``(point, material)`` only.
    """
    points = np.asarray(points, dtype=np.float64)
    materials = np.asarray(materials)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (P, 3), got {points.shape}")
    if materials.shape != (len(points),):
        raise ValueError(f"materials must have shape ({len(points)},), got {materials.shape}")
    if len(materials) and (materials.min() < 0 or materials.max() >= len(MATERIALS)):
        raise ValueError(f"material ids must be in [0, {len(MATERIALS) - 1}]")
    rgb = np.zeros((len(points), 3))
    for m in np.unique(materials):
        sel = materials == m
        factor, hue = _pattern(MATERIALS[m][1], points[sel].astype(np.float32))
        # A slight warm/cool drift so large surfaces are not a single flat hue.
        rgb[sel] = _BASE[m] * factor[:, None] * (1.0 + 0.12 * (hue[:, None] - 0.5) * _WARM)
    return np.clip(np.round(rgb * 255.0), 0, 255).astype(np.uint8)
