"""PlanarNeRF's global memory bank of §3.3.5, Eqs. (3.7)–(3.9).

The lightweight fitter f_Θ (Eq. (3.6), :func:`~semstruct.methods.planarnerf.plane_fitting.lightweight_plane_fit`)
is run on each batch independently, so its plane indices mean nothing across batches.
The bank keeps one parameter vector per plane seen so far; each new plane is compared
with every bank plane, matched to the most similar one when its distance is below
``τ_dist`` (and that bank plane is EMA-updated, Eq. (3.9)), or appended otherwise. The
bank index ``k`` (1-based, never reused or reordered) is the plane label ``y_c = 1{c=k}``
of Eq. (3.5) for the new plane's points; label ``0`` is "no plane".

Three similarity measures, as ablated in Table 3.3:

* ``"raw"`` — Euclidean distance of the raw parameter vectors, ``‖p₁ − p₂‖₂``;
* ``"corrected"`` — Eq. (3.7), ``1 − ⟨n₁, n₂⟩ / (‖n₁‖ ‖n₂‖) + |d₁ − d₂|`` with
  ``d₁, d₂ ≥ 0``;
* ``"points_to_plane"`` — Eq. (3.8), the mean distance of the new plane's points to the
  bank plane (PlanarNeRF's choice).

Planes are ``(nx, ny, nz, d)`` with ``n · x − d = 0`` (Eq. (3.6)); the bank stores them
canonical (unit ``n``, ``d ≥ 0``, :func:`~semstruct.geometry.planes.canonical_plane`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from semstruct.geometry.planes import canonical_plane

__all__ = [
    "SIMILARITIES",
    "PlaneMemoryBank",
    "corrected_distance",
    "points_to_plane_distance",
    "raw_distance",
]

SIMILARITIES = ("points_to_plane", "corrected", "raw")


def _as_plane(plane: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(plane, dtype=float)
    if p.shape != (4,):
        raise ValueError(f"{name} must have shape (4,), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite, got {p.tolist()}")
    if not np.any(p[:3]):
        raise ValueError(f"{name} must have a non-zero normal, got {p.tolist()}")
    return p


def _as_planes(planes: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(planes, dtype=float)
    if p.ndim != 2 or p.shape[1] != 4:
        raise ValueError(f"{name} must have shape (B, 4), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite")
    if np.any(~p[:, :3].any(axis=1)):
        raise ValueError(f"{name} must have non-zero normals")
    return p


def _as_points(points: np.ndarray, name: str) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"{name} must have shape (P, 3) with P ≥ 1, got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} must be finite")
    return pts


def _nonnegative_offset(planes: np.ndarray) -> np.ndarray:
    """``(B, 4)`` planes with ``(n, d)`` flipped to ``(−n, −d)`` where ``d < 0``.

    A plane with ``d == 0`` keeps its first non-zero normal component positive, the
    tie-break of :func:`~semstruct.geometry.planes.canonical_plane`. Normals are not
    rescaled.
    """
    d = planes[:, 3]
    first = planes[np.arange(len(planes)), np.argmax(planes[:, :3] != 0, axis=1)]
    flip = (d < 0) | ((d == 0) & (first < 0))
    return np.where(flip[:, None], -planes, planes) + 0.0


def raw_distance(p_new: np.ndarray, bank: np.ndarray) -> np.ndarray:
    """Euclidean distance of raw plane vectors, ``‖p_new − p_bank‖₂`` (Table 3.3, "raw").

    The "intuitive way" that §3.3.5 rejects: it ignores that ``p`` and ``−p`` are the same
    plane and mixes a unit-less normal with an offset in metres.

    Parameters
    ----------
    p_new : (4,) array_like
        ``(nx, ny, nz, d)``, used exactly as given.
    bank : (B, 4) array_like
        Bank planes, used exactly as given.

    Returns
    -------
    distance : (B,) ndarray
    """
    p = _as_plane(p_new, "p_new")
    b = _as_planes(bank, "bank")
    return np.linalg.norm(b - p, axis=1)


def corrected_distance(p_new: np.ndarray, bank: np.ndarray) -> np.ndarray:
    """Corrected plane-parameter distance of Eq. (3.7).

    ``dist′(p₁, p₂) = 1 − ⟨n₁, n₂⟩ / (‖n₁‖ ‖n₂‖) + |d₁ − d₂|``,
    ``d₁, d₂ ∈ ℝ≥0``.

    The constraint ``d ≥ 0`` is what resolves the sign ambiguity (``p`` and ``−p`` are the
    same plane): both planes are first flipped to ``d ≥ 0`` (a plane through the origin
    keeps its first non-zero normal component positive), then the formula is applied as
    written — the cosine term normalises the normals, the offsets are compared as given,
    so inputs are expected with unit normals (Hessian form, as the fitter returns them).

    The measure is ``0`` for the same plane and at most ``2 + |d₁ − d₂|``. Near the origin
    (``d ≈ 0``) noise can flip one sign and not the other, giving ``≈ 2`` for nearly the
    same plane — one way Eq. (3.7) is "too sensitive to the estimation noises" (§3.3.5).

    Parameters
    ----------
    p_new : (4,) array_like
        ``(nx, ny, nz, d)``, any sign.
    bank : (B, 4) array_like
        Bank planes, any sign.

    Returns
    -------
    distance : (B,) ndarray
    """
    p = _nonnegative_offset(_as_plane(p_new, "p_new")[None])[0]
    b = _nonnegative_offset(_as_planes(bank, "bank"))
    cos = (b[:, :3] @ p[:3]) / (np.linalg.norm(b[:, :3], axis=1) * np.linalg.norm(p[:3]))
    return 1.0 - cos + np.abs(p[3] - b[:, 3])


def points_to_plane_distance(points_new: np.ndarray, bank: np.ndarray) -> np.ndarray:
    """Mean point-to-plane distance of Eq. (3.8), PlanarNeRF's similarity measure.

    With plane ``p₁`` from the bank and the points ``PO₂ = {x_j}`` of the new plane,
    ``dist(p₁, p₂) = (1 / n_j) Σ_j |n₁ · x_j − d₁| / ‖n₁‖``. It needs no sign
    convention (``p₁`` and ``−p₁`` give the same value) and averages the fitter's noise
    over the points instead of comparing two noisy parameter vectors.

    Parameters
    ----------
    points_new : (P, 3) array_like
        The new plane's points ``PO_new`` from Eq. (3.6), ``P ≥ 1``.
    bank : (B, 4) array_like
        Bank planes ``(nx, ny, nz, d)``, any normal length and sign.

    Returns
    -------
    distance : (B,) ndarray
        In the units of the points (metres).
    """
    pts = _as_points(points_new, "points_new")
    b = _as_planes(bank, "bank")
    # einsum, not a BLAS matmul: it avoids spinning up OpenBLAS threads on a busy machine.
    residual = np.einsum("pj,bj->pb", pts, b[:, :3]) - b[:, 3]
    return np.abs(residual).mean(axis=0) / np.linalg.norm(b[:, :3], axis=1)


class PlaneMemoryBank:
    """Global memory bank of §3.3.5 that gives the fitter's planes consistent labels.

    Parameters
    ----------
    similarity : {"points_to_plane", "corrected", "raw"}
        Distance between a new plane and the bank planes: Eq. (3.8), Eq. (3.7) or the raw
        Euclidean distance (Table 3.3). Default: Eq. (3.8), as PlanarNeRF.
    tau_dist : float
        Match threshold ``τ_dist`` (> 0): a new plane matches its most similar bank plane
        when ``dist < τ_dist`` (strictly). PlanarNeRF uses 0.1 (Table 3.4).
    psi : float
        EMA coefficient ``ψ ∈ (0, 1]`` of Eq. (3.9), the weight of the *new* plane:
        ``p_bank ← ψ p_new + (1 − ψ) p_bank``. ``ψ = 1`` replaces the bank plane by the
        newest estimate. PlanarNeRF's value is 0.999 (Table 3.5); the default here is 0.9.
        Read as written, the paper's ψ = 0.999 keeps almost nothing of the bank plane;
        the averaging of noise that an EMA suggests needs a small ψ.

    Attributes
    ----------
    planes : (B, 4) ndarray
        Canonical bank planes (unit normal, ``d ≥ 0``); row ``k − 1`` has label ``k``.
    counts : (B,) int64 ndarray
        How many new planes each bank plane was built from (1 when added, +1 per match).

    Notes
    -----
    The similarity sees each new plane as given (``"raw"`` therefore sees its sign);
    what the bank stores is always canonical. New planes of one :meth:`update` are
    processed one after another in the given order (the fitter's detection order,
    largest first), each against the bank as it stands, including planes added or
    updated earlier in the same update. Hence two new planes that both match one bank
    plane — typically one geometric plane split by the fitter's ε_cluster connectivity
    into two fragments — get the same label, and the bank plane is EMA-updated by each
    in turn; and two similar new planes absent from the bank get one new label (the
    second matches the plane the first added).
    """

    def __init__(
        self, similarity: str = "points_to_plane", tau_dist: float = 0.1, psi: float = 0.9
    ) -> None:
        if similarity not in SIMILARITIES:
            raise ValueError(f"similarity must be one of {SIMILARITIES}, got {similarity!r}")
        tau_dist = float(tau_dist)
        if not (np.isfinite(tau_dist) and tau_dist > 0):
            raise ValueError(f"tau_dist must be a positive finite number, got {tau_dist}")
        psi = float(psi)
        if not (0.0 < psi <= 1.0):
            raise ValueError(f"psi must be in (0, 1], got {psi}")
        self.similarity = similarity
        self.tau_dist = tau_dist
        self.psi = psi
        self.planes = np.zeros((0, 4))
        self.counts = np.zeros(0, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.planes)

    def distances(self, plane: np.ndarray, points: np.ndarray | None = None) -> np.ndarray:
        """``(B,)`` distances of one new plane ``(4,)`` (with its points ``(P, 3)``) to the bank."""
        if self.similarity == "points_to_plane":
            if points is None:
                raise ValueError("similarity 'points_to_plane' needs the new plane's points")
            return points_to_plane_distance(points, self.planes)
        if self.similarity == "corrected":
            return corrected_distance(plane, self.planes)
        return raw_distance(plane, self.planes)

    def update(self, planes: np.ndarray, points: Sequence[np.ndarray] | None = None) -> np.ndarray:
        """Match or add each new plane and return its bank label.

        Parameters
        ----------
        planes : (K, 4) array_like
            New planes ``p_new`` from Eq. (3.6), ``(nx, ny, nz, d)`` of ``n · x − d = 0``.
        points : list of K (P_k, 3) array_like, optional
            Each plane's points ``PO_k``; required for ``similarity="points_to_plane"``,
            ignored otherwise.

        Returns
        -------
        labels : (K,) int64 ndarray
            1-based bank index of each new plane (stable across updates).
        """
        new = np.asarray(planes, dtype=float)
        if new.size == 0 and new.ndim <= 2:
            new = new.reshape(0, 4)
        new = _as_planes(new, "planes")
        if points is not None:
            if len(points) != len(new):
                raise ValueError(f"points must hold one array per plane ({len(new)}), got {len(points)}")
            points = [_as_points(p, f"points[{k}]") for k, p in enumerate(points)]
        elif self.similarity == "points_to_plane":
            raise ValueError("similarity 'points_to_plane' needs the new planes' points")
        labels = np.zeros(len(new), dtype=np.int64)
        for k, plane in enumerate(new):
            pts = None if points is None else points[k]
            if len(self.planes):
                dist = self.distances(plane, pts)
                best = int(np.argmin(dist))
                if dist[best] < self.tau_dist:
                    self._ema(best, plane)
                    labels[k] = best + 1
                    continue
            self.planes = np.vstack([self.planes, canonical_plane(plane[:3], plane[3])])
            self.counts = np.append(self.counts, 1)
            labels[k] = len(self.planes)
        return labels

    def _ema(self, index: int, plane: np.ndarray) -> None:
        """EMA update of Eq. (3.9) of bank plane ``index`` by the matched new ``plane``.

        Both planes are canonical (``d ≥ 0``, the constraint of Eq. (3.7)) before the
        average; the new plane is additionally flipped when its normal opposes the bank
        plane's, which only happens for planes through or near the origin, where ``d ≥ 0``
        does not fix the sign and averaging ``n`` with ``≈ −n`` would cancel the normal.
        The average is then renormalised (``n`` and ``d`` divided by ``‖n‖``, so it is
        the same plane) and flipped back to ``d ≥ 0``.
        """
        bank = self.planes[index]
        p = canonical_plane(plane[:3], plane[3])
        if p[:3] @ bank[:3] < 0:
            p = -p
        avg = self.psi * p + (1.0 - self.psi) * bank
        self.planes[index] = canonical_plane(avg[:3], avg[3])
        self.counts[index] += 1

    @staticmethod
    def label_points(fit_labels: np.ndarray, plane_labels: np.ndarray) -> np.ndarray:
        """Per-point bank labels from the fitter's per-point plane indices.

        Parameters
        ----------
        fit_labels : (N,) array_like of int
            The fitter's labels (Eq. (3.6)): ``0`` = no plane, ``k`` = its plane ``k``.
        plane_labels : (K,) array_like of int
            Bank label of each fitter plane, as returned by :meth:`update`.

        Returns
        -------
        labels : (N,) int64 ndarray
            ``0`` = no plane, ``k ≥ 1`` = bank plane ``k`` (the class of Eq. (3.5)).
        """
        fit = np.asarray(fit_labels)
        lut = np.concatenate([[0], np.asarray(plane_labels, dtype=np.int64).reshape(-1)])
        if fit.ndim != 1 or not np.issubdtype(fit.dtype, np.integer):
            raise ValueError(f"fit_labels must be a 1-D integer array, got {fit.dtype} {fit.shape}")
        if len(fit) and (fit.min() < 0 or fit.max() >= len(lut)):
            raise ValueError(f"fit_labels must be in 0..{len(lut) - 1}, got {fit.min()}..{fit.max()}")
        return lut[fit]

    def update_from_fit(self, points: np.ndarray, planes: np.ndarray, fit_labels: np.ndarray) -> np.ndarray:
        """:meth:`update` on the output of the fitter, returning per-point bank labels.

        Parameters
        ----------
        points : (N, 3) array_like
            The points given to the fitter.
        planes : (K, 4) array_like
            The fitter's planes.
        fit_labels : (N,) array_like of int
            The fitter's labels, ``0`` = no plane, ``k`` = ``planes[k - 1]``; every plane
            must have at least one point.

        Returns
        -------
        labels : (N,) int64 ndarray
            ``0`` = no plane, ``k ≥ 1`` = bank plane ``k``.
        """
        pts = np.asarray(points, dtype=float)
        fit = np.asarray(fit_labels)
        if pts.ndim != 2 or pts.shape[1] != 3 or fit.shape != (len(pts),):
            raise ValueError(f"points (N, 3) and fit_labels (N,) must match, got {pts.shape} and {fit.shape}")
        new = np.asarray(planes, dtype=float).reshape(-1, 4)
        members = [pts[fit == k] for k in range(1, len(new) + 1)]
        return self.label_points(fit, self.update(new, members))
