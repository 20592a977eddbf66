"""Wavefront OBJ wireframes, the format Building3D stores its roof wireframes in (§7.2.2, Pool 2).

Only two records matter: ``v x y z`` (a vertex; extra numbers such as ``w`` or colours are
ignored) and ``l i j ...`` (a polyline through 1-based vertex indices, read as the edges of
consecutive pairs; a negative index ``-k`` is the k-th most recently defined vertex, and
``i/t`` texture suffixes are ignored). Comments (``#`` to end of line), blank lines and
every other record (``vn``, ``vt``, ``f``, ``o``, ``g``, ...) are skipped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from semstruct.core.text import read_utf8
from semstruct.types.wireframe import Wireframe


class ObjWireframeError(ValueError):
    """A malformed OBJ wireframe; the message starts with ``path:line:``."""


def _parse_index(token: str, n_defined: int, where: str) -> int:
    """0-based index of an ``l`` token, given ``n_defined`` vertices read so far."""
    head = token.split("/", 1)[0]
    try:
        index = int(head)
    except ValueError:
        raise ObjWireframeError(f"{where}: non-numeric vertex index {token!r}") from None
    if index == 0:
        raise ObjWireframeError(f"{where}: vertex index 0 is invalid (OBJ indices start at 1)")
    if index < 0:
        if -index > n_defined:
            raise ObjWireframeError(
                f"{where}: relative vertex index {index} out of range, only {n_defined} vertices defined so far"
            )
        return n_defined + index
    return index - 1


def read_obj_wireframe(path: str | Path) -> Wireframe:
    """Read the vertices and polylines of an OBJ file as a wireframe.

    Positive indices may refer to vertices defined later in the file; they are checked
    against the final vertex count. Edges keep file order and direction.

    Parameters
    ----------
    path : str or Path
        the ``.obj`` file.

    Returns
    -------
    Wireframe
        Wireframe with (N, 3) vertices and (M, 2) edges, one per consecutive index pair.

    Raises
    ------
    FileNotFoundError
        if ``path`` does not exist (the message names it).
    ObjWireframeError
        naming the file and line, for a ``v`` record without 3
        numbers, a non-numeric token, an ``l`` record with fewer than two indices, or
        an index out of range; naming the byte, for a file that is not UTF-8.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"OBJ wireframe not found: {path}")
    vertices: list[tuple[float, float, float]] = []
    edges: list[tuple[int, int]] = []
    edge_lines: list[int] = []
    for line_no, line in enumerate(read_utf8(path, ObjWireframeError).splitlines(), start=1):
        tokens = line.split("#", 1)[0].split()
        if not tokens:
            continue
        where = f"{path}:{line_no}"
        if tokens[0] == "v":
            if len(tokens) < 4:
                raise ObjWireframeError(f"{where}: 'v' record needs 3 coordinates, got {len(tokens) - 1}")
            try:
                xyz = tuple(float(t) for t in tokens[1:4])
            except ValueError:
                raise ObjWireframeError(f"{where}: non-numeric coordinate in {' '.join(tokens[1:4])!r}") from None
            if not np.all(np.isfinite(xyz)):
                raise ObjWireframeError(f"{where}: non-finite coordinate in {' '.join(tokens[1:4])!r}")
            vertices.append(xyz)
        elif tokens[0] == "l":
            if len(tokens) < 3:
                raise ObjWireframeError(
                    f"{where}: 'l' record needs at least 2 vertex indices, got {len(tokens) - 1}"
                )
            chain = [_parse_index(t, len(vertices), where) for t in tokens[1:]]
            edges.extend(zip(chain[:-1], chain[1:]))
            edge_lines.extend([line_no] * (len(chain) - 1))
    for (i, j), line_no in zip(edges, edge_lines):
        if max(i, j) >= len(vertices):
            raise ObjWireframeError(
                f"{path}:{line_no}: vertex index {max(i, j) + 1} out of range, "
                f"the file defines {len(vertices)} vertices"
            )
    return Wireframe(
        np.array(vertices, dtype=np.float64).reshape(-1, 3), np.array(edges, dtype=np.int64).reshape(-1, 2)
    )


def write_obj_wireframe(path: str | Path, wf: Wireframe, comment: str | None = None) -> None:
    """Write ``wf`` as ``v`` records (6 decimals, i.e. micrometres) and one ``l`` record per edge.

    Parameters
    ----------
    path : str or Path
        destination file (its directory must exist); overwritten.
    wf : Wireframe
        the wireframe.
    comment : str, optional
        optional text written first, each of its lines prefixed with ``# ``.
    """
    lines = [f"# {text}" for text in comment.splitlines()] if comment is not None else []
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in wf.vertices]
    lines += [f"l {i + 1} {j + 1}" for i, j in wf.edges]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
