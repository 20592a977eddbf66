"""Rerun recordings with the workspace conventions.

One ``.rrd`` per chapter at ``reports/<chapter>/<chapter>.rrd``; the world is right-handed,
Z up, metres; entity paths ``<experiment>/<scene>/{gt,pred,<method>}/…``; training curves on
a ``step`` timeline and online methods on a ``frame`` timeline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr


def open_recording(output_dir: str | Path, chapter: str) -> rr.RecordingStream:
    """A recording stream saving to ``<output_dir>/<chapter>.rrd``, world Z up (right-handed).

    The recording id is the chapter name, so two runs of one chapter are the same recording
    in the viewer and replace each other. Call :func:`close_recording` at the end: the file's
    footer (which readers need to index it) is written then.
    """
    path = Path(output_dir) / f"{chapter}.rrd"
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(f"semstruct_{chapter}", recording_id=chapter)
    rec.save(str(path))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return rec


def close_recording(rec: rr.RecordingStream) -> None:
    """Flush and finish the file of a recording opened with :func:`open_recording`."""
    rec.flush()
    rec.disconnect()


def log_wireframe(
    rec: rr.RecordingStream,
    entity: str,
    vertices: np.ndarray,
    edges: np.ndarray,
    *,
    colors: np.ndarray | None = None,
    radius: float = 0.03,
    static: bool = True,
) -> None:
    """Log a wireframe as ``LineStrips3D`` (one two-point strip per edge) plus its vertices.

    Parameters
    ----------
    vertices : np.ndarray
        (N, 3) metres.
    edges : np.ndarray
        (M, 2) vertex indices.
    colors : np.ndarray, optional
        (M, 3) or (M, 4) uint8 per edge, or one RGB(A) colour for all.
    """
    vertices = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
    edges = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    strips = vertices[edges] if len(edges) else np.zeros((0, 2, 3), np.float32)
    rec.log(f"{entity}/edges", rr.LineStrips3D(strips, colors=colors, radii=radius), static=static)
    rec.log(f"{entity}/vertices", rr.Points3D(vertices, radii=radius * 2), static=static)


def log_scalar_curve(rec: rr.RecordingStream, entity: str, values: np.ndarray, timeline: str = "step") -> None:
    """Log a curve ``values[i]`` at ``timeline = i`` as ``Scalars`` in one call."""
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(timeline, sequence=np.arange(len(values)))],
        columns=rr.Scalars.columns(scalars=values),
    )


def entity_paths(path: str | Path) -> list[str]:
    """Entity paths stored in a recording file, read back with ``rerun.chunk.RrdReader``."""
    from rerun.chunk import RrdReader

    return sorted(str(p) for p in RrdReader(str(path)).store().schema().entity_paths())
