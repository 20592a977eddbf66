"""Where to cut (Chapter 6): cut-suitability classifiers trained on edited footage, and the cut suggestion tool.

Modules:

* :mod:`~semstruct.methods.cuts.agreement` — Agreement of predicted cut points with the generator's ground truth (stand-in for §6.5.3).
* :mod:`~semstruct.methods.cuts.clip_sampling` — Training-clip sampling around detected cuts (Fig. 6.1, §6.4.1, §6.4.3, Fig. 6.4).
* :mod:`~semstruct.methods.cuts.dataset` — The Chapter 6 training corpus: edited videos, their detected cuts and the clips around them.
* :mod:`~semstruct.methods.cuts.features` — Input features of the cut classifier (§6.3–§6.4.1, Fig. 6.2): RGB, optical flow, Mask R-CNN labels.
* :mod:`~semstruct.methods.cuts.motion_reference` — How much a clip's motion alone tells about a cut: a reference for the rows of Table 6.1.
* :mod:`~semstruct.methods.cuts.offset_plot` — Fig. 6.6: mean and standard deviation of the predicted score against the clip's offset from the cut.
* :mod:`~semstruct.methods.cuts.offsets` — Predicted scores against the clip's offset from the cut (§6.5.2, Fig. 6.6).
* :mod:`~semstruct.methods.cuts.plots` — Cut-suitability curves in the style of Fig. 6.9 (§6.6).
* :mod:`~semstruct.methods.cuts.recording` — Rerun logging of a video with its cut-suitability curves (Chapter 6, Fig. 6.9).
* :mod:`~semstruct.methods.cuts.scoring` — Dense cut-suitability curves and the editing aids of §6.6 (Fig. 6.9).
* :mod:`~semstruct.methods.cuts.suggestion` — The "where to cut" tool of §6.6 (Fig. 6.9): cut suggestions for a user's video.
* :mod:`~semstruct.methods.cuts.suitability_ceiling` — The accuracy a cut classifier could reach on this data: the hidden suitability at each clip's boundary.
* :mod:`~semstruct.methods.cuts.table` — The ten rows of Table 6.1: which inputs, which loss, and how each row is trained and scored.
* :mod:`~semstruct.methods.cuts.training` — Training of the cut classifier (§6.4.1–§6.4.3): cross-entropy, supervised contrastive, curriculum.
* :mod:`~semstruct.methods.cuts.training_plot` — Training curves of the Table 6.1 rows: validation loss of the cross-entropy models and the SupCon losses (Eq. (6.1)) of the contrastive ones, per task.

The names below are the package's public API (``from semstruct.methods.cuts import …``),
each loaded from its module on first use.
"""

from semstruct.core.lazy_api import lazy_api

__getattr__, __dir__, __all__ = lazy_api(
    __name__,
    {
        "ClipSets": "table",
        "CutModels": "scoring",
        "CutTrainSettings": "table",
        "MIN_DISTANCE_S": "training",
        "TABLE_6_1": "table",
        "TASKS": "table",
        "agreement": "agreement",
        "candidate_clip": "scoring",
        "cut_detection_scores": "dataset",
        "cut_points": "scoring",
        "editor_pairs": "agreement",
        "load_cut_models": "scoring",
        "log_cut_video": "recording",
        "make_edited_corpus": "dataset",
        "model_pairs": "agreement",
        "motion_reference": "motion_reference",
        "offset_scores": "offsets",
        "plot_cut_curves": "plots",
        "plot_offset_scores": "offset_plot",
        "plot_suggestion": "plots",
        "plot_training_curves": "training_plot",
        "prepare_video": "dataset",
        "save_cut_models": "scoring",
        "score_curves": "scoring",
        "split_by_video": "dataset",
        "suggest_cuts": "suggestion",
        "suitability_ceiling": "suitability_ceiling",
        "task_clips": "dataset",
        "train_row": "table",
    },
)
