"""Statistics of results over seeds: the bootstrap confidence interval of a mean, and the
interquartile mean (the aggregate that rliable recommends for few runs).

Both are deterministic: the bootstrap draws from a fixed seed, so a table made twice from
the same numbers is the same table.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Resamples of the bootstrap.
RESAMPLES = 10_000


def _sample(values: Sequence[float], name: str) -> np.ndarray:
    """``values`` as a 1-D array, or the reason it is not a sample (named ``name``)."""
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"{name} must be a non-empty list of numbers, got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError(f"{name} must be finite, got {x.tolist()}")
    return x


def _resampled_means(x: np.ndarray, rng: np.random.Generator, resamples: int) -> np.ndarray:
    """The means of ``resamples`` resamples of ``x`` with replacement."""
    return x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)


def _interval(statistics: np.ndarray, confidence: float) -> tuple[float, float]:
    """The central ``confidence`` quantiles of the bootstrap ``statistics``."""
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(statistics, [tail, 1.0 - tail])
    return float(low), float(high)


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence = {confidence} must be in (0, 1)")


def bootstrap_ci(
    values: Sequence[float], confidence: float = 0.95, resamples: int = RESAMPLES, seed: int = 0
) -> tuple[float, float]:
    """The percentile bootstrap interval of the mean of ``values`` at ``confidence``: the
    quantiles of the means of ``resamples`` resamples with replacement. One value gives the
    interval (value, value)."""
    x = _sample(values, "values")
    _check_confidence(confidence)
    if x.size == 1:
        return float(x[0]), float(x[0])
    return _interval(_resampled_means(x, np.random.default_rng(seed), resamples), confidence)


def bootstrap_ratio(
    a: Sequence[float], b: Sequence[float], confidence: float = 0.95, resamples: int = RESAMPLES, seed: int = 0
) -> tuple[float, float, float]:
    """mean(a) / mean(b) and its percentile bootstrap interval at ``confidence``, the two
    samples resampled independently (they come from independent runs)."""
    x, y = _sample(a, "a"), _sample(b, "b")
    _check_confidence(confidence)
    if y.mean() == 0.0:
        raise ValueError("b has mean 0: the ratio is undefined")
    rng = np.random.default_rng(seed)
    ra = _resampled_means(x, rng, resamples)
    rb = _resampled_means(y, rng, resamples)
    low, high = _interval(ra / rb, confidence)
    return float(x.mean() / y.mean()), low, high


def iqm(values: Sequence[float]) -> float:
    """The interquartile mean: the mean of ``values`` without their lowest and highest
    quarter (``floor(n / 4)`` values at each end, as ``scipy.stats.trim_mean(x, 0.25)``)."""
    x = np.sort(_sample(values, "values"))
    k = x.size // 4
    return float(x[k : x.size - k].mean())
