"""The blueprint of the §7.1 recording: per room and input setup, the GT planes beside each method's.

Under ``ominiplane/room<s>/``: ``gt/mesh`` (the closed room mesh, not shown by the layout: seen
from outside it hides everything inside) and per setup ``<setup>/{gt,ominiplane,seq_ransac}/points``
(the observed cloud coloured by GT or predicted plane ids), ``<setup>/<method>/polygons`` and
the setup's cameras (``camera`` on the ``frame`` timeline for the monocular video, ``camera_<i>``
for the fixed views). ``training/loss`` is the detection-query training curve on ``step``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import rerun.blueprint as rrb

from semstruct.viz.blueprint import side_by_side

__all__ = ["chapter_layout"]

METHOD_ENTITIES = {"OminiPlane": "ominiplane", "Seq-RANSAC": "seq_ransac"}


def chapter_layout(setups: Mapping[str, Sequence[str]], *, loss: str | None = "training/loss") -> rrb.Tabs:
    """Tabs per room and setup: GT planes | OminiPlane | Seq-RANSAC (3D, each with the cameras), the camera images below.

    Parameters
    ----------
    setups : Mapping[str, Sequence[str]]
        ``ominiplane/room<s>/<setup>`` → the camera entity names under it.
    loss : str, optional
        the training curve's entity; it gets the last tab.

    Returns
    -------
    rerun.blueprint.Tabs
        for :func:`semstruct.viz.blueprint.send_layout` on the ``frame`` timeline.
    """
    tabs = []
    for origin, cameras in setups.items():
        parts = {"GT planes": ["gt/points", *cameras], **{label: [entity, *cameras] for label, entity in METHOD_ENTITIES.items()}}
        images = [rrb.Spatial2DView(name=f"input {c}", origin=f"{origin}/{c}") for c in cameras[:6]]
        tabs.append(rrb.Vertical(side_by_side(origin, parts), rrb.Horizontal(*images), row_shares=[3, 1], name=origin.split("/", 1)[-1]))
    if loss is not None:
        tabs.append(rrb.TimeSeriesView(name="detection-query training loss (step)", origin=loss))
    return rrb.Tabs(*tabs)
