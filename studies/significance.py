"""Paired comparison of two methods that met the same instances (issue 15, item 2).

Both planners of the re-planning study fly the same missions (same truth, same seeds), so each
mission gives a pair. A mission *fails* when the vehicle did not arrive or drove any distance
inside a true keep-out region; the comparison has two parts:

* safety, McNemar's test in its exact form: among the discordant pairs (one method failed, the
  other did not) the count where A failed is Binomial(n, 1/2) under "no difference"; two-sided
  p from :func:`scipy.stats.binomtest`;
* time, the Wilcoxon signed-rank test (:func:`scipy.stats.wilcoxon`, two-sided, zero
  differences dropped) on the paired times of the missions *both* completed successfully.

The verdict for "A is better than B" at level ``alpha``: A is *better* when it is significantly
faster and not significantly less safe, or significantly safer and not significantly slower;
*worse* in the mirror cases; *mixed* when it is significantly faster but less safe (or slower but
safer); otherwise *no significant difference*. A method with fewer failures and equal times is
therefore never "worse", and means alone decide nothing.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.stats import binomtest, rankdata, wilcoxon

BETTER, WORSE, MIXED, SAME = "better", "worse", "mixed", "no significant difference"
VERDICTS = (BETTER, WORSE, MIXED, SAME)


@dataclass(frozen=True)
class PairedComparison:
    """The outcome of :func:`compare`.

    Attributes
    ----------
    pairs : int
        Instances both methods met.
    failures_a, failures_b : int
        Failed missions (not arrived, or any metres inside a true keep-out region).
    only_a_failed, only_b_failed : int
        The discordant pairs.
    mcnemar_p : float
        Exact McNemar p (two-sided); 1 without discordant pairs.
    both_succeeded : int
        Pairs whose times are compared.
    median_difference : float
        Median of time A - time B over those pairs (s; negative: A faster); nan without pairs.
    mean_difference : float
        Their mean (s).
    wilcoxon_p : float
        Wilcoxon signed-rank p (two-sided); 1 when every difference is zero or there are none.
    faster, safer : int
        +1 when A is significantly faster / safer, -1 when B is, 0 otherwise.
    verdict : str
        One of :data:`VERDICTS`, for "A is better than B".
    alpha : float
        The significance level.
    """

    pairs: int
    failures_a: int
    failures_b: int
    only_a_failed: int
    only_b_failed: int
    mcnemar_p: float
    both_succeeded: int
    median_difference: float
    mean_difference: float
    wilcoxon_p: float
    faster: int
    safer: int
    verdict: str
    alpha: float

    def as_dict(self) -> dict:
        """JSON-ready (nan as None)."""
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


def mcnemar_exact(only_a_failed: int, only_b_failed: int) -> float:
    """Two-sided exact McNemar p: the discordant pairs' split against Binomial(n, 1/2)."""
    n = only_a_failed + only_b_failed
    if n == 0:
        return 1.0
    return float(binomtest(only_a_failed, n, 0.5, alternative="two-sided").pvalue)


def signed_rank(differences: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of paired differences (zeros dropped); 1 when none
    are left."""
    d = np.asarray(differences, dtype=float)
    d = d[d != 0]
    if len(d) == 0:
        return 1.0
    return float(wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def compare(time_a: np.ndarray, time_b: np.ndarray, ok_a: np.ndarray, ok_b: np.ndarray,
            alpha: float = 0.05) -> PairedComparison:
    """Compare method A with method B on paired instances.

    Parameters
    ----------
    time_a, time_b : numpy.ndarray
        (n,) each method's time on instance i (s; ignored where the mission failed).
    ok_a, ok_b : numpy.ndarray
        (n,) bool, whether the mission succeeded (arrived, 0 m inside keep-out).
    alpha : float
        Significance level, in (0, 1).

    Returns
    -------
    PairedComparison
        Counts, p-values and the verdict.

    Raises
    ------
    ValueError
        For arrays of different lengths or alpha outside (0, 1).
    """
    ta, tb = np.asarray(time_a, dtype=float), np.asarray(time_b, dtype=float)
    a, b = np.asarray(ok_a, dtype=bool), np.asarray(ok_b, dtype=bool)
    if not (len(ta) == len(tb) == len(a) == len(b)):
        raise ValueError("paired comparison needs one time and one outcome per instance "
                         "for each method")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    only_a, only_b = int(np.sum(~a & b)), int(np.sum(a & ~b))
    p_mc = mcnemar_exact(only_a, only_b)
    both = a & b
    diff = ta[both] - tb[both]
    p_w = signed_rank(diff)
    median = float(np.median(diff)) if len(diff) else math.nan
    mean = float(np.mean(diff)) if len(diff) else math.nan
    faster = 0
    if p_w < alpha and len(diff):
        # the direction of the signed-rank statistic: the larger rank sum
        nz = diff[diff != 0]
        ranks = rankdata(np.abs(nz))       # average ranks of ties, 1-based
        faster = 1 if ranks[nz < 0].sum() > ranks[nz > 0].sum() else -1
    safer = 0 if p_mc >= alpha else (1 if only_b > only_a else -1)
    if (faster > 0 and safer >= 0) or (safer > 0 and faster >= 0):
        verdict = BETTER
    elif (faster < 0 and safer <= 0) or (safer < 0 and faster <= 0):
        verdict = WORSE
    elif faster != 0 or safer != 0:
        verdict = MIXED
    else:
        verdict = SAME
    return PairedComparison(len(a), int(np.sum(~a)), int(np.sum(~b)), only_a, only_b, p_mc,
                            int(np.sum(both)), median, mean, p_w, faster, safer, verdict, alpha)
