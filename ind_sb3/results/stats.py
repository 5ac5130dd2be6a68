"""Aggregate statistics over independent training runs, following rliable.

The method is the one of Agarwal et al. (2021), "Deep Reinforcement Learning at the Edge of the
Statistical Precipice": report the interquartile mean (IQM) next to the mean, each with a
stratified-bootstrap percentile confidence interval over runs (seeds).

The ``rliable`` package itself is not used: its bootstrap comes from ``arch``, and the ``arch``
release that installs next to this project's pinned numpy 2.4 / scipy 1.17 / pandas 3 fails on import
(``deprecate_kwarg()`` changed its signature in pandas 3). The pieces we need are small, so they are
implemented here with numpy and ``scipy.stats.trim_mean`` (the same IQM rliable uses) instead.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from ind_sb3.results.schema import BOOTSTRAP_REPS

__all__ = [
    "Scores",
    "Summary",
    "aggregate_runs",
    "bootstrap_ci",
    "iqm",
    "mean",
    "probability_of_improvement",
    "probability_of_improvement_ci",
]

#: Runs of one task (1-D), a ``(runs, tasks)`` array, or a list/tuple with one 1-D sequence of runs per
#: task (lengths may differ).
Scores: TypeAlias = "npt.ArrayLike | Sequence[npt.ArrayLike]"


def _as_finite_1d(values: npt.ArrayLike, what: str = "values") -> npt.NDArray[np.float64]:
    """Flatten ``values`` to a float array, rejecting empty and non-finite input.

    :param values: Anything :func:`numpy.asarray` accepts.
    :param what: Name used in error messages.
    :returns: A 1-D float64 array with at least one element.
    :raises ValueError: If ``values`` is empty or contains NaN / inf.
    """
    arr = np.asarray(values, dtype=np.float64).ravel()
    if arr.size == 0:
        raise ValueError(f"{what} is empty; expected at least one run score")
    if not np.all(np.isfinite(arr)):
        # A NaN score usually means a broken evaluation; averaging it away would hide that.
        raise ValueError(f"{what} contains NaN or infinite scores; expected finite numbers")
    return arr


def _trim_mean(values: npt.NDArray[np.float64], axis: int | None) -> Any:
    """``scipy.stats.trim_mean(values, 0.25, axis)``; scipy is imported here, where a statistic is computed."""
    from scipy.stats import trim_mean

    return trim_mean(values, 0.25, axis=axis)


def iqm(values: npt.ArrayLike) -> float:
    """Interquartile mean: the mean of the middle 50 % of all scores (rliable's ``aggregate_iqm``).

    Computed as ``scipy.stats.trim_mean(x, 0.25)`` over the flattened scores, which drops
    ``floor(0.25 * n)`` values from each end; e.g. the IQM of ``1..8`` is ``mean(3, 4, 5, 6) = 4.5``.
    For ``n < 4`` nothing is trimmed and the IQM equals the mean.

    :param values: Scores, any shape (flattened).
    :returns: The interquartile mean.
    :raises ValueError: If ``values`` is empty or not finite.
    """
    return float(_trim_mean(_as_finite_1d(values), axis=None))


def mean(values: npt.ArrayLike) -> float:
    """Arithmetic mean of all scores (flattened).

    :param values: Scores, any shape (flattened).
    :returns: The mean.
    :raises ValueError: If ``values`` is empty or not finite.
    """
    return float(np.mean(_as_finite_1d(values)))


# Row-wise versions of this module's statistics: a Python call per replicate costs ~0.3 s per
# 2,000 reps, which adds up over a leaderboard; these give the same values in one numpy call.
_VECTORIZED: dict[Callable[..., float], Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]]] = {
    iqm: lambda m: np.asarray(_trim_mean(m, axis=1), dtype=np.float64),
    mean: lambda m: np.asarray(m.mean(axis=1), dtype=np.float64),
}


def _strata(scores: Scores) -> list[npt.NDArray[np.float64]]:
    """Split ``scores`` into one 1-D array of runs per stratum (task).

    The container type decides the layout, because an equal-length list of lists would otherwise be
    ambiguous: a list or tuple whose elements are sequences holds one stratum per element; anything
    else goes through :func:`numpy.asarray`, where 1-D means the runs of one task and 2-D means a
    ``(runs, tasks)`` matrix with one stratum per column (rliable's score-matrix layout).

    :param scores: See above.
    :returns: The strata, each non-empty and finite.
    :raises ValueError: On empty input, an empty stratum, non-finite values or >2-D arrays.
    """
    if isinstance(scores, list | tuple) and scores and all(np.ndim(s) >= 1 for s in scores):
        return [_as_finite_1d(s, f"stratum {i}") for i, s in enumerate(scores)]
    arr = np.asarray(scores, dtype=np.float64)
    if arr.ndim <= 1:
        return [_as_finite_1d(arr, "scores")]
    if arr.ndim == 2:
        if arr.shape[1] == 0:
            raise ValueError("scores has no tasks (0 columns); expected a (runs, tasks) matrix")
        return [_as_finite_1d(arr[:, j], f"stratum {j}") for j in range(arr.shape[1])]
    raise ValueError(f"scores has {arr.ndim} dimensions; expected 1-D runs or a (runs, tasks) matrix")


def _check_bootstrap_arguments(reps: int, confidence: float) -> None:
    """:raises ValueError: If ``reps`` is not a positive integer or ``confidence`` is outside ``(0, 1)``."""
    if isinstance(reps, bool) or not isinstance(reps, int | np.integer) or reps < 1:
        raise ValueError(f"reps must be a positive integer, got {reps!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")


def _percentile_interval(replicates: npt.NDArray[np.float64], confidence: float) -> tuple[float, float]:
    """The ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` percentiles of bootstrap replicates."""
    alpha = (1.0 - confidence) / 2.0
    low, high = np.percentile(replicates, [100.0 * alpha, 100.0 * (1.0 - alpha)])
    return float(low), float(high)


def bootstrap_ci(
    scores_per_task_or_run: Scores,
    statistic: Callable[[npt.NDArray[np.float64]], float],
    reps: int = BOOTSTRAP_REPS,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Stratified-bootstrap percentile confidence interval of ``statistic``.

    Each bootstrap replicate resamples runs *with replacement within each stratum* (task), keeping
    every stratum's size, so a replicate never borrows runs from another task; this is rliable's
    ``StratifiedBootstrap``. The interval is the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2``
    percentiles of the replicate statistics (numpy's linear interpolation).

    ``statistic`` receives one 1-D array: the resampled strata concatenated in input order (for a
    ``(runs, tasks)`` matrix that is column after column), so aggregate statistics such as
    :func:`iqm` and :func:`mean` can be passed directly.

    With a single run per stratum every replicate equals the data, so the interval collapses to the
    point estimate (zero width): one seed gives no information about spread, and the interval
    says so rather than inventing any.

    :param scores_per_task_or_run: 1-D scores of runs of one task (a single stratum), a 2-D
        ``(runs, tasks)`` array (one stratum per column), or a list/tuple with one 1-D sequence of
        runs per task (one stratum per element; lengths may differ).
    :param statistic: Maps a 1-D array of scores to a float.
    :param reps: Number of bootstrap replicates (>= 1).
    :param confidence: Interval coverage in ``(0, 1)``.
    :param seed: Seed of the numpy ``Generator``; equal inputs and seed give equal intervals.
    :returns: ``(low, high)``.
    :raises ValueError: On empty or non-finite scores, an empty stratum, ``reps < 1`` or
        ``confidence`` outside ``(0, 1)``.
    """
    _check_bootstrap_arguments(reps, confidence)
    strata = _strata(scores_per_task_or_run)
    rng = np.random.default_rng(seed)
    # Draw all indices up front, one block per stratum, so the sample is a single (reps, n) matrix.
    blocks = [s[rng.integers(0, s.size, size=(reps, s.size))] for s in strata]
    resampled = np.concatenate(blocks, axis=1)
    vectorized = _VECTORIZED.get(statistic)
    if vectorized is not None:
        replicates = vectorized(resampled)
    else:
        replicates = np.fromiter((statistic(row) for row in resampled), dtype=np.float64, count=reps)
    return _percentile_interval(replicates, confidence)


@dataclass(frozen=True)
class Summary:
    """Aggregate of the scores of independent runs (seeds) with 95 %-style bootstrap intervals.

    :param n: Number of runs.
    :param mean: Mean score.
    :param mean_ci_low: Lower end of the stratified-bootstrap interval of the mean.
    :param mean_ci_high: Upper end of that interval.
    :param iqm: Interquartile mean.
    :param iqm_ci_low: Lower end of the stratified-bootstrap interval of the IQM.
    :param iqm_ci_high: Upper end of that interval.
    :param std: Sample standard deviation over all runs (``ddof=1``); 0.0 when ``n == 1``.
    """

    n: int
    mean: float
    mean_ci_low: float
    mean_ci_high: float
    iqm: float
    iqm_ci_low: float
    iqm_ci_high: float
    std: float

    def as_dict(self) -> dict[str, Any]:
        """Return the fields as a plain dict (e.g. for a DataFrame row).

        :returns: Field name to value.
        """
        return asdict(self)


def aggregate_runs(
    values: Scores,
    reps: int = BOOTSTRAP_REPS,
    confidence: float = 0.95,
    seed: int = 0,
) -> Summary:
    """Summarize run scores: mean and IQM, each with a stratified-bootstrap interval, and the std.

    For ``n == 1`` both intervals collapse to the point and ``std`` is 0.0 (see :func:`bootstrap_ci`).

    :param values: Run scores in any form :func:`bootstrap_ci` accepts (usually 1-D, one per seed).
    :param reps: Bootstrap replicates.
    :param confidence: Interval coverage in ``(0, 1)``.
    :param seed: Bootstrap seed; both intervals use the same seed, hence the same resamples.
    :returns: The summary.
    :raises ValueError: If there are no runs (``n == 0``), or on the errors of :func:`bootstrap_ci`.
    """
    flat = np.concatenate(_strata(values))
    mean_low, mean_high = bootstrap_ci(values, mean, reps=reps, confidence=confidence, seed=seed)
    iqm_low, iqm_high = bootstrap_ci(values, iqm, reps=reps, confidence=confidence, seed=seed)
    return Summary(
        n=int(flat.size),
        mean=mean(flat),
        mean_ci_low=mean_low,
        mean_ci_high=mean_high,
        iqm=iqm(flat),
        iqm_ci_low=iqm_low,
        iqm_ci_high=iqm_high,
        std=float(np.std(flat, ddof=1)) if flat.size > 1 else 0.0,
    )


# ----------------------------------------------------------------------------------------------
# Probability of improvement
# ----------------------------------------------------------------------------------------------


def _paired_strata(x: Scores, y: Scores) -> list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
    """The runs of ``x`` and ``y`` per task, checked to cover the same number of tasks.

    :raises ValueError: On the errors of :func:`_strata`, or a different number of tasks.
    """
    x_tasks, y_tasks = _strata(x), _strata(y)
    if len(x_tasks) != len(y_tasks):
        raise ValueError(f"x has {len(x_tasks)} tasks and y {len(y_tasks)}; expected the runs of the same tasks")
    return list(zip(x_tasks, y_tasks, strict=True))


def _improvement_rows(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Row-wise P(X > Y) of ``(reps, n)`` and ``(reps, m)`` run scores: the share of pairs won, ties 1/2.

    The Mann-Whitney U of X: its rank sum in the pooled sample (average ranks for ties) minus ``n (n + 1) / 2``.
    """
    n, m = x.shape[1], y.shape[1]
    from scipy.stats import rankdata

    ranks = rankdata(np.concatenate([x, y], axis=1), axis=1)
    u_statistic = ranks[:, :n].sum(axis=1) - n * (n + 1) / 2.0
    return np.asarray(u_statistic / (n * m), dtype=np.float64)


def probability_of_improvement(x: Scores, y: Scores) -> float:
    """Probability that a run of X scores higher than a run of Y (rliable's ``probability_of_improvement``).

    Per task, the Mann-Whitney U statistic of X over Y divided by ``n * m``: the share of the ``n * m`` pairs of
    an X run and a Y run that X wins, a tie counting 1/2; averaged over tasks. ``P(X > Y) + P(Y > X) = 1``;
    e.g. X = [1, 2, 3] against Y = [0, 2, 5] wins 1 + 1.5 + 2 of 9 pairs: 0.5.

    :param x: Runs of X, in any form :func:`bootstrap_ci` accepts (usually 1-D: one task).
    :param y: Runs of Y on the same tasks (the numbers of runs may differ).
    :returns: The probability, in ``[0, 1]``.
    :raises ValueError: On empty or non-finite scores, or when x and y have different numbers of tasks.
    """
    pairs = _paired_strata(x, y)
    return float(np.mean([_improvement_rows(xs[None, :], ys[None, :])[0] for xs, ys in pairs]))


def probability_of_improvement_ci(
    x: Scores,
    y: Scores,
    reps: int = BOOTSTRAP_REPS,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Stratified-bootstrap percentile interval of :func:`probability_of_improvement`.

    Each replicate resamples the runs of X and, independently, the runs of Y with replacement within each task
    (rliable's ``StratifiedIndependentBootstrap``), keeping every size; the interval is the ``(1 - confidence) / 2``
    and ``(1 + confidence) / 2`` percentiles of the replicates. One run each collapses it to the point.

    :param x: Runs of X (see :func:`probability_of_improvement`).
    :param y: Runs of Y on the same tasks.
    :param reps: Bootstrap replicates (>= 1).
    :param confidence: Interval coverage in ``(0, 1)``.
    :param seed: Seed of the numpy ``Generator``.
    :returns: ``(low, high)``.
    :raises ValueError: As :func:`probability_of_improvement`, or for bad ``reps`` / ``confidence``.
    """
    _check_bootstrap_arguments(reps, confidence)
    pairs = _paired_strata(x, y)
    rng = np.random.default_rng(seed)
    replicates = np.zeros(reps)
    for xs, ys in pairs:
        x_resampled = xs[rng.integers(0, xs.size, size=(reps, xs.size))]
        y_resampled = ys[rng.integers(0, ys.size, size=(reps, ys.size))]
        replicates += _improvement_rows(x_resampled, y_resampled)
    replicates /= len(pairs)
    return _percentile_interval(replicates, confidence)
