"""When the quick reproduction's numbers decide a directional claim: differences of means and
of success counts against Z standard errors; inside that margin a claim is undecided, not "no"."""
from __future__ import annotations

import math

UNDECIDED = "undecided at this size"
# every claim is directional (a above b): decided at 95 % one-sided, z = 1.645 standard errors
Z = 1.645
MIN_EPISODES_FOR_COUNTS = 10  # fewer episodes: a success count decides nothing


def separated(a: float, sa: float, na: int, b: float, sb: float, nb: int) -> str:
    """'greater', 'smaller' or 'undecided': a - b against Z standard errors of the two means
    (``sa``, ``sb``: the episodes' standard deviations); one episode a side decides nothing."""
    if min(na, nb) < 2:
        return "undecided"
    margin = Z * math.hypot(sa / math.sqrt(max(na - 1, 1)), sb / math.sqrt(max(nb - 1, 1)))
    return "greater" if a - b > margin else "smaller" if b - a > margin else "undecided"


def proportions_differ(k1: int, n1: int, k2: int, n2: int) -> str:
    """'greater', 'smaller' or 'undecided' for success counts k of n: Z standard errors of
    the difference of the two rates (pooled), and at least MIN_EPISODES_FOR_COUNTS each."""
    if min(n1, n2) < MIN_EPISODES_FOR_COUNTS:
        return "undecided"
    p = (k1 + k2) / (n1 + n2)
    se = math.sqrt(max(p * (1 - p) * (1 / n1 + 1 / n2), 1e-12))
    d = k1 / n1 - k2 / n2
    return "greater" if d > Z * se else "smaller" if d < -Z * se else "undecided"


def verdict(direction: str) -> str:
    """'yes' for 'greater', 'no' for 'smaller', else undecided."""
    return {"greater": "yes", "smaller": "no"}.get(direction, UNDECIDED)
