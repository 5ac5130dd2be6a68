"""Tests of ind_sb3.results.stats: IQM, stratified bootstrap CIs and run summaries."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from scipy.stats import trim_mean

from ind_sb3.results.stats import (
    Summary,
    aggregate_runs,
    bootstrap_ci,
    iqm,
    mean,
    probability_of_improvement,
    probability_of_improvement_ci,
)


@pytest.mark.parametrize(
    ("values", "expected"),
    [
        (list(range(1, 9)), 4.5),  # drop 1,2 and 7,8 -> mean(3,4,5,6)
        ([8, 1, 7, 2, 6, 3, 5, 4], 4.5),  # order must not matter
        ([1, 2, 3, 4], 2.5),  # drop one each end -> mean(2,3)
        ([1, 2, 3, 4, 100], 3.0),  # floor(0.25*5)=1 dropped each end -> mean(2,3,4)
        (list(range(1, 13)), 6.5),  # drop 3 each end -> mean(4..9)
        ([0, 0, 0, 1e9], 0.0),  # the outlier is trimmed away
        ([3, 1, 2], 2.0),  # n < 4: nothing trimmed, IQM == mean
        ([5.0], 5.0),
    ],
)
def test_iqm_hand_computed(values: list[float], expected: float) -> None:
    assert iqm(values) == pytest.approx(expected)


def test_iqm_flattens_a_score_matrix_like_rliable() -> None:
    matrix = np.arange(1, 9, dtype=float).reshape(4, 2)
    assert iqm(matrix) == pytest.approx(4.5)


def test_mean_hand_computed() -> None:
    assert mean([1, 2, 3, 4, 100]) == pytest.approx(22.0)


@pytest.mark.parametrize("func", [iqm, mean, lambda v: bootstrap_ci(v, mean), aggregate_runs])
def test_empty_input_is_a_clear_value_error(func: object) -> None:
    with pytest.raises(ValueError, match="empty"):
        func([])  # type: ignore[operator]


@pytest.mark.parametrize("bad", [[1.0, float("nan")], [float("inf"), 2.0]])
def test_non_finite_scores_are_rejected(bad: list[float]) -> None:
    with pytest.raises(ValueError, match="NaN or infinite"):
        aggregate_runs(bad)


@pytest.mark.parametrize("statistic", [iqm, mean])
def test_constant_data_gives_zero_width_interval_at_the_constant(statistic: object) -> None:
    assert bootstrap_ci([7.5] * 10, statistic) == (7.5, 7.5)  # type: ignore[arg-type]


def test_two_point_data_gives_the_full_range() -> None:
    # Bootstrap means of [0, 1] are 0, 0.5 or 1 with probabilities 1/4, 1/2, 1/4: the 2.5 % and
    # 97.5 % percentiles of the default replicates are the extremes.
    assert bootstrap_ci([0.0, 1.0], mean) == (0.0, 1.0)


@pytest.mark.parametrize("statistic", [iqm, mean])
def test_interval_contains_the_point_estimate(statistic: object) -> None:
    x = np.random.default_rng(3).normal(10.0, 2.0, size=20)
    low, high = bootstrap_ci(x, statistic)  # type: ignore[arg-type]
    assert low < statistic(x) < high  # type: ignore[operator]


def test_symmetric_data_gives_a_symmetric_interval() -> None:
    x = np.arange(-10.0, 11.0)
    low, high = bootstrap_ci(x, mean, reps=4000)
    assert low < 0.0 < high
    assert abs(low + high) < 0.1 * (high - low)


def test_same_seed_same_interval_other_seed_other_interval() -> None:
    x = np.random.default_rng(0).normal(size=15)
    assert bootstrap_ci(x, iqm, seed=7) == bootstrap_ci(x, iqm, seed=7)
    assert bootstrap_ci(x, iqm, seed=7) != bootstrap_ci(x, iqm, seed=8)
    assert aggregate_runs(x, seed=1) == aggregate_runs(x, seed=1)


def test_fewer_runs_give_a_wider_interval() -> None:
    rng = np.random.default_rng(1)
    few, many = rng.normal(size=5), rng.normal(size=200)
    few_low, few_high = bootstrap_ci(few, mean)
    many_low, many_high = bootstrap_ci(many, mean)
    assert few_high - few_low > 2 * (many_high - many_low)


def test_ci_of_the_mean_has_roughly_nominal_coverage() -> None:
    # Percentile intervals slightly under-cover for small n; a wrong percentile pair (e.g. 5/95 or
    # 0.025/0.975 read as percents) would land far outside this band.
    rng = np.random.default_rng(2024)
    trials = 300
    hits = 0
    for trial in range(trials):
        low, high = bootstrap_ci(rng.normal(0.0, 1.0, size=20), mean, reps=1000, seed=trial)
        hits += low <= 0.0 <= high
    assert 0.88 <= hits / trials <= 0.99


def test_stratification_never_mixes_strata() -> None:
    # Per stratum all runs are equal, so a replicate that keeps every stratum's size always has three
    # 0s and three 10s: mean exactly 5. Pooling the six runs would let a replicate draw, say, five 0s.
    strata = [[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]]
    assert bootstrap_ci(strata, mean) == (5.0, 5.0)
    pooled_low, pooled_high = bootstrap_ci([0.0, 0.0, 0.0, 10.0, 10.0, 10.0], mean)
    assert pooled_high - pooled_low > 2.0


def test_score_matrix_columns_are_the_strata() -> None:
    matrix = np.array([[0.0, 10.0], [0.0, 10.0], [0.0, 10.0]])  # (runs, tasks), rliable's layout
    assert bootstrap_ci(matrix, mean) == (5.0, 5.0)


def test_ragged_strata_keep_their_sizes() -> None:
    # One run of task A and three of task B: every replicate is one 0 and three 10s -> mean 7.5.
    assert bootstrap_ci([[0.0], [10.0, 10.0, 10.0]], mean) == (7.5, 7.5)


def test_statistic_sees_each_stratum_resampled_from_itself_in_order() -> None:
    a, b = [1.0, 2.0, 3.0], [100.0, 200.0]
    seen: list[npt.NDArray[np.float64]] = []

    def record(v: npt.NDArray[np.float64]) -> float:
        seen.append(v.copy())
        return float(np.mean(v))

    bootstrap_ci([a, b], record, reps=300)
    assert len(seen) == 300
    for v in seen:
        assert v.shape == (5,)
        assert set(v[:3]) <= set(a)
        assert set(v[3:]) <= set(b)
    # Resampling really happens (not just the data passed through each time).
    assert len({tuple(v) for v in seen}) > 10


def test_fast_path_matches_a_plain_python_statistic() -> None:
    x = np.random.default_rng(5).normal(size=13)
    assert bootstrap_ci(x, mean) == pytest.approx(bootstrap_ci(x, lambda v: float(np.mean(v))))
    assert bootstrap_ci(x, iqm) == pytest.approx(bootstrap_ci(x, lambda v: float(trim_mean(v, 0.25))))


def test_confidence_level_changes_the_width() -> None:
    x = np.random.default_rng(6).normal(size=30)
    low50, high50 = bootstrap_ci(x, mean, confidence=0.5)
    low95, high95 = bootstrap_ci(x, mean, confidence=0.95)
    assert low95 < low50 < high50 < high95


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"reps": 0}, "reps"),
        ({"reps": -5}, "reps"),
        ({"confidence": 1.0}, "confidence"),
        ({"confidence": 0.0}, "confidence"),
    ],
)
def test_bad_bootstrap_arguments(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        bootstrap_ci([1.0, 2.0, 3.0], mean, **kwargs)  # type: ignore[arg-type]


def test_bad_score_shapes() -> None:
    with pytest.raises(ValueError, match="stratum 1"):
        bootstrap_ci([[1.0, 2.0], []], mean)
    with pytest.raises(ValueError, match="dimensions"):
        bootstrap_ci(np.zeros((2, 2, 2)), mean)


def test_single_run_collapses_to_the_point() -> None:
    s = aggregate_runs([4.2])
    assert s == Summary(
        n=1,
        mean=4.2,
        mean_ci_low=4.2,
        mean_ci_high=4.2,
        iqm=4.2,
        iqm_ci_low=4.2,
        iqm_ci_high=4.2,
        std=0.0,
    )


def test_aggregate_runs_fields() -> None:
    x = [*range(1, 20), 1000.0]  # 19 ordinary runs and one outlier
    s = aggregate_runs(x, reps=3000, seed=4)
    assert s.n == 20
    assert s.mean == pytest.approx(59.5)
    assert s.iqm == pytest.approx(10.5)  # mean(6..15): 5 trimmed each end, the outlier with them
    assert s.std == pytest.approx(float(np.std(x, ddof=1)))
    assert s.mean_ci_low < s.mean < s.mean_ci_high
    assert s.iqm_ci_low < s.iqm < s.iqm_ci_high
    # A replicate needs 6+ copies of the outlier before it reaches the IQM's middle half, while every
    # copy moves the mean by 50: the mean's interval is far wider.
    assert s.mean_ci_high - s.mean_ci_low > 3 * (s.iqm_ci_high - s.iqm_ci_low)
    assert (s.mean_ci_low, s.mean_ci_high) == bootstrap_ci(x, mean, reps=3000, seed=4)
    assert (s.iqm_ci_low, s.iqm_ci_high) == bootstrap_ci(x, iqm, reps=3000, seed=4)
    assert s.as_dict()["iqm"] == s.iqm


# ----------------------------------------------------------------------------------------------
# Probability of improvement
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("x", "y", "expected"),
    [
        # x=1 beats 0 (1); x=2 beats 0, ties 2 (1.5); x=3 beats 0 and 2 (2): 4.5 of 9 pairs.
        ([1, 2, 3], [0, 2, 5], 4.5 / 9),
        ([5, 6], [1, 2, 3], 1.0),
        ([1, 2, 3], [5, 6], 0.0),
        ([2, 2], [2, 2, 2], 0.5),  # all ties
        ([1, 4], [2, 3, 5], 2 / 6),  # 1 beats none, 4 beats 2 and 3
    ],
)
def test_probability_of_improvement_hand_computed(x: list[float], y: list[float], expected: float) -> None:
    assert probability_of_improvement(x, y) == pytest.approx(expected)


def test_probability_of_improvement_is_the_mann_whitney_u_over_n_m() -> None:
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(4)
    for _ in range(20):
        x, y = rng.integers(0, 6, size=rng.integers(1, 8)), rng.integers(0, 6, size=rng.integers(1, 8))
        u = mannwhitneyu(x, y, alternative="two-sided").statistic
        assert probability_of_improvement(x, y) == pytest.approx(u / (x.size * y.size))


def test_probability_of_improvement_is_complementary() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        x, y = rng.normal(size=rng.integers(1, 9)).round(1), rng.normal(size=rng.integers(1, 9)).round(1)
        assert probability_of_improvement(x, y) + probability_of_improvement(y, x) == pytest.approx(1.0)
        assert probability_of_improvement(x, x) == pytest.approx(0.5)
        low, high = probability_of_improvement_ci(x, y, reps=200)
        assert 0.0 <= low <= high <= 1.0


def test_probability_of_improvement_averages_tasks() -> None:
    # Task 0: [1, 2] vs [0, 5] wins 2 of 4; task 1: [3, 4] vs [3, 3] wins 1 + 2 of 4 (ties count 1/2).
    assert probability_of_improvement([[1, 2], [3, 4]], [[0, 5], [3, 3]]) == pytest.approx((0.5 + 0.75) / 2)
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement([[1, 2], [3, 4]], [[0, 5]])


def test_probability_of_improvement_interval() -> None:
    assert probability_of_improvement_ci([3.0], [1.0]) == (1.0, 1.0)  # one run each: the point
    assert probability_of_improvement_ci([5, 6, 7], [1, 2, 3]) == (1.0, 1.0)  # every resample: X wins
    # Overlapping runs: an interval around the point, reproducible with the seed.
    x, y = [1.0, 2.0, 3.0, 4.0, 8.0], [0.0, 2.5, 3.5, 5.0, 6.0]
    low, high = probability_of_improvement_ci(x, y, seed=1)
    assert low < probability_of_improvement(x, y) < high
    assert probability_of_improvement_ci(x, y, seed=1) == (low, high)
    with pytest.raises(ValueError, match="reps"):
        probability_of_improvement_ci(x, y, reps=0)
