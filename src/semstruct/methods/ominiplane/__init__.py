"""OminiPlane (§7.1): plane detection queries over a point cloud from a geometric prior, then detection-guided RANSAC.

Modules:

* :mod:`~semstruct.methods.ominiplane.artifacts` — The §7.1 query network as a model file: saved by the Chapter 7 notebook, read by ``semstruct planes``.
* :mod:`~semstruct.methods.ominiplane.evaluation` — Scoring a plane reconstruction of one observed cloud with the shared plane metrics.
* :mod:`~semstruct.methods.ominiplane.model` — OminiPlane (§7.1): detection queries over a point cloud, then detection-guided RANSAC.

The names below are the package's public API (``from semstruct.methods.ominiplane import …``),
each loaded from its module on first use.
"""

from semstruct.core.lazy_api import lazy_api

__getattr__, __dir__, __all__ = lazy_api(
    __name__,
    {
        "PlaneEvalSettings": "evaluation",
        "RansacSettings": "model",
        "TrainSettings": "model",
        "evaluate_items": "evaluation",
        "load_query_net": "artifacts",
        "ominiplane_predict": "model",
        "save_query_net": "artifacts",
        "train_query_net": "model",
    },
)
