"""PlanarNeRF (Chapter 3): online planar primitive learning in a neural field with a plane memory bank.

Modules:

* :mod:`~semstruct.methods.planarnerf.evaluation` — Scoring PlanarNeRF meshes (Tables 3.1–3.2): on Chapter 2's rooms and on any rendered walkthrough.
* :mod:`~semstruct.methods.planarnerf.field` — PlanarNeRF's neural field, SDF-based rendering and losses (§3.3.1–3.3.3, Eqs. (3.2)–(3.5)).
* :mod:`~semstruct.methods.planarnerf.memory_bank` — PlanarNeRF's global memory bank of §3.3.5, Eqs. (3.7)–(3.9).
* :mod:`~semstruct.methods.planarnerf.mesh` — PlanarNeRF meshes: marching cubes over the field's SDF with plane labels, culled to the views (§3.4.1).
* :mod:`~semstruct.methods.planarnerf.online` — PlanarNeRF's online learning loop (§3.3.2–3.3.5).
* :mod:`~semstruct.methods.planarnerf.plane_fitting` — The lightweight plane fitting module f_Θ of §3.3.4, Eq. (3.6).
* :mod:`~semstruct.methods.planarnerf.plots` — Chapter 3 figures: reconstruction progress (Fig. 3.1), ablation curves (Figs. 3.6, 3.8), scene panels (Fig. 3.7).
* :mod:`~semstruct.methods.planarnerf.runs` — One PlanarNeRF experiment end to end: online run, mesh, culling, scores, time and memory (Chapter 3).
* :mod:`~semstruct.methods.planarnerf.tracking` — Co-SLAM camera tracking against a frozen PlanarNeRF map (§3.2, §3.4.2) and the ATE metric.
* :mod:`~semstruct.methods.planarnerf.views` — Whole images rendered from a PlanarNeRF field: colour, depth and 2D plane segmentation (Figs. 3.1, 3.7).

The names below are the package's public API (``from semstruct.methods.planarnerf import …``),
each loaded from its module on first use.
"""

from semstruct.core.lazy_api import lazy_api

__getattr__, __dir__, __all__ = lazy_api(
    __name__,
    {
        "FitterParams": "plane_fitting",
        "OnlineSettings": "online",
        "PlanarNeRFConfig": "field",
        "TrackingSettings": "tracking",
        "ate_rmse": "tracking",
        "cull_to_views": "mesh",
        "depth_bounds": "runs",
        "extract_mesh": "mesh",
        "plot_image_grid": "plots",
        "plot_sweep": "plots",
        "render_field_view": "views",
        "rgbd_scene_views": "runs",
        "run_and_score": "runs",
        "segmentation_image": "plots",
    },
)
