import numpy as np
import pytest

from flapmav_env.study.stats import bootstrap_ci, iqm


def test_the_bootstrap_interval_holds_the_mean_and_narrows_with_more_values():
    rng = np.random.default_rng(1)
    few, many = rng.normal(3.0, 1.0, 5), rng.normal(3.0, 1.0, 500)
    lo5, hi5 = bootstrap_ci(few)
    lo, hi = bootstrap_ci(many)
    assert lo5 < few.mean() < hi5 and lo < many.mean() < hi
    assert hi - lo < (hi5 - lo5) / 4
    # About 1.96 standard errors each side for many values.
    assert hi - lo == pytest.approx(2 * 1.96 * many.std() / np.sqrt(500), rel=0.1)
    assert bootstrap_ci(few) == (lo5, hi5), "the same numbers give the same interval"


def test_the_bootstrap_interval_of_one_value_or_equal_values_is_a_point():
    assert bootstrap_ci([2.5]) == (2.5, 2.5)
    assert bootstrap_ci([1.0, 1.0, 1.0]) == (1.0, 1.0)


def test_bad_values_are_refused_by_name():
    with pytest.raises(ValueError, match="finite"):
        bootstrap_ci([1.0, float("nan")])
    with pytest.raises(ValueError, match="non-empty"):
        bootstrap_ci([])
    with pytest.raises(ValueError, match="confidence = 1.5"):
        bootstrap_ci([1.0, 2.0], confidence=1.5)


def test_the_interquartile_mean_drops_a_quarter_at_each_end():
    assert iqm([1.0, 2.0, 3.0, 4.0, 100.0]) == pytest.approx(3.0)
    assert iqm([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 1000.0]) == pytest.approx(4.5)
    assert iqm([7.0]) == 7.0


def test_the_ratio_interval_holds_the_ratio_of_the_means():
    from flapmav_env.study.stats import bootstrap_ratio

    ratio, lo, hi = bootstrap_ratio([1.0, 1.1, 0.9, 1.05, 0.95], [2.0, 2.2, 1.8, 2.1, 1.9])
    assert ratio == pytest.approx(0.5) and lo < 0.5 < hi and hi - lo < 0.2
    assert bootstrap_ratio([3.0], [2.0]) == (1.5, 1.5, 1.5)
    with pytest.raises(ValueError, match="b has mean 0"):
        bootstrap_ratio([1.0], [0.0])
