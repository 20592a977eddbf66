"""PlanarRecon (Xie et al. 2022), the baseline of Chapter 2: mean-shift plane grouping per fragment and heuristic tracking.

Modules:

* :mod:`~semstruct.methods.planarrecon.clustering` — PlanarRecon's per-fragment plane instance grouping: mean-shift over per-voxel plane votes.
* :mod:`~semstruct.methods.planarrecon.tracking` — PlanarRecon's heuristic tracking and fusion of per-fragment planes into one scene.

The names below are the package's public API (``from semstruct.methods.planarrecon import …``),
each loaded from its module on first use.
"""

from semstruct.core.lazy_api import lazy_api

__getattr__, __dir__, __all__ = lazy_api(
    __name__,
    {
        "heuristic_track": "tracking",
        "mean_shift_planes": "clustering",
    },
)
