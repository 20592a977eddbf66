"""Statistics shared by the chapters: the claims ledger's one significance rule (:mod:`.significance`),
rank statistics (:mod:`.rank_stats`) and preference models (:mod:`.preferences`).

An effect (paired differences over units, a difference of two rates, a rate against a
reference, or a bootstrapped statistic) is estimated with a margin (a t interval for paired
units, Agresti--Caffo/Coull for rates, percentiles for the bootstrap),
and a claim's verdict is ``reproduced`` (beyond the margin in the dissertation's direction),
``contradicted`` (beyond it the other way) or ``inconclusive`` (within it; the margin is
then the smallest effect the sample could detect).
"""

from semstruct.stats.significance import (
    VERDICTS,
    Comparison,
    Verdict,
    best_of,
    bootstrap,
    combine,
    decided,
    non_inferior,
    paired,
    rate,
    t_quantile,
    two_rates,
    verdict,
)

__all__ = [
    "VERDICTS", "Comparison", "Verdict", "best_of", "bootstrap", "combine", "decided", "non_inferior", "paired", "rate",
    "t_quantile", "two_rates", "verdict",
]
