r"""One significance rule for every chapter's claims ledger.

A claim compares two things (methods, settings, a rate and chance) by an **effect**: a
signed difference, measured so that the dissertation's claim says which sign it has
(``direction``: ``+1``/``"higher"`` when the claim is that the effect is positive,
``-1``/``"lower"`` when it is negative). The effect is estimated with a **margin**, the
half-width of its interval, :math:`z` standard errors (``z = 1.96`` by default, a
two-sided 95 % interval), and the verdict is

* ``"reproduced"``: the effect lies beyond the margin in the claim's direction,
* ``"contradicted"``: it lies beyond the margin the other way,
* ``"inconclusive"``: it lies within the margin. The margin is then also the **smallest
  detectable effect** at this sample size: an effect smaller than it could not have been
  told apart from zero, whatever its sign.

Equivalently the verdict is read off the effect's interval (``effect ± margin`` for the
normal rules): entirely beyond zero in the claim's direction, entirely beyond it the
other way, or containing zero. The binomial and bootstrap intervals need not be centred on
the reported effect, so for them the interval decides.

The estimators:

* :func:`paired` -- paired differences over units (rooms, scenes, seeds, buildings, test
  clips): :math:`d_i = a_i - b_i`, effect :math:`\bar d`, :math:`\mathrm{SE} = s_d / \sqrt{n}`
  with the sample standard deviation :math:`s_d` (``ddof=1``), and the margin a Student-t
  quantile with :math:`n - 1` degrees of freedom times the SE, at the coverage that ``z``
  gives a normal interval (:math:`t_{0.975,\,n-1}` for ``z = 1.96``). The spread of 2--8
  units is itself uncertain, and the normal quantile would claim an interval about 1.2--6.5
  times too narrow there; at large ``n`` the two agree. With fewer than two units the
  spread cannot be measured: the margin is infinite and the verdict is always
  ``"inconclusive"`` (never a standard error of 0, which would let one unit decide).
  Per-item 0/1 outcomes of two methods on the same items (accuracy on the same test
  clips) are paired units too: their interval is the paired-proportion one, much narrower
  than :func:`two_rates`, which ignores the pairing.
* :func:`two_rates` -- the difference of two proportions measured on :math:`n_a` and
  :math:`n_b` trials. The standard error is the *unpooled* binomial one, because the
  interval is for the difference itself and the two rates are not equal under the claim
  (the pooled variance is the right one only for a test of "no difference"). Each rate
  enters it with the Agresti--Caffo adjustment :math:`\tilde p = (k + 1) / (n + 2)`,
  :math:`\mathrm{SE}^2 = \tilde p_a (1 - \tilde p_a) / (n_a + 2) + \tilde p_b (1 - \tilde p_b) / (n_b + 2)`,
  so that a rate of 0 or 1 (10/10 against 0/10) still has a spread. The interval is
  Agresti--Caffo's, centred on the adjusted difference :math:`\tilde p_a - \tilde p_b`
  (which shrinks a difference measured on few trials towards 0: 1/1 against 0/1 is not
  enough); the effect reported is the observed :math:`k_a / n_a - k_b / n_b`, the number the
  tables show, and the verdict follows the interval.
* :func:`rate` -- one proportion against a fixed reference rate (chance, a half), with the
  one-sample Agresti--Coull interval: :math:`\tilde p = (k + z^2/2) / (n + z^2)`,
  :math:`\mathrm{SE}^2 = \tilde p (1 - \tilde p) / (n + z^2)`, centred on
  :math:`\tilde p - p_0`; the effect reported is :math:`k / n - p_0`.
* :func:`bootstrap` -- a seeded percentile bootstrap of any statistic of units (for
  metrics that are not means, e.g. FID): units are resampled with replacement, the same
  indices for every array given, and the interval is the :math:`\Phi(\pm z)` percentiles
  of the resampled statistic. The verdict follows the interval: beyond zero on one side or
  the other, or containing it; the margin is its half-width.

Claims of other shapes use the same comparisons:

* :func:`best_of` -- "row X is the best of all rows": X against every other row, paired over
  units, each with its margin; reproduced when X beats every row beyond its margin,
  contradicted when some row beats X beyond its margin.
* :func:`non_inferior` -- "X keeps the quality of Y", "comparable": the interval of the
  difference must lie above ``-tolerance`` (reproduced) or wholly below it (contradicted).

A claim made of several comparisons (on both validation sets, against every baseline)
combines their verdicts with :func:`combine`. :meth:`Comparison.units_for` says how many
units an effect of a given size would need to be decided at this spread.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from scipy.stats import norm
from scipy.stats import t as student_t

Verdict = Literal["reproduced", "contradicted", "inconclusive"]
VERDICTS: tuple[str, ...] = ("reproduced", "contradicted", "inconclusive")
Z_95 = 1.96


def _direction(direction: int | str) -> int:
    """``+1`` / ``"higher"`` or ``-1`` / ``"lower"`` as ``+1`` / ``-1``."""
    names = {"higher": 1, "lower": -1}
    if isinstance(direction, str):
        if direction in names:
            return names[direction]
    elif isinstance(direction, (int, np.integer)) and not isinstance(direction, bool) and direction in (1, -1):
        return int(direction)
    raise ValueError(f"direction must be +1, -1, 'higher' or 'lower', got {direction!r}")


def _z(z: float) -> float:
    if isinstance(z, bool) or not isinstance(z, (int, float, np.floating)) or not math.isfinite(z) or z <= 0:
        raise ValueError(f"z must be a finite positive number, got {z!r}")
    return float(z)


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


def t_quantile(z: float, dof: int) -> float:
    """The Student-t quantile with ``dof`` degrees of freedom at the coverage of a ``z``-standard-error normal interval."""
    return float(student_t.ppf(norm.cdf(_z(z)), dof))


def verdict(effect: float, margin: float, direction: int | str) -> Verdict:
    """The three-way verdict of an effect estimated with a margin.

    Parameters
    ----------
    effect : float
        The measured effect, signed (e.g. ``mean(a - b)``).
    margin : float
        Half-width of its interval, ``>= 0``; ``inf`` when the spread cannot be measured.
    direction : {+1, -1, "higher", "lower"}
        The sign the dissertation claims for the effect.

    Returns
    -------
    str
        ``"reproduced"`` if ``d * effect > margin``, ``"contradicted"`` if
        ``d * effect < -margin``, else ``"inconclusive"`` (``d`` the direction as ±1).
    """
    d = _direction(direction)
    effect = _finite("effect", effect)
    if isinstance(margin, bool) or not isinstance(margin, (int, float, np.integer, np.floating)) or math.isnan(margin) or margin < 0:
        raise ValueError(f"margin must be a number >= 0 (inf allowed), got {margin!r}")
    if d * effect > margin:
        return "reproduced"
    if d * effect < -margin:
        return "contradicted"
    return "inconclusive"


def _interval_verdict(low: float, high: float, direction: int) -> Verdict:
    if direction * low > 0 and direction * high > 0:
        return "reproduced"
    if direction * low < 0 and direction * high < 0:
        return "contradicted"
    return "inconclusive"


def _fmt(x: float, digits: int) -> str:
    return f"{x:+.{digits}f}" if math.isfinite(x) else ("+inf" if x > 0 else "-inf")


@dataclass(frozen=True)
class Comparison:
    """One effect, its interval and its verdict.

    Attributes
    ----------
    effect : float
        The measured effect (signed; ``direction`` says which sign the claim expects).
    low, high : float
        The interval of the effect (``effect ± margin`` for the normal rules, the bootstrap
        percentiles for :func:`bootstrap`); ``∓inf`` when the spread cannot be measured.
    margin : float
        Half-width of the interval, also the smallest effect detectable at this sample size.
    n : int
        Units (or trials; ``n_a + n_b`` for two rates) the effect was measured on.
    direction : int
        ``+1`` if the claim is that the effect is positive, ``-1`` if negative.
    verdict : str
        ``"reproduced"``, ``"contradicted"`` or ``"inconclusive"``.
    method : str
        ``"paired"``, ``"two_rates"``, ``"rate"`` or ``"bootstrap"``.
    z : float
        The coverage of the interval, as the standard errors of a normal interval (1.96: 95 %;
        a paired margin takes the t quantile of that coverage).
    """

    effect: float
    low: float
    high: float
    margin: float
    n: int
    direction: int
    verdict: Verdict
    method: str
    z: float = Z_95

    @property
    def detectable_effect(self) -> float:
        """The smallest effect this sample could tell apart from zero (the margin)."""
        return self.margin

    @property
    def reproduced(self) -> bool:
        return self.verdict == "reproduced"

    def units_for(self, effect: float) -> int | None:
        r"""Units needed for an effect of size ``effect`` to clear this comparison's margin at the same spread.

        A paired margin is :math:`t_{q,\,n-1}\, s / \sqrt n`, so the answer is the smallest
        :math:`n' \ge n` with :math:`t_{q,\,n'-1}\, s / \sqrt{n'} \le |\mathrm{effect}|`: the t
        quantile falls as units are added, which matters most at 2–8 units (at 3 units it is
        4.30, at 10 units 2.26). The other rules' margins shrink as :math:`1/\sqrt n`, so there
        :math:`n' = \lceil n\,(\mathrm{margin} / |\mathrm{effect}|)^2 \rceil`. ``None`` when the
        spread is unknown (``n < 2``) or the effect is 0.
        """
        effect = abs(_finite("effect", effect))
        if not math.isfinite(self.margin) or effect == 0:
            return None
        if not self.method.startswith("paired"):
            return max(self.n, math.ceil(self.n * (self.margin / effect) ** 2))
        spread = self.margin * math.sqrt(self.n) / t_quantile(self.z, self.n - 1)  # s, the per-unit standard deviation
        # t > z at every finite n', so the normal answer is a lower bound; the t answer is a few units above it
        units = max(self.n, math.ceil((self.z * spread / effect) ** 2))
        while t_quantile(self.z, units - 1) * spread / math.sqrt(units) > effect:
            units += 1
        return units

    def text(self, digits: int = 3) -> str:
        """The ledger's ``measured`` text: effect, interval, n, and the detectable effect when inconclusive."""
        if math.isfinite(self.margin):
            interval = f"[{_fmt(self.low, digits)}, {_fmt(self.high, digits)}]"
        else:
            interval = "(no spread: n < 2)"
        text = f"{_fmt(self.effect, digits)} {interval}, n={self.n}"
        if self.verdict == "inconclusive":
            detectable = f"{self.margin:.{digits}f}" if math.isfinite(self.margin) else "inf"
            text += f"; detectable |effect| > {detectable}"
        return text

    def as_dict(self, digits: int = 4) -> dict:
        """Rounded numbers for a ledger's structured ``measured`` field (inf kept as ``inf``)."""

        def r(x: float) -> float:
            return round(float(x), digits) if math.isfinite(x) else float(x)

        return {"effect": r(self.effect), "interval": [r(self.low), r(self.high)], "n": self.n,
                "verdict": self.verdict, "text": self.text()}


def _make(effect: float, margin: float, n: int, direction: int, method: str, z: float) -> Comparison:
    return Comparison(effect, effect - margin, effect + margin, margin, n, direction, verdict(effect, margin, direction), method, z)


def _interval(effect: float, centre: float, margin: float, n: int, direction: int, method: str, z: float) -> Comparison:
    low, high = centre - margin, centre + margin
    return Comparison(effect, low, high, margin, n, direction, _interval_verdict(low, high, direction), method, z)


def _vector(name: str, values) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{name} must be a sequence of numbers: {error}") from None
    if array.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional (one value per unit), got shape {array.shape}")
    if array.size == 0:
        raise ValueError(f"{name} is empty: need at least one unit")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} has {int(np.sum(~np.isfinite(array)))} NaN or infinite value(s)")
    return array


def paired(a, b, direction: int | str, z: float = Z_95) -> Comparison:
    r"""Mean of per-unit differences ``a - b`` with its margin.

    Parameters
    ----------
    a, b : array_like, shape (n,)
        One value per unit (room, scene, seed) for each side, in the same unit order.
        ``b`` may be a scalar (a fixed reference).
    direction : {+1, -1, "higher", "lower"}
        ``"higher"`` if the claim is ``a > b``, ``"lower"`` if ``a < b``.
    z : float, optional
        The coverage, as the standard errors a normal interval would take (1.96: two-sided
        95 %); the margin uses the t quantile of that coverage.

    Returns
    -------
    Comparison
        effect :math:`\bar d`, margin :math:`t_{q,\,n-1}\, s_d / \sqrt n` (sample std,
        ``ddof=1``) with :math:`q = \Phi(z)` (0.975 for ``z = 1.96``); infinite with
        ``n < 2``, so the verdict is then ``"inconclusive"``.

    Raises
    ------
    ValueError
        ``a`` and ``b`` differ in length, are empty, hold NaN/inf; bad ``direction`` or ``z``.
    """
    d = _direction(direction)
    z = _z(z)
    a = _vector("a", a)
    b = _vector("b", np.broadcast_to(np.asarray(b, dtype=float), a.shape) if np.ndim(b) == 0 else b)
    if a.shape != b.shape:
        raise ValueError(f"a and b must have one value per unit each, got lengths {a.size} and {b.size}")
    diff = a - b
    n = diff.size
    margin = t_quantile(z, n - 1) * float(diff.std(ddof=1)) / math.sqrt(n) if n >= 2 else math.inf
    return _make(float(diff.mean()), margin, n, d, "paired", z)


def _count(name: str, successes: float, trials_name: str, trials: float) -> tuple[float, float]:
    trials = _finite(trials_name, trials)
    if trials <= 0:
        raise ValueError(f"{trials_name} must be > 0, got {trials!r}")
    successes = _finite(name, successes)
    if not 0 <= successes <= trials:
        raise ValueError(f"{name} must lie in [0, {trials_name}] = [0, {trials:g}], got {successes!r}")
    return successes, trials


def two_rates(successes_a: float, trials_a: float, successes_b: float, trials_b: float,
              direction: int | str, z: float = Z_95) -> Comparison:
    r"""Difference of two proportions :math:`k_a / n_a - k_b / n_b` with its margin.

    Parameters
    ----------
    successes_a, successes_b : float
        Successes :math:`k` on each side; may be non-integer when a rate is an average of
        rates (pass ``rate * trials``).
    trials_a, trials_b : float
        Trials :math:`n > 0` on each side.
    direction : {+1, -1, "higher", "lower"}
        ``"higher"`` if the claim is that rate a is the larger.
    z : float, optional
        Standard errors in the margin.

    Returns
    -------
    Comparison
        effect :math:`k_a/n_a - k_b/n_b`; interval
        :math:`\tilde p_a - \tilde p_b \pm z\,\mathrm{SE}` with the unpooled Agresti--Caffo
        variance :math:`\tilde p_a(1-\tilde p_a)/(n_a+2) + \tilde p_b(1-\tilde p_b)/(n_b+2)`,
        :math:`\tilde p = (k+1)/(n+2)`; margin :math:`z\,\mathrm{SE}`; the verdict follows
        the interval; ``n = n_a + n_b``.

    Raises
    ------
    ValueError
        A count outside ``[0, trials]``, ``trials <= 0``, NaN; bad ``direction`` or ``z``.
    """
    d = _direction(direction)
    z = _z(z)
    ka, na = _count("successes_a", successes_a, "trials_a", trials_a)
    kb, nb = _count("successes_b", successes_b, "trials_b", trials_b)
    pa, pb = (ka + 1) / (na + 2), (kb + 1) / (nb + 2)
    se = math.sqrt(pa * (1 - pa) / (na + 2) + pb * (1 - pb) / (nb + 2))
    return _interval(ka / na - kb / nb, pa - pb, z * se, int(round(na + nb)), d, "two_rates", z)


def rate(successes: float, trials: float, reference: float, direction: int | str, z: float = Z_95) -> Comparison:
    r"""One proportion :math:`k / n` against a fixed reference rate :math:`p_0`.

    Parameters
    ----------
    successes : float
        Successes :math:`k` (non-integer allowed, as in :func:`two_rates`).
    trials : float
        Trials :math:`n > 0`.
    reference : float
        The rate :math:`p_0 \in [0, 1]` compared against (0.5 for chance between two).
    direction : {+1, -1, "higher", "lower"}
        ``"higher"`` if the claim is :math:`k/n > p_0`.
    z : float, optional
        Standard errors in the margin.

    Returns
    -------
    Comparison
        effect :math:`k/n - p_0`; interval :math:`\tilde p - p_0 \pm` margin, margin
        :math:`z\sqrt{\tilde p(1-\tilde p)/(n+z^2)}` with the Agresti--Coull
        :math:`\tilde p = (k + z^2/2)/(n + z^2)`; the verdict follows the interval.

    Raises
    ------
    ValueError
        A count outside ``[0, trials]``, ``trials <= 0``, ``reference`` outside [0, 1], NaN.
    """
    d = _direction(direction)
    z = _z(z)
    k, n = _count("successes", successes, "trials", trials)
    p0 = _finite("reference", reference)
    if not 0 <= p0 <= 1:
        raise ValueError(f"reference must be a rate in [0, 1], got {reference!r}")
    p = (k + z * z / 2) / (n + z * z)
    return _interval(k / n - p0, p - p0, z * math.sqrt(p * (1 - p) / (n + z * z)), int(round(n)), d, "rate", z)


def bootstrap(statistic: Callable[..., float], *samples, direction: int | str, z: float = Z_95,
              n_resamples: int = 1000, seed: int = 0) -> Comparison:
    r"""Seeded percentile bootstrap of a statistic of units.

    Parameters
    ----------
    statistic : callable
        ``statistic(*samples) -> float``, the effect (e.g. a difference of FIDs).
    *samples : array_like, shape (n, ...)
        Arrays whose first axis is the same ``n`` units; every resample takes the same
        indices from each (a paired bootstrap).
    direction : {+1, -1, "higher", "lower"}
        The sign the claim expects of the statistic.
    z : float, optional
        The interval is the :math:`\Phi(-z)` and :math:`\Phi(z)` percentiles of the
        resampled statistic (2.5 % and 97.5 % for 1.96).
    n_resamples : int, optional
        Resamples (``>= 2``).
    seed : int, optional
        Seed of the resampling (``numpy.random.default_rng(seed)``): the same seed and
        samples give the same interval.

    Returns
    -------
    Comparison
        effect ``statistic(*samples)``, the percentile interval, margin = its half-width;
        the verdict is ``"reproduced"`` when the interval lies beyond zero in the claim's
        direction, ``"contradicted"`` when beyond it the other way. With ``n < 2`` units the
        margin is infinite and the verdict ``"inconclusive"``.

    Raises
    ------
    ValueError
        No samples, samples of different lengths, NaN in a sample or statistic, bad
        ``n_resamples``, ``direction`` or ``z``.
    """
    d = _direction(direction)
    z = _z(z)
    if not callable(statistic):
        raise TypeError(f"statistic must be callable, got {type(statistic).__name__}")
    if not samples:
        raise ValueError("samples: need at least one array of units")
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, (int, np.integer)) or n_resamples < 2:
        raise ValueError(f"n_resamples must be an integer >= 2, got {n_resamples!r}")
    arrays = [np.asarray(s) for s in samples]
    for i, s in enumerate(arrays):
        if s.ndim == 0:
            raise ValueError(f"samples[{i}] must have a first axis of units, got a scalar")
        if np.issubdtype(s.dtype, np.number) and not np.all(np.isfinite(s)):
            raise ValueError(f"samples[{i}] has NaN or infinite values")
    lengths = {len(s) for s in arrays}
    if len(lengths) != 1:
        raise ValueError(f"samples must have the same number of units, got lengths {[len(s) for s in arrays]}")
    n = lengths.pop()
    if n == 0:
        raise ValueError("samples are empty: need at least one unit")
    effect = _finite("statistic(*samples)", float(statistic(*arrays)))
    if n < 2:
        return _make(effect, math.inf, n, d, "bootstrap", z)
    rng = np.random.default_rng(seed)
    values = np.empty(n_resamples)
    for r in range(n_resamples):
        idx = rng.integers(0, n, n)
        values[r] = statistic(*(s[idx] for s in arrays))
    if not np.all(np.isfinite(values)):
        raise ValueError("statistic gave NaN or infinite values on a resample")
    tail = float(norm.cdf(-z))
    low, high = (float(v) for v in np.quantile(values, [tail, 1 - tail]))
    return Comparison(effect, low, high, (high - low) / 2, n, d, _interval_verdict(low, high, d), "bootstrap", z)


def combine(verdicts: Sequence[str | Comparison], require: Literal["all", "majority", "unanimous"] = "all") -> Verdict:
    """One verdict for a claim made of several comparisons.

    Parameters
    ----------
    verdicts : sequence of str or Comparison
        The parts' verdicts.
    require : {"all", "majority", "unanimous"}
        ``"all"``: reproduced when every part is, contradicted when any part is, else
        inconclusive. ``"majority"``: reproduced when more than half the parts are,
        contradicted when at least half are contradicted (a majority can then no longer
        hold), else inconclusive. ``"unanimous"``: the parts' common verdict when they
        all agree, else inconclusive (the rule for repeated trainings of one experiment:
        a verdict one training reaches and another does not was never decided).

    Returns
    -------
    str
        The combined verdict.
    """
    values = [v.verdict if isinstance(v, Comparison) else v for v in verdicts]
    if not values:
        raise ValueError("verdicts is empty: need at least one part")
    bad = [v for v in values if v not in VERDICTS]
    if bad:
        raise ValueError(f"verdicts must be among {VERDICTS}, got {bad[0]!r}")
    n_yes, n_no = values.count("reproduced"), values.count("contradicted")
    if require == "all":
        return "reproduced" if n_yes == len(values) else "contradicted" if n_no else "inconclusive"
    if require == "majority":
        return "reproduced" if n_yes > len(values) / 2 else "contradicted" if n_no >= len(values) / 2 else "inconclusive"
    if require == "unanimous":
        return values[0] if len(set(values)) == 1 else "inconclusive"
    raise ValueError(f"require must be 'all', 'majority' or 'unanimous', got {require!r}")


def decided(holds: bool) -> Verdict:
    """The verdict of a claim that is not a statistical comparison (a deterministic property, a threshold).

    ``True`` gives ``"reproduced"``, ``False`` ``"contradicted"``; no margin applies, so the
    claim's note must say why (e.g. an exact property of a fixed input).
    """
    if not isinstance(holds, (bool, np.bool_)):
        raise TypeError(f"holds must be a boolean, got {type(holds).__name__}")
    return "reproduced" if holds else "contradicted"


def best_of(rows: Mapping[str, object], best: str, direction: int | str, z: float = Z_95) -> dict[str, Comparison]:
    """``best`` against every other row, paired over units: the parts of a "best of all rows" claim.

    Parameters
    ----------
    rows : Mapping[str, array_like of shape (n,)]
        Each row's value per unit (room, scene, test clip), in the same unit order.
    best : str
        The row the claim says is best (a key of ``rows``).
    direction : {+1, -1, "higher", "lower"}
        ``"higher"`` when a larger value is better.
    z : float, optional
        Coverage, as for :func:`paired`.

    Returns
    -------
    dict[str, Comparison]
        ``{f"vs {other}": paired(rows[best], rows[other], direction)}``; combine them with
        :func:`combine` (``"all"``): the row is best when it beats every other beyond the
        margin, and not the best when some row beats it beyond the margin. The largest mean
        alone decides nothing.

    Raises
    ------
    ValueError
        ``best`` is not a row, or there is no other row.
    """
    if best not in rows:
        raise ValueError(f"best must be one of the rows {sorted(rows)}, got {best!r}")
    if len(rows) < 2:
        raise ValueError("rows: need at least one row besides the best to compare with")
    return {f"vs {name}": paired(rows[best], values, direction, z) for name, values in rows.items() if name != best}


def non_inferior(comparison: Comparison, tolerance: float) -> Comparison:
    """A "keeps the quality", "comparable" claim: the effect is no worse than ``tolerance`` against the claim's direction.

    Parameters
    ----------
    comparison : Comparison
        The difference (e.g. ``paired(fine_tuned, base, "higher")``), signed so that its
        ``direction`` is the better side.
    tolerance : float
        How much worse still counts as keeping the quality (``>= 0``), in the effect's units;
        the claim's note must say where it comes from.

    Returns
    -------
    Comparison
        The same effect and interval with ``method`` ``"<method>+non-inferior"`` and the
        verdict: ``"reproduced"`` when the whole interval lies above ``-tolerance`` (in the
        claim's direction), ``"contradicted"`` when it lies wholly below, else
        ``"inconclusive"``; ``margin`` stays the interval's half-width.
    """
    if not isinstance(comparison, Comparison):
        raise TypeError(f"comparison must be a Comparison, got {type(comparison).__name__}")
    tolerance = _finite("tolerance", tolerance)
    if tolerance < 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance!r}")
    d = comparison.direction
    worst, best = sorted((d * comparison.low, d * comparison.high))
    if worst > -tolerance:
        verdict_: Verdict = "reproduced"
    elif best < -tolerance:
        verdict_ = "contradicted"
    else:
        verdict_ = "inconclusive"
    return replace(comparison, verdict=verdict_, method=comparison.method + "+non-inferior")
