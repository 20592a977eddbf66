"""The blueprint of the Chapter 3 recording: the online run frame by frame, every room's final planes, the extra scenes.

Under ``planarnerf/set_<s>/room<i>/``: ``gt/points`` and ``final/planarnerf_{ss,s}`` (the two
label modes' final meshes, class ids = plane ids); the room of the logged online run also has,
on the ``frame`` timeline, ``camera`` (with its input image), ``rendered/{depth,planes}``
(the field's renders from that pose), ``memory_bank/{labelled_points,size}`` and ``mesh``
(the Fig. 3.1 snapshots). ``planarnerf/<layout>/`` holds the Fig. 3.7 scenes: ``mesh`` and
``trajectory/{estimated,given}``.
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from semstruct.viz.blueprint import side_by_side

__all__ = ["chapter_layout"]

_FINAL = {"GT planes": ["gt/points"], "PlanarNeRF-SS (final)": ["final/planarnerf_ss"], "PlanarNeRF-S (final)": ["final/planarnerf_s"]}


def chapter_layout(rooms: Sequence[str], online: str, scenes: Sequence[str] = ()) -> rrb.Tabs:
    """Tabs: the online run (3D above, input, rendered planes and depth and the memory-bank size below), each room, each scene.

    Parameters
    ----------
    rooms : Sequence[str]
        every room's entity path (``planarnerf/set_A/room0``).
    online : str
        the room whose online run was logged on the ``frame`` timeline.
    scenes : Sequence[str], optional
        the Fig. 3.7 scenes' entity paths (``planarnerf/replica``).

    Returns
    -------
    rerun.blueprint.Tabs
        for :func:`semstruct.viz.blueprint.send_layout` on the ``frame`` timeline.
    """
    live = rrb.Vertical(
        side_by_side(online, {"GT planes": ["gt/points"], "mesh so far, memory bank, camera (frame)": ["mesh", "memory_bank/labelled_points", "camera"],
                              **{k: v for k, v in _FINAL.items() if k != "GT planes"}}),
        rrb.Horizontal(
            rrb.Spatial2DView(name="input frame", origin=f"{online}/camera"),
            rrb.Spatial2DView(name="rendered planes", origin=f"{online}/rendered/planes"),
            rrb.Spatial2DView(name="rendered depth", origin=f"{online}/rendered/depth"),
            rrb.TimeSeriesView(name="planes in the memory bank", origin=f"{online}/memory_bank/size"),
        ),
        name=f"online run: {online.split('/', 1)[-1]}",
    )
    tabs = [live] + [rrb.Vertical(side_by_side(room, _FINAL), name=room.split("/", 1)[-1]) for room in rooms if room != online]
    tabs += [
        rrb.Spatial3DView(name=f"{scene.rsplit('/', 1)[-1]}: mesh, trajectory estimated (red) and given (blue)", origin=scene) for scene in scenes
    ]
    return rrb.Tabs(*tabs)
