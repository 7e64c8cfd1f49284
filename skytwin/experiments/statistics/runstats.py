"""Statistics over training runs (Agarwal et al., NeurIPS 2021), with scipy's bootstrap.

A learned method is judged by several training runs (seeds), not one. For a run, each
held-out city gets a **normalised score** :func:`city_scores`: the oracle's mission time
over the method's on that city, 0 for a failed mission (not completed, or crashed),
and 0 where the oracle itself failed (the city then says nothing about the methods and
is dropped from both sides of a comparison: see :func:`city_scores`). A run's score is
its mean over the cities. :func:`score_matrix` lays a method's runs out as a (runs,
cities) matrix, the cities paired with the oracle's by scenario id.

- :func:`mean_score`: the mean of every (run, city) score. A failed mission counts in
  full (as 0), where the IQM below trims the lowest quarter of the scores and so can
  hide up to 25 % of failed missions: the tables rank methods by the mean.
- :func:`iqm_interval`: the interquartile mean of the scores of every (run, city) pair
  (``scipy.stats.trim_mean(x, 0.25)``) with a 95 % percentile interval from
  ``scipy.stats.bootstrap``.
- :func:`improvement_probability`: P(X > Y), the probability that a random run of A
  scores higher than a random run of B on a random city (ties count half), with a
  bootstrap interval resampling the runs of both.
- :func:`performance_profile`: the share of (run, city) scores above each threshold.

Both intervals offer two bootstraps (``bootstrap=``, :data:`BOOTSTRAPS`):

- ``"runs"`` (the default): resample **whole runs**; a resampled run keeps all its
  cities. A run's cities are not independent (one policy flies them all, so a good run
  tends to be good everywhere), and with that positive correlation this interval is the
  wider, conservative one.
- ``"stratified"``: rliable's stratified bootstrap (``StratifiedBootstrap`` and
  ``StratifiedIndependentBootstrap`` with the cities as its tasks): the runs of each
  city are resampled independently of the other cities', so one resample may take a
  city from run 1 and the next city from run 3. It treats a run's cities as
  independent, and its interval is the narrower one where they are positively
  correlated.

With one city both are the same.

rliable itself is not a dependency: its ``arch`` requirement does not import with
current pandas (``TypeError`` in ``arch.univariate.base``, measured with rliable 1.2.0).
"""

from __future__ import annotations

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
RESAMPLES = 2000
BOOTSTRAPS = ("runs", "stratified")
"""Whole runs; or each city's runs apart (rliable's stratified bootstrap): module docstring."""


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


def scenario_key(row: dict) -> tuple:
    """A flight's city: the held-out index, or a scenario file and its GU draw.

    Every row of one scene file has the file's name as ``scenario``; its GU draw
    (``gu_seed``) tells the flights apart.
    """
    return row["scenario"], row.get("gu_seed")


def _in_order(rows: list[dict], ids: list, what: str) -> list[dict]:
    """``rows`` in the order of the scenario keys ``ids``; ValueError unless they agree."""
    by_id = {scenario_key(r): r for r in rows}
    if len(by_id) != len(rows) or set(by_id) != set(ids):
        missing = sorted(set(ids) - set(by_id), key=str)
        extra = sorted(set(by_id) - set(ids), key=str)
        raise ValueError(
            f"{what}: its scenarios are not the oracle's ({len(rows)} rows, "
            f"{len(by_id)} ids; missing {missing[:5]}, extra {extra[:5]})"
        )
    return [by_id[i] for i in ids]


def _time(row: dict) -> float | None:
    return row["mission_time_s"] if row["completed"] else None


def score_matrix(runs: list[list[dict]], oracle: list[dict], name: str = "method") -> np.ndarray:
    """(runs, cities) normalised scores of a method's runs (:func:`city_scores`).

    Each run's rows are paired with the oracle's by city (:func:`scenario_key`), not
    by position; the columns are in the oracle's order.

    Raises:
        ValueError: a run's scenario ids are not the oracle's (``name`` says whose).
    """
    ids = [scenario_key(r) for r in oracle]
    oracle_s = [r.get("mission_time_s") for r in oracle]
    return np.array([
        city_scores([_time(r) for r in _in_order(run, ids, f"{name} run {k}")], oracle_s)
        for k, run in enumerate(runs)
    ])  # fmt: skip


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of every finite entry of ``scores``."""
    x = np.asarray(scores, dtype=float).ravel()
    return float(stats.trim_mean(x[np.isfinite(x)], 0.25))


def mean_score(scores: np.ndarray) -> float:
    """Mean of every finite entry of ``scores``: a failed mission's 0 counts in full."""
    x = np.asarray(scores, dtype=float).ravel()
    return float(np.mean(x[np.isfinite(x)]))


def _finite_columns(matrix: np.ndarray) -> np.ndarray:
    m = np.asarray(matrix, dtype=float)
    return m[:, np.all(np.isfinite(m), axis=0)]


def _check(bootstrap: str) -> None:
    if bootstrap not in BOOTSTRAPS:
        raise ValueError(f"bootstrap {bootstrap!r}: one of {', '.join(BOOTSTRAPS)}")


def _pooled_iqm(*cities: np.ndarray, axis: int = -1) -> np.ndarray:
    """IQM of the cities' resampled runs pooled: each city ([resamples,] runs)."""
    return stats.trim_mean(np.concatenate(cities, axis=-1), 0.25, axis=-1)


def iqm_interval(
    matrix: np.ndarray, rng: np.random.Generator, bootstrap: str = "runs"
) -> dict[str, float]:
    """IQM of a (runs, cities) score matrix and its 95 % percentile-bootstrap interval.

    Each city's column is one sample of ``scipy.stats.bootstrap``: ``paired=True``
    draws the same runs for every city (``bootstrap="runs"``, whole runs), ``paired=False``
    draws each city's runs independently (``"stratified"``, rliable's stratified
    bootstrap); see the module docstring. NaN bounds with fewer than two runs.
    """
    _check(bootstrap)
    m = _finite_columns(matrix)
    point = iqm(m)
    if m.shape[0] < 2:
        return {"iqm": point, "low": float("nan"), "high": float("nan"), "runs": m.shape[0]}
    res = stats.bootstrap(
        tuple(m.T), _pooled_iqm, paired=bootstrap == "runs", vectorized=True,
        n_resamples=RESAMPLES, confidence_level=CONFIDENCE, method="percentile", rng=rng,
    )  # fmt: skip
    low, high = res.confidence_interval
    return {"iqm": point, "low": float(low), "high": float(high), "runs": m.shape[0]}


def _p_greater(a: np.ndarray, b: np.ndarray) -> float:
    """P(a > b) + P(a = b) / 2 over the pairs of runs, city by city, averaged over cities."""
    greater = (a[:, None, :] > b[None, :, :]).mean(axis=(0, 1))
    ties = (a[:, None, :] == b[None, :, :]).mean(axis=(0, 1))
    return float(np.mean(greater + 0.5 * ties))


def _resample(m: np.ndarray, rng: np.random.Generator, bootstrap: str) -> np.ndarray:
    """One bootstrap resample of the runs of a (runs, cities) matrix: whole runs
    (``"runs"``) or each city's runs independently (``"stratified"``)."""
    runs, cities = m.shape
    if bootstrap == "runs":
        return m[rng.integers(0, runs, runs)]
    return m[rng.integers(0, runs, (runs, cities)), np.arange(cities)]


def improvement_probability(
    a: np.ndarray, b: np.ndarray, rng: np.random.Generator, bootstrap: str = "runs"
) -> dict[str, float]:
    """P(A > B) over runs and cities, with a bootstrap interval over the runs of both.

    Args:
        a: (runs, cities) scores of method A.
        b: (runs, cities) scores of method B on the same cities.
        rng: the resampling generator.
        bootstrap: one of :data:`BOOTSTRAPS`; A's and B's runs are resampled apart.
    """
    _check(bootstrap)
    keep = np.all(np.isfinite(a), axis=0) & np.all(np.isfinite(b), axis=0)
    a, b = np.asarray(a)[:, keep], np.asarray(b)[:, keep]
    point = _p_greater(a, b)
    draws = [
        _p_greater(_resample(a, rng, bootstrap), _resample(b, rng, bootstrap))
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
