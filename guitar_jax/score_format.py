"""Decimals for a set of scores shown together: a table's rows or a plot's legend.

Returns on the locomotion bodies run to thousands, where whole numbers suffice; the maze's scores
are metres of progress or success rates (0-4), where whole numbers hide the result ("3, 3, 3").
One scale per set, so that the numbers of one table line up.
"""

import math


def score_decimals(values) -> int:
    """0 for scores of 100 or more, 1 for 10-100, 2 below 10 (by the largest finite |value|)."""
    finite = [abs(float(v)) for v in values if v is not None and math.isfinite(float(v))]
    largest = max(finite, default=0.0)
    return 0 if largest >= 100 else 1 if largest >= 10 else 2


def stat_decimals(values) -> int:
    """One decimal more than score_decimals (up to 2): for means, IQMs and references beside the scores."""
    return min(score_decimals(values) + 1, 2)
