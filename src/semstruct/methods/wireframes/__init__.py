"""Wireframe evaluation (§7.2): metric properties, simulated expert rankings and metric–human alignment.

Modules:

* :mod:`~semstruct.methods.wireframes.alignment` — Metric–human alignment of §7.2.4: score pools, derive a consensus, compare rankings.
* :mod:`~semstruct.methods.wireframes.effort` — Correction effort: the latent quality behind the simulated rater panel of §7.2.4.
* :mod:`~semstruct.methods.wireframes.plots` — Matplotlib drawings of wireframes over their ground truth (Figs. 7.6 and 7.8).
* :mod:`~semstruct.methods.wireframes.properties` — The metric "unit tests" of §7.2.2, run as an experiment over many random buildings.
* :mod:`~semstruct.methods.wireframes.recording` — Rerun views of §7.2's wireframe pools and of the solids the edge-IoU metric compares.

The names below are the package's public API (``from semstruct.methods.wireframes import …``),
each loaded from its module on first use.
"""

from semstruct.core.lazy_api import lazy_api

__getattr__, __dir__, __all__ = lazy_api(
    __name__,
    {
        "EffortCosts": "effort",
        "PropertySettings": "properties",
        "alignment_table": "alignment",
        "check_properties": "properties",
        "consensus_analysis": "alignment",
        "intended_order_agreement": "alignment",
        "latent_quality": "effort",
        "log_iou_cylinders": "recording",
        "log_pool": "recording",
        "metric_table_figure": "plots",
        "order_breaks": "alignment",
        "oriented": "alignment",
        "pass_rates": "properties",
        "score_pool": "alignment",
        "wireframe_row": "plots",
    },
)
