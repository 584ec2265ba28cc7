"""Statistics over seeds with rliable: IQM and 95% stratified-bootstrap intervals.

rliable (Agarwal et al. 2021) is the well-kept reference for these; this module only shapes the
arrays: a run's scores are [seeds] (one task), a curve's are [seeds, evaluation points], where
each point is a task of its own, bootstrapped within itself (rliable's stratified bootstrap).
"""

import warnings

import numpy as np
from rliable import library as rly
from rliable import metrics

BOOTSTRAP_REPS = 2000  # rliable's examples use 2,000-50,000; intervals of 5 seeds settle well before


def iqm_interval(scores, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> tuple[float, float, float]:
    """(IQM, lower, upper) of the 95% stratified-bootstrap interval of scores [seeds]."""
    point, lo, hi = iqm_curve(np.asarray(scores, np.float64).reshape(-1, 1), reps, seed)
    return float(point[0]), float(lo[0]), float(hi[0])


def iqm_curve(scores, reps: int = BOOTSTRAP_REPS, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(IQM [P], lower [P], upper [P]) of scores [seeds, P]: each of the P points on its own.

    One seed has no spread to resample: its interval is the point itself."""
    scores = np.asarray(scores, np.float64)
    if scores.ndim != 2 or scores.shape[0] == 0:
        raise ValueError(f"scores must be [seeds, points] with at least one seed, got shape {scores.shape}")
    per_point = lambda x: np.array([metrics.aggregate_iqm(x[:, j]) for j in range(x.shape[1])])
    if scores.shape[0] == 1:
        point = scores[0]
        return point, point.copy(), point.copy()
    with warnings.catch_warnings():  # arch 7.2 deprecates the RandomState that rliable 1.2 passes it
        warnings.simplefilter("ignore", FutureWarning)
        points, intervals = rly.get_interval_estimates({"run": scores}, per_point, reps=reps,
                                                       random_state=np.random.RandomState(seed))
    return points["run"], intervals["run"][0], intervals["run"][1]
