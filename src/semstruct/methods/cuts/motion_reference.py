"""How much a clip's motion alone tells about a cut: a reference for the rows of Table 6.1.

The edited videos' cuts fall at static moments and between actions (the editor's taste,
:mod:`semstruct.data.synth.footage`), so a clip's amount of motion over time carries part of
the label. :func:`motion_statistics` reduces each clip to per-frame motion magnitudes, and
:func:`motion_reference` fits a logistic regression on them per task (scikit-learn, on the
same fit clips as the networks, a clip counting as positive at a soft target of at least 0.5)
and scores it on the same train-evaluation and test clips as Table 6.1. It is not a row of
the dissertation: it says what accuracy a model that only reads motion magnitude reaches on
this data, so that a network near 0.5 is read as one that has not learned what the clips
show, and one well above the reference as one that reads more than motion.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["FEATURES", "is_positive", "motion_statistics", "motion_reference"]

FEATURES = ("rgb differences", "flow magnitude", "both")
"""The feature sets of :func:`motion_reference`."""

_EPS = 1e-4  # keeps the log of a still frame finite


def motion_statistics(clips: Sequence[Mapping]) -> dict[str, np.ndarray]:
    """Per-frame motion magnitudes of clips (``"rgb" [3, T, H, W]``, ``"flow" [2, T, H, W]``).

    Returns
    -------
    dict
        ``"rgb differences"`` ``(N, T-1)``: log of the mean absolute difference of consecutive
        RGB frames; ``"flow magnitude"`` ``(N, T)``: log of the mean flow vector length per
        frame; ``"both"`` ``(N, 2T-1)``: the two side by side.
    """
    if not clips:
        raise ValueError("no clips to describe")
    rgb = np.stack([np.asarray(c["rgb"], np.float64) for c in clips])  # [N, 3, T, H, W]
    flow = np.stack([np.asarray(c["flow"], np.float64) for c in clips])  # [N, 2, T, H, W]
    differences = np.log(np.abs(np.diff(rgb, axis=2)).mean(axis=(1, 3, 4)) + _EPS)
    magnitude = np.log(np.sqrt((flow**2).sum(axis=1)).mean(axis=(2, 3)) + _EPS)
    return {"rgb differences": differences, "flow magnitude": magnitude, "both": np.concatenate([differences, magnitude], axis=1)}


def is_positive(clips: Sequence[Mapping]) -> np.ndarray:
    """``(N,) bool``: a clip counts as positive at a soft target of at least 0.5 (§6.4.1's labels 1 and 0.5)."""
    return np.array([float(c["target"]) >= 0.5 for c in clips])


def motion_reference(
    fit: Mapping[str, Sequence[Mapping]], evaluation: Mapping[str, Mapping[str, Sequence[Mapping]]]
) -> dict[tuple[str, str], dict[str, float]]:
    """Accuracy of a logistic regression on :func:`motion_statistics`, per task and feature set.

    Parameters
    ----------
    fit : mapping
        task → the clips to fit on (Table 6.1's fit clips; soft targets ≥ 0.5 are positive).
    evaluation : mapping
        task → split name → clips to score (``"train"``, ``"test"``).

    Returns
    -------
    dict
        ``(task, feature set) → {split: accuracy}``. Features are standardised with the fit
        clips' statistics; the regression is scikit-learn's L2-regularised one (C = 1).
    """
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    out: dict[tuple[str, str], dict[str, float]] = {}
    for task, clips in fit.items():
        y = is_positive(clips)
        if y.all() or not y.any():
            raise ValueError(f"the {task} fit clips hold one class only: nothing to separate")
        x = motion_statistics(clips)
        scored = {split: (motion_statistics(c), is_positive(c)) for split, c in evaluation[task].items()}
        for name in FEATURES:
            model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000)).fit(x[name], y)
            out[(task, name)] = {split: float(model.score(xs[name], ys)) for split, (xs, ys) in scored.items()}
    return out
