"""Statistics over seeds with rliable: IQM and 95% stratified-bootstrap intervals.

rliable (Agarwal et al. 2021) is the well-kept reference for these; this module only shapes the
arrays: a run's scores are [seeds] (one task), a curve's are [seeds, evaluation points], where
each point is a task of its own, bootstrapped within itself (rliable's stratified bootstrap).
"""

import contextlib
import warnings

import numpy as np
import scipy.stats
from rliable import library as rly

BOOTSTRAP_REPS = 2000  # rliable's examples use 2,000-50,000; intervals of 5 seeds settle well before


@contextlib.contextmanager
def _numpy_global_seed(seed: int):
    """rliable 1.2's StratifiedBootstrap draws its resamples from numpy's global RNG
    (`update_indices` calls np.random.choice), not from the random_state it is given, so its
    intervals changed from call to call: seed the global RNG for the call and put it back after."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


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
    # rliable's aggregate_iqm (scipy's trim_mean at 0.25) of each point, in one call for all of them:
    # a Python loop over the points cost ~1 s per curve at 2,000 replicates.
    per_point = lambda x: scipy.stats.trim_mean(x, 0.25, axis=0)
    if scores.shape[0] == 1:
        point = scores[0]
        return point, point.copy(), point.copy()
    # random_state is still passed (a later rliable may honour it); arch 7.2 warns that it is deprecated.
    with warnings.catch_warnings(), _numpy_global_seed(seed):
        warnings.simplefilter("ignore", FutureWarning)
        points, intervals = rly.get_interval_estimates({"run": scores}, per_point, reps=reps,
                                                       random_state=np.random.RandomState(seed))
    return points["run"], intervals["run"][0], intervals["run"][1]
