"""Rare-event statistics: Wilson, Newcombe's paired hybrid score interval, pooling, seeds needed."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trustcbf_highway.analysis.stats import (
    Z95,
    Interval,
    PairedCounts,
    combine_intervals,
    combine_mean_intervals,
    newcombe_paired_interval,
    paired_mean_interval,
    seeds_needed,
    wilson_interval,
)
from trustcbf_highway.errors import ConfigError


def test_wilson_by_hand():
    zero = wilson_interval(0, 400)
    assert zero.estimate == 0 and zero.low == 0
    assert zero.high == pytest.approx(Z95**2 / (400 + Z95**2))  # 0.0095, not 0
    one = wilson_interval(1, 400)
    assert (one.low, one.high) == pytest.approx((0.000441, 0.014023), abs=2e-6)
    assert wilson_interval(400, 400).high == 1.0
    assert math.isnan(wilson_interval(0, 0).low)


def test_newcombe_0_of_400_against_1_of_400():
    # the controller never, the baseline once: no margin is empty for the baseline's
    # event, but the controller's row is, so phi = 0 and the ends are the Wilson distances
    iv = newcombe_paired_interval(PairedCounts(both=0, only_first=0, only_second=1, neither=399))
    assert iv.estimate == pytest.approx(-0.0025)
    w0, w1 = wilson_interval(0, 400), wilson_interval(1, 400)
    assert iv.low == pytest.approx(-w1.high)  # Δ − (u₂ − p₂) = −u₂
    assert iv.high == pytest.approx(-0.0025 + math.hypot(w0.high, 0.0025 - w1.low))
    assert (iv.low, iv.high) == pytest.approx((-0.01402, 0.00723), abs=1e-5)
    # not below the +0.5 pp margin: one crash fewer in 400 does not show "not worse"
    assert iv.high > 0.005


def test_newcombe_3_against_3():
    concordant = newcombe_paired_interval(PairedCounts(3, 0, 0, 397))
    discordant = newcombe_paired_interval(PairedCounts(0, 3, 3, 394))
    for iv in (concordant, discordant):
        assert iv.estimate == 0 and iv.low == pytest.approx(-iv.high) and iv.high > 0
    # the same three crashes on the same seeds carry more information than on different seeds
    assert concordant.high < discordant.high
    assert (concordant.high, discordant.high) == pytest.approx((0.01056, 0.01518), abs=1e-5)


def test_newcombe_all_equal():
    none = newcombe_paired_interval(PairedCounts(0, 0, 0, 400))
    assert none.estimate == 0 and none.high == pytest.approx(wilson_interval(0, 400).high)
    assert none.low == pytest.approx(-none.high)  # [-0.95 pp, +0.95 pp], not [0, 0]
    half = newcombe_paired_interval(PairedCounts(200, 0, 0, 200))
    assert half.estimate == 0 and 0 < half.high < 0.01
    every = newcombe_paired_interval(PairedCounts(400, 0, 0, 0))
    assert every.estimate == 0 and every.high == pytest.approx(-every.low)


def test_newcombe_matches_published_examples():
    # Fagerland, Lydersen & Laake (2014, "Recommended tests and confidence intervals for paired
    # binomial proportions", Stat. Med.), the Newcombe square-and-add interval of their examples
    cavo = newcombe_paired_interval(PairedCounts(59, 6, 16, 80))
    assert (cavo.estimate, cavo.low, cavo.high) == pytest.approx(
        (-0.0621, -0.1186, -0.0046), abs=1e-4
    )
    bentur = newcombe_paired_interval(PairedCounts(1, 1, 7, 12))
    assert (bentur.low, bentur.high) == pytest.approx((-0.5069, -0.0256), abs=1e-4)


tables = st.tuples(*(st.integers(0, 60) for _ in range(4))).filter(lambda t: sum(t) > 0)


@settings(max_examples=200, deadline=None)
@given(tables)
def test_newcombe_contains_the_estimate_and_stays_in_bounds(cells):
    iv = newcombe_paired_interval(PairedCounts(*map(float, cells)))
    assert -1.0 <= iv.low <= iv.estimate <= iv.high <= 1.0
    assert iv.low < iv.high


@settings(max_examples=100, deadline=None)
@given(tables, st.integers(2, 20))
def test_newcombe_shrinks_with_n(cells, k):
    small = PairedCounts(*map(float, cells))
    large = PairedCounts(*(float(c * k) for c in cells))
    a, b = newcombe_paired_interval(small), newcombe_paired_interval(large)
    assert b.estimate == pytest.approx(a.estimate)
    assert b.high - b.low < a.high - a.low


@settings(max_examples=100, deadline=None)
@given(tables)
def test_swapping_the_arms_mirrors_the_interval(cells):
    a, b, c, d = map(float, cells)
    iv = newcombe_paired_interval(PairedCounts(a, b, c, d))
    swapped = newcombe_paired_interval(PairedCounts(a, c, b, d))
    assert (swapped.low, swapped.high) == pytest.approx((-iv.high, -iv.low), abs=1e-12)


@pytest.mark.parametrize(
    ("cells", "n", "low", "high"),
    [
        ((0.30, 0.15, 0.10, 0.45), 100, 0.93, 0.97),  # common events: about nominal
        ((0.004, 0.006, 0.002, 0.988), 200, 0.95, 1.0),  # rare events: conservative, not 0-wide
    ],
)
def test_newcombe_coverage(cells, n, low, high):
    """2 000 simulated tables: the interval holds the true difference in about 95 % of samples
    (more at rare rates, where it errs on the safe side) and never collapses to zero width."""
    rng = np.random.default_rng(16)
    p = np.asarray(cells)
    truth = p[1] - p[2]
    hits = 0
    for sample in rng.multinomial(n, p, size=2000):
        iv = newcombe_paired_interval(PairedCounts(*map(float, sample)))
        hits += iv.low <= truth <= iv.high
        assert iv.high > iv.low
    assert low <= hits / 2000 <= high


def test_bad_counts_are_named():
    with pytest.raises(ConfigError, match="paired counts must be finite and >= 0"):
        PairedCounts(-1, 0, 0, 1)
    with pytest.raises(ConfigError, match="wilson_interval needs 0 <= events <= n"):
        wilson_interval(5, 4)
    with pytest.raises(ConfigError, match="two 1-D sequences of one length"):
        PairedCounts.from_flags([True], [True, False])
    with pytest.raises(ConfigError, match="positive finite weights"):
        combine_intervals([Interval(0, -1, 1, 2)], weights=[0.0])


def test_from_flags_counts_the_table():
    t = PairedCounts.from_flags([1, 1, 0, 0, 1], [1, 0, 1, 0, 0])
    assert (t.both, t.only_first, t.only_second, t.neither) == (1, 2, 1, 1)
    assert t.rate_first == pytest.approx(0.6) and t.rate_second == pytest.approx(0.4)


def test_pooling_one_part_is_the_part_and_equal_parts_shrink():
    part = newcombe_paired_interval(PairedCounts(3, 4, 1, 92))
    assert combine_intervals([part]) == part
    two = combine_intervals([part, part])
    assert two.estimate == pytest.approx(part.estimate)
    assert part.estimate - two.low == pytest.approx((part.estimate - part.low) / math.sqrt(2))
    assert two.high - part.estimate == pytest.approx((part.high - part.estimate) / math.sqrt(2))


def test_paired_mean_interval_by_hand():
    iv = paired_mean_interval([1.0, 2.0, 3.0])
    # mean 2, sd 1, se 1/sqrt(3), t(0.975, 2) = 4.3027
    assert (iv.low, iv.high) == pytest.approx(
        (2 - 4.30265 / math.sqrt(3), 2 + 4.30265 / math.sqrt(3)), abs=1e-4
    )
    assert math.isnan(paired_mean_interval([1.0]).low)
    assert paired_mean_interval([np.nan, 1.0, 1.0]).n == 2
    pooled = combine_mean_intervals([iv, iv])
    assert pooled.estimate == 2 and pooled.se == pytest.approx(iv.se / math.sqrt(2))
    assert pooled.df == pytest.approx(4.0)  # Welch–Satterthwaite of two equal parts


def test_seeds_needed_with_zero_events_is_the_wilson_bound():
    n = seeds_needed([PairedCounts(0, 0, 0, 200)], lambda iv: iv.high <= 0.005)
    assert n == math.ceil(Z95**2 * (1 / 0.005 - 1))  # 765
    at_n = newcombe_paired_interval(PairedCounts(0, 0, 0, n))
    before = newcombe_paired_interval(PairedCounts(0, 0, 0, n - 1))
    assert at_n.high <= 0.005 < before.high


def test_seeds_needed_is_none_when_the_estimate_misses_the_target():
    worse = PairedCounts(0, 4, 0, 196)  # +2 pp: never "high <= +0.5 pp"
    assert seeds_needed([worse], lambda iv: iv.high <= 0.005) is None
    assert seeds_needed([], lambda iv: True) is None


def test_seeds_needed_already_met_returns_the_current_n():
    t = PairedCounts(0, 0, 40, 160)
    assert seeds_needed([t], lambda iv: iv.high < 0) == 200


# -- mean ± 95 % CI (normal approximation), the one helper of the tables and reports --------------
def test_mean_ci95_by_hand_and_at_the_edges():
    from trustcbf_highway.analysis.stats import mean_ci95

    mean, half, n = mean_ci95([1.0, 2.0, 3.0, float("nan"), float("inf")])
    assert (mean, n) == (2.0, 3) and half == pytest.approx(1.96 * 1.0 / math.sqrt(3))
    m1, h1, n1 = mean_ci95([5.0])
    assert (m1, n1) == (5.0, 1) and math.isnan(h1)
    m0, h0, n0 = mean_ci95([])
    assert n0 == 0 and math.isnan(m0) and math.isnan(h0)
