"""Statistics over training runs (Agarwal et al., NeurIPS 2021), with scipy's bootstrap.

A learned method is judged by several training runs (seeds), not one. For a run, each
held-out city gets a **normalised score** :func:`city_scores`: the oracle's mission time
over the method's on that city, 0 for a failed mission (not completed, or crashed),
and 0 where the oracle itself failed (the city then says nothing about the methods and
is dropped from both sides of a comparison: see :func:`city_scores`). A run's score is
its mean over the cities.

- :func:`iqm_interval`: the interquartile mean of the scores of every (run, city) pair
  (``scipy.stats.trim_mean(x, 0.25)``) with a 95 % percentile interval from a bootstrap
  over **whole runs** (``scipy.stats.bootstrap`` on the runs axis of the (runs,
  cities) matrix: a resampled run keeps all its cities). rliable's stratified
  bootstrap resamples runs independently within each task; with one suite as the
  task, resampling whole runs is the same, and with cities as tasks it would treat a
  run's cities as independent, which they are not (one policy flies them all).
- :func:`improvement_probability`: P(X > Y), the probability that a random run of A
  scores higher than a random run of B on a random city (ties count half), with a
  bootstrap interval resampling the runs of both.
- :func:`performance_profile`: the share of (run, city) scores above each threshold.

rliable itself is not a dependency: its ``arch`` requirement does not import with
current pandas (``TypeError`` in ``arch.univariate.base``, measured with rliable 1.2.0).
"""

from __future__ import annotations

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
RESAMPLES = 2000


def city_scores(times_s: list, oracle_s: list) -> np.ndarray:
    """(cities,) normalised scores: oracle time / method time, 0 for a failed mission.

    Args:
        times_s: the method's mission time per city (None: failed).
        oracle_s: the oracle's mission time per city (None: failed; score NaN there).
    """
    out = np.zeros(len(times_s))
    for i, (t, o) in enumerate(zip(times_s, oracle_s, strict=True)):
        out[i] = np.nan if o is None else (0.0 if t is None else float(o) / float(t))
    return out


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of every finite entry of ``scores``."""
    x = np.asarray(scores, dtype=float).ravel()
    return float(stats.trim_mean(x[np.isfinite(x)], 0.25))


def _finite_columns(matrix: np.ndarray) -> np.ndarray:
    m = np.asarray(matrix, dtype=float)
    return m[:, np.all(np.isfinite(m), axis=0)]


def iqm_interval(matrix: np.ndarray, rng: np.random.Generator) -> dict[str, float]:
    """IQM of a (runs, cities) score matrix and its stratified-bootstrap 95 % interval."""
    m = _finite_columns(matrix)
    point = iqm(m)
    if m.shape[0] < 2:
        return {"iqm": point, "low": float("nan"), "high": float("nan"), "runs": m.shape[0]}

    def statistic(sample: np.ndarray, axis: int = -1) -> np.ndarray:
        # sample: (cities, [resamples,] runs): runs resampled; one IQM per resample
        flat = np.moveaxis(sample, 0, -2)  # ([resamples,] cities, runs)
        return stats.trim_mean(flat.reshape(*flat.shape[:-2], -1), 0.25, axis=-1)

    res = stats.bootstrap(
        (m.T,), statistic, axis=-1, vectorized=True, n_resamples=RESAMPLES,
        confidence_level=CONFIDENCE, method="percentile", rng=rng,
    )  # fmt: skip
    low, high = res.confidence_interval
    return {"iqm": point, "low": float(low), "high": float(high), "runs": m.shape[0]}


def _p_greater(a: np.ndarray, b: np.ndarray) -> float:
    """P(a > b) + P(a = b) / 2 over the pairs of runs, city by city, averaged over cities."""
    greater = (a[:, None, :] > b[None, :, :]).mean(axis=(0, 1))
    ties = (a[:, None, :] == b[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(greater + 0.5 * ties))


def improvement_probability(
    a: np.ndarray, b: np.ndarray, rng: np.random.Generator
) -> dict[str, float]:
    """P(A > B) over runs and cities, with a bootstrap interval over the runs of both.

    Args:
        a: (runs, cities) scores of method A.
        b: (runs, cities) scores of method B on the same cities.
        rng: the resampling generator.
    """
    keep = np.all(np.isfinite(a), axis=0) & np.all(np.isfinite(b), axis=0)
    a, b = np.asarray(a)[:, keep], np.asarray(b)[:, keep]
    point = _p_greater(a, b)
    draws = [
        _p_greater(a[rng.integers(0, len(a), len(a))], b[rng.integers(0, len(b), len(b))])
        for _ in range(RESAMPLES)
    ]
    tail = (1 - CONFIDENCE) / 2 * 100
    low, high = np.percentile(draws, [tail, 100 - tail])
    return {"p": point, "low": float(low), "high": float(high)}


def performance_profile(matrix: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """The share of (run, city) scores above each threshold (rliable's score distribution)."""
    x = np.asarray(matrix, dtype=float).ravel()
    x = x[np.isfinite(x)]
    return np.array([(x > t).mean() for t in thresholds])
