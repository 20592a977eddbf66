"""Rank correlation used for the rater-agreement analysis of §7.2.4.

``scipy.stats.spearmanr`` warns and returns NaN on constant input and needs care with
NaN masks; the agreement analysis compares many short score vectors over varying item
subsets, where a constant vector (a rater whose fit leaves all seen items tied) is a
legitimate outcome that should give NaN quietly rather than a warning per pair.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation of two paired samples, ties given average ranks.

    Parameters
    ----------
    x : np.ndarray
        (n,) finite values.
    y : np.ndarray
        (n,) finite values, paired with ``x``.

    Returns
    -------
    float
        The Pearson correlation of the average ranks of ``x`` and ``y``, in [-1, 1];
        NaN if ``n < 2`` or either sample is constant (the correlation is undefined).

    Raises
    ------
    ValueError
        if the inputs are not 1-D, differ in length, or are not finite.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.ndim != 1 or y.ndim != 1 or len(x) != len(y):
        raise ValueError(f"spearman needs two 1-D arrays of equal length, got shapes {x.shape} and {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("spearman needs finite values")
    if len(x) < 2:
        return float("nan")
    rx = rankdata(x) - (len(x) + 1) / 2.0
    ry = rankdata(y) - (len(y) + 1) / 2.0
    denom = np.sqrt(np.dot(rx, rx) * np.dot(ry, ry))
    if denom == 0.0:
        return float("nan")
    return float(np.clip(np.dot(rx, ry) / denom, -1.0, 1.0))
