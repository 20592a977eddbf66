"""Counting Janus scenes from view-classifier predictions on a camera ring (Table 4.2, §4.4.4).

The dissertation counts a generated scene as Janus when a person sees anomalies such as
extra or missing parts or several heads. Here the in-domain
:class:`~semstruct.nn.view_classifier.ViewClassifier` looks at ``V`` renders of each
scene from cameras all round it and the scene is Janus by either of two rules:

``"multiple_fronts"``
    The classifier sees the object's front (``front_prob ≥ front_threshold``) in two or
    more separate azimuth ranges of the ring: a face is painted on more than one side.
    Runs of front views are taken circularly over the cameras sorted by azimuth; two
    runs are separate when the angle between the last front camera of one and the first
    of the next exceeds ``min_gap_deg``, so a single missed front view inside one range
    does not split it.
``"does_not_turn"``
    The predicted facing does not turn with the camera. For a consistent object the
    azimuth the classifier reads off each view is the camera azimuth plus a constant
    (the object's own rotation on the ring), so the offsets ``pred − camera`` agree; their
    agreement is the resultant length ``R = |mean_v exp(i (pred_v − camera_v))|``, the
    circular correlation of predicted with camera azimuth at slope 1 (1 for a perfect
    object, 0 for offsets spread evenly). The scene is flagged when
    ``R < min_turn_consistency``. A scene that looks the same from every side (constant
    prediction) spreads the offsets all round, ``R ≈ 0``; a front–back duplicated one
    gives offsets ``0`` and ``180°`` in equal numbers, ``R ≈ 0``; an object whose facing
    winds twice round the ring gives ``R ≈ 0``. Unlike a least-squares slope of unwrapped
    predictions, ``R`` degrades gracefully with a few wrong views (``k`` of ``V`` views
    off by 180° give ``R = 1 − 2k/V``) instead of being thrown off by one wrap.

The cameras are meant to go all round the scene, evenly spaced (8 or more); with a partial
ring the constant-prediction case no longer spreads the offsets all round.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = ["REASONS", "JanusSettings", "JanusCount", "count_janus"]

REASONS = ("multiple_fronts", "does_not_turn")


@dataclass(frozen=True)
class JanusSettings:
    """Thresholds of :func:`count_janus`.

    Attributes
    ----------
    front_threshold : float
        A view shows the front when the classifier's front probability (its bin 0, the
        45° around the front for 8 bins) is at least this (0.5: more likely than not).
    min_gap_deg : float
        Front views farther apart than this (around the ring, with no front view between)
        belong to separate ranges (60°: a real front spans about ±30° of camera azimuth
        for 45° bins, a duplicated face sits ~180° away, and one missed view of a ring of
        16 leaves a 45° gap that must not split a range).
    min_turn_consistency : float
        Smallest accepted resultant length ``R`` of ``pred − camera`` (0.5: a quarter of
        the views may be read back to front, ``R = 1 − 2 · 1/4``, before an otherwise
        consistent object is flagged, while the Janus cases sit near 0).
    """

    front_threshold: float = 0.5
    min_gap_deg: float = 60.0
    min_turn_consistency: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.front_threshold <= 1.0:
            raise ValueError(f"JanusSettings.front_threshold must be in (0, 1], got {self.front_threshold!r}")
        if not 0.0 <= self.min_gap_deg < 360.0:
            raise ValueError(f"JanusSettings.min_gap_deg must be in [0, 360), got {self.min_gap_deg!r}")
        if not 0.0 < self.min_turn_consistency <= 1.0:
            raise ValueError(f"JanusSettings.min_turn_consistency must be in (0, 1], got {self.min_turn_consistency!r}")


@dataclass(frozen=True)
class JanusCount:
    """Result of :func:`count_janus` for ``S`` scenes.

    Attributes
    ----------
    is_janus : (S,) bool
    reasons : tuple of S tuples of str
        The rules (:data:`REASONS`) each scene breaks, empty when it is not Janus.
    n_front_ranges : (S,) int
        Separate azimuth ranges in which the front is seen.
    turn_consistency : (S,) float
        Resultant length ``R`` of ``pred − camera`` over the ring, in ``[0, 1]``.
    facing_offset_deg : (S,) float
        Circular mean of ``pred − camera`` in ``[−180, 180)``: how far the object is
        turned on the ring (meaningful when ``turn_consistency`` is high).
    count : int
        Janus scenes (Table 4.2's "# of Janus Scenes").
    percent : float
        ``100 · count / S`` (Table 4.2's "% of Janus Scenes").
    """

    is_janus: np.ndarray
    reasons: tuple[tuple[str, ...], ...]
    n_front_ranges: np.ndarray
    turn_consistency: np.ndarray
    facing_offset_deg: np.ndarray
    count: int
    percent: float

    def table(self) -> pd.DataFrame:
        """One row per scene: ``scene``, ``is_janus``, ``reasons`` (comma-separated) and the diagnostics."""
        return pd.DataFrame(
            {
                "scene": np.arange(len(self.is_janus)),
                "is_janus": self.is_janus,
                "reasons": [",".join(r) for r in self.reasons],
                "n_front_ranges": self.n_front_ranges,
                "turn_consistency": self.turn_consistency,
                "facing_offset_deg": self.facing_offset_deg,
            }
        )


def _wrap180(x: np.ndarray) -> np.ndarray:
    """Angles in degrees wrapped to ``[−180, 180)``."""
    return np.mod(x + 180.0, 360.0) - 180.0


def _front_ranges(front: np.ndarray, camera_sorted: np.ndarray, min_gap_deg: float) -> np.ndarray:
    """Separate ranges ``(S,)`` of front views; ``front`` (S, V) bool over cameras sorted by azimuth."""
    n_views = len(camera_sorted)
    # On the ring doubled (second lap at +360°), the next front camera after each camera.
    ring = np.concatenate([camera_sorted, camera_sorted + 360.0])
    index = np.where(np.tile(front, 2), np.arange(2 * n_views), 2 * n_views)
    next_front = np.minimum.accumulate(index[:, ::-1], axis=1)[:, ::-1]  # first front index >= j, 2V if none
    following = next_front[:, 1 : n_views + 1]
    # Every front camera has a next one within one lap (at worst itself, 360° on); rows
    # without any front index past the ring (the appended inf) but are masked out.
    gaps = np.where(front, np.append(ring, np.inf)[following] - camera_sorted, 0.0)
    # A ring of fronts with no wide gap is one range; a lone front view is one range (gap 360°).
    return np.where(front.any(1), np.maximum((gaps > min_gap_deg).sum(1), 1), 0)


def count_janus(pred_azimuth_deg, camera_azimuth_deg, front_prob, settings: JanusSettings = JanusSettings()) -> JanusCount:
    """Flag and count Janus scenes by the two rules of this module.

    Parameters
    ----------
    pred_azimuth_deg : (S, V)
        Azimuth of the camera relative to the object's front that the classifier reads
        off view ``v`` of scene ``s`` (:func:`~semstruct.nn.view_classifier.predict_views`
        ``"azimuth_deg"``), degrees.
    camera_azimuth_deg : (V,)
        Azimuths of the ring's cameras all round the scene, degrees, distinct modulo 360
        (any order; sorted internally).
    front_prob : (S, V)
        Probability that view ``v`` of scene ``s`` shows the front (``"front_prob"``).
    settings : JanusSettings

    Returns
    -------
    JanusCount
    """
    pred = np.asarray(pred_azimuth_deg, dtype=np.float64)
    camera = np.mod(np.asarray(camera_azimuth_deg, dtype=np.float64), 360.0)
    front = np.asarray(front_prob, dtype=np.float64)
    if camera.ndim != 1 or len(camera) < 3:
        raise ValueError(f"camera_azimuth_deg must have shape (V,) with V >= 3, got {camera.shape}")
    if pred.ndim != 2 or pred.shape[1] != len(camera) or front.shape != pred.shape:
        raise ValueError(f"pred_azimuth_deg and front_prob must both have shape (S, {len(camera)}), got {pred.shape} and {front.shape}")
    if len(pred) == 0:
        raise ValueError("pred_azimuth_deg must hold at least one scene, got 0")
    if not (np.all(np.isfinite(pred)) and np.all(np.isfinite(camera)) and np.all(np.isfinite(front))):
        raise ValueError("pred_azimuth_deg, camera_azimuth_deg and front_prob must be finite")
    if np.any(front < 0) or np.any(front > 1):
        raise ValueError("front_prob must lie in [0, 1]")
    order = np.argsort(camera, kind="stable")
    camera_sorted = camera[order]
    if np.any(np.diff(camera_sorted) <= 0):
        raise ValueError("camera_azimuth_deg must be distinct modulo 360")

    n_ranges = _front_ranges(front[:, order] >= settings.front_threshold, camera_sorted, settings.min_gap_deg)
    resultant = np.exp(1j * np.radians(pred - camera)).mean(1)
    consistency, offset = np.abs(resultant), _wrap180(np.degrees(np.angle(resultant)))
    multiple = n_ranges >= 2
    not_turning = consistency < settings.min_turn_consistency
    reasons = tuple(
        tuple(name for name, hit in zip(REASONS, flags) if hit) for flags in zip(multiple, not_turning)
    )
    is_janus = multiple | not_turning
    count = int(is_janus.sum())
    return JanusCount(is_janus, reasons, n_ranges, consistency, offset, count, 100.0 * count / len(pred))
