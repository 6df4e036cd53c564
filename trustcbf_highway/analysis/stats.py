"""Rare-event statistics for paired benchmark comparisons.

Every controller of a grid drives the same traffic (scenario, mix, seed), so two controllers are
compared **paired over seeds**. Collisions are rare (0–5 in 400 episodes), and intervals that
approximate a proportion by a normal law, or resample it, collapse to ``[0, 0]`` when no event
happened: they claim certainty exactly where the data say least. The intervals here stay valid at
zero or one event.

* :func:`wilson_interval` — score interval for one rate (Wilson 1927), the building block.
* :func:`newcombe_paired_interval` — the difference of two *paired* proportions, Newcombe's hybrid
  score interval (Newcombe 1998, "Improved confidence intervals for the difference between binomial
  proportions based on paired data", Stat. Med. 17:2635–2650, method 10): the two marginal rates'
  Wilson intervals are combined with the estimated correlation φ of the pairs.
* :func:`combine_intervals` — a weighted sum of independent differences (the equal-weight pool
  over traffic mixes) by the *method of variance estimates recovery* (MOVER; Zou & Donner 2008,
  Stat. Med. 27:1693–1702), of which Newcombe's interval is itself the two-rate case; with one
  mix it returns that mix's interval unchanged.
* :func:`paired_mean_interval` / :func:`combine_mean_intervals` — a continuous paired difference
  (time to goal): Student-t interval of the mean of per-seed differences, pooled over mixes with
  Welch–Satterthwaite degrees of freedom.
* :func:`seeds_needed` — when an interval is too wide to decide a target: how many paired seeds
  (per mix) would put its bound where the target needs it if the observed rates held.

All functions are pure (numbers in, numbers out); the pairing of episodes lives in
:mod:`~trustcbf_highway.analysis.compare`, the targets and verdicts in
:mod:`~trustcbf_highway.analysis.verdict`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from trustcbf_highway.errors import ConfigError

__all__ = [
    "Z95",
    "PairedCounts",
    "Interval",
    "MeanInterval",
    "mean_ci95",
    "wilson_interval",
    "newcombe_paired_interval",
    "combine_intervals",
    "paired_mean_interval",
    "combine_mean_intervals",
    "seeds_needed",
    "MAX_SEEDS_NEEDED",
]

#: Two-sided 95 % standard-normal quantile.
Z95 = 1.959963984540054
#: :func:`seeds_needed` gives up beyond this many paired seeds per mix ("not at these rates").
MAX_SEEDS_NEEDED = 10_000_000


def mean_ci95(values: Sequence[float] | np.ndarray) -> tuple[float, float, int]:
    """Mean, 95 % CI half-width and count of the finite values (normal approximation).

    The half-width is 1.96 · sd / √n (sd with ddof = 1): the "mean ± ci95" of the summary tables
    and reports. NaN and ±inf are left out; the mean is NaN for no value and the half-width NaN
    for fewer than 2.
    """
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    n = int(arr.size)
    if not n:
        return math.nan, math.nan, 0
    mean = float(arr.mean())
    if n < 2:
        return mean, math.nan, n
    return mean, float(1.96 * arr.std(ddof=1) / math.sqrt(n)), n


@dataclass(frozen=True)
class Interval:
    """A point estimate with its confidence interval.

    Attributes
    ----------
    estimate, low, high : float
        The estimate and the interval's ends (NaN when undefined, e.g. no pairs).
    n : int
        Number of units it was computed from (pairs, or seeds for means).
    """

    estimate: float
    low: float
    high: float
    n: int

    def contains(self, value: float) -> bool:
        """``low <= value <= high`` (False for an undefined interval)."""
        return bool(self.low <= value <= self.high)


@dataclass(frozen=True)
class PairedCounts:
    """The 2 × 2 table of n paired binary outcomes (event = 1), controller × baseline.

    Counts may be non-integer (:func:`seeds_needed` scales an observed table).

    Attributes
    ----------
    both : float
        Pairs where both had the event.
    only_first : float
        Pairs where only the first (the controller) had it.
    only_second : float
        Pairs where only the second (the baseline) had it.
    neither : float
        Pairs where neither had it.
    """

    both: float
    only_first: float
    only_second: float
    neither: float

    def __post_init__(self) -> None:
        cells = (self.both, self.only_first, self.only_second, self.neither)
        if not all(math.isfinite(c) and c >= 0 for c in cells):
            raise ConfigError(f"paired counts must be finite and >= 0, got {cells}")

    @classmethod
    def from_flags(cls, first: Sequence[bool], second: Sequence[bool]) -> PairedCounts:
        """Count the table from two equally long sequences of paired outcomes."""
        a = np.asarray(first, dtype=bool)
        b = np.asarray(second, dtype=bool)
        if a.shape != b.shape or a.ndim != 1:
            raise ConfigError(
                f"paired outcomes must be two 1-D sequences of one length, got {a.shape} and {b.shape}"
            )
        return cls(
            both=float(np.sum(a & b)),
            only_first=float(np.sum(a & ~b)),
            only_second=float(np.sum(~a & b)),
            neither=float(np.sum(~a & ~b)),
        )

    @property
    def n(self) -> float:
        """Number of pairs."""
        return self.both + self.only_first + self.only_second + self.neither

    @property
    def rate_first(self) -> float:
        """The controller's event rate (NaN without pairs)."""
        return (self.both + self.only_first) / self.n if self.n else math.nan

    @property
    def rate_second(self) -> float:
        """The baseline's event rate (NaN without pairs)."""
        return (self.both + self.only_second) / self.n if self.n else math.nan

    def scaled(self, n: float) -> PairedCounts:
        """The same cell proportions over ``n`` pairs."""
        k = n / self.n
        return PairedCounts(
            self.both * k, self.only_first * k, self.only_second * k, self.neither * k
        )


def _check_z(z: float) -> None:
    if not (math.isfinite(z) and z > 0):
        raise ConfigError(f"the normal quantile z must be a positive number, got {z!r}")


def wilson_interval(events: float, n: float, z: float = Z95) -> Interval:
    """Wilson score interval of a rate ``events / n``.

    Parameters
    ----------
    events, n
        Count of events and of trials, ``0 <= events <= n`` (non-integer counts allowed).
    z
        Normal quantile (default: 95 % two-sided).

    Returns
    -------
    Interval
        ``estimate = events / n`` and the ends ``(c ∓ h)`` with ``c = (events + z²/2)/(n + z²)``,
        ``h = z √(events (n − events)/n + z²/4) / (n + z²)`` (Wilson 1927). At 0 events the
        interval is ``[0, z²/(n + z²)]``, not ``[0, 0]``. NaN ends for ``n = 0``.
    """
    _check_z(z)
    if not (math.isfinite(events) and math.isfinite(n) and 0 <= events <= n):
        raise ConfigError(f"wilson_interval needs 0 <= events <= n, got events={events}, n={n}")
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    p = events / n
    z2 = z * z
    centre = (events + z2 / 2) / (n + z2)
    half = z * math.sqrt(events * (n - events) / n + z2 / 4) / (n + z2)
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half), int(round(n)))


def _phi(t: PairedCounts) -> float:
    """Newcombe's continuity-corrected correlation estimate of the paired rates.

    φ = C / √(row and column totals), with C = ad − bc − n/2 when ad − bc > n/2, C = ad − bc when
    it is negative, 0 in between; φ = 0 when a margin is empty (Newcombe 1998, method 10)."""
    a, b, c, d = t.both, t.only_first, t.only_second, t.neither
    margins = (a + b) * (c + d) * (a + c) * (b + d)
    if margins <= 0:
        return 0.0
    cross = a * d - b * c
    if cross > t.n / 2:
        corrected = cross - t.n / 2
    elif cross < 0:
        corrected = cross
    else:
        corrected = 0.0
    return float(corrected / math.sqrt(margins))


def newcombe_paired_interval(counts: PairedCounts, z: float = Z95) -> Interval:
    """Newcombe's hybrid score interval for the difference of two paired proportions.

    Δ = p₁ − p₂ with p₁ = (a + b)/n (the controller's rate) and p₂ = (a + c)/n (the baseline's), for
    the table ``a = both, b = only_first, c = only_second, d = neither``. With (l₁, u₁), (l₂, u₂) the
    Wilson intervals of p₁, p₂ and φ from :func:`_phi` (Newcombe 1998, Stat. Med. 17:2635, method 10)::

        L = Δ − √((p₁ − l₁)² − 2φ (p₁ − l₁)(u₂ − p₂) + (u₂ − p₂)²)
        U = Δ + √((u₁ − p₁)² − 2φ (u₁ − p₁)(p₂ − l₂) + (p₂ − l₂)²)

    clipped to [−1, 1]. Valid at zero or one event: 0 of 400 against 0 of 400 gives
    [−0.0095, +0.0095], not [0, 0].

    Parameters
    ----------
    counts
        The paired 2 × 2 table.
    z
        Normal quantile (default: 95 % two-sided).

    Returns
    -------
    Interval
        ``estimate`` = Δ, ``n`` = pairs; NaN ends without pairs.
    """
    n = counts.n
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    e1, e2 = counts.both + counts.only_first, counts.both + counts.only_second
    w1, w2 = wilson_interval(e1, n, z), wilson_interval(e2, n, z)
    p1, p2 = w1.estimate, w2.estimate
    phi = _phi(counts)
    dl1, du1 = p1 - w1.low, w1.high - p1
    dl2, du2 = p2 - w2.low, w2.high - p2
    delta = p1 - p2
    low = delta - math.sqrt(max(0.0, dl1**2 - 2 * phi * dl1 * du2 + du2**2))
    high = delta + math.sqrt(max(0.0, du1**2 - 2 * phi * du1 * dl2 + dl2**2))
    return Interval(delta, max(-1.0, low), min(1.0, high), int(round(n)))


def _check_weights(weights: Sequence[float], k: int) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    if w.shape != (k,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise ConfigError(f"need {k} positive finite weights, got {list(weights)!r}")
    return w


def combine_intervals(
    parts: Sequence[Interval], weights: Sequence[float] | None = None
) -> Interval:
    """Interval of the weighted sum Σ wₖ θₖ of independent estimates (MOVER).

    ``L = Σ wₖθₖ − √Σ wₖ²(θₖ − Lₖ)²``, ``U = Σ wₖθₖ + √Σ wₖ²(Uₖ − θₖ)²`` (Zou & Donner 2008),
    for positive weights (default: equal, 1/k: the mean over mixes). Parts with an undefined
    estimate or interval make the result undefined; one part is returned as it is.
    """
    k = len(parts)
    if not k:
        return Interval(math.nan, math.nan, math.nan, 0)
    w = _check_weights([1.0 / k] * k if weights is None else weights, k)
    est = np.array([p.estimate for p in parts], dtype=float)
    lo = np.array([p.low for p in parts], dtype=float)
    hi = np.array([p.high for p in parts], dtype=float)
    n = int(sum(p.n for p in parts))
    if k == 1 and w[0] == 1.0:
        return parts[0]
    centre = float(np.sum(w * est))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return Interval(centre, math.nan, math.nan, n)
    low = centre - math.sqrt(float(np.sum(w**2 * (est - lo) ** 2)))
    high = centre + math.sqrt(float(np.sum(w**2 * (hi - est) ** 2)))
    return Interval(centre, low, high, n)


@dataclass(frozen=True)
class MeanInterval(Interval):
    """:class:`Interval` of a mean with its standard error and degrees of freedom."""

    se: float = math.nan
    df: float = math.nan


def _t_quantile(df: float, level: float = 0.975) -> float:
    from scipy.special import stdtrit  # scipy comes with cvxpy; scipy.stats imports for seconds

    return float(stdtrit(df, level))


def paired_mean_interval(differences: Sequence[float]) -> MeanInterval:
    """Student-t 95 % interval of the mean of paired differences.

    Parameters
    ----------
    differences
        One finite difference per independent unit (per seed: the caller averages the egos of a
        seed first, since they share its traffic).

    Returns
    -------
    MeanInterval
        mean ± t₀.₉₇₅,ₙ₋₁ · sd/√n (sd with ddof = 1); NaN ends for fewer than 2 units.
    """
    d = np.asarray(differences, dtype=float)
    d = d[np.isfinite(d)]
    n = int(d.size)
    if not n:
        return MeanInterval(math.nan, math.nan, math.nan, 0)
    mean = float(d.mean())
    if n < 2:
        return MeanInterval(mean, math.nan, math.nan, n)
    se = float(d.std(ddof=1) / math.sqrt(n))
    half = _t_quantile(n - 1) * se
    return MeanInterval(mean, mean - half, mean + half, n, se=se, df=float(n - 1))


def combine_mean_intervals(
    parts: Sequence[MeanInterval], weights: Sequence[float] | None = None
) -> MeanInterval:
    """Weighted mean of independent means (default equal weights) with a t interval.

    se = √Σ wₖ² seₖ², degrees of freedom by Welch–Satterthwaite, (Σ wₖ² seₖ²)² / Σ (wₖ² seₖ²)²/dfₖ.
    Undefined parts (fewer than 2 units) make the interval undefined.
    """
    k = len(parts)
    if not k:
        return MeanInterval(math.nan, math.nan, math.nan, 0)
    if k == 1 and weights is None:
        return parts[0]
    w = _check_weights([1.0 / k] * k if weights is None else weights, k)
    est = np.array([p.estimate for p in parts], dtype=float)
    se = np.array([p.se for p in parts], dtype=float)
    df = np.array([p.df for p in parts], dtype=float)
    n = int(sum(p.n for p in parts))
    centre = float(np.sum(w * est))
    if not (np.all(np.isfinite(se)) and np.all(np.isfinite(df))):
        return MeanInterval(centre, math.nan, math.nan, n)
    var = w**2 * se**2
    total = float(var.sum())
    if total == 0:
        return MeanInterval(centre, centre, centre, n, se=0.0, df=float(df.sum()))
    dof = total**2 / float(np.sum(var**2 / df))
    half = _t_quantile(dof) * math.sqrt(total)
    return MeanInterval(centre, centre - half, centre + half, n, se=math.sqrt(total), df=dof)


def seeds_needed(
    tables: Sequence[PairedCounts],
    meets: Callable[[Interval], bool],
    weights: Sequence[float] | None = None,
    z: float = Z95,
    max_seeds: int = MAX_SEEDS_NEEDED,
) -> int | None:
    """Paired seeds per mix at which the pooled interval would meet a target, at the observed rates.

    Every mix's table keeps its observed cell proportions and is scaled to n′ pairs (the same n′ in
    every mix, as a grid runs); the pooled interval is :func:`combine_intervals` of the mixes'
    :func:`newcombe_paired_interval`. The answer is the smallest integer
    n′ ≥ the largest current n with ``meets(interval(n′))``, found by doubling and bisection
    (the interval narrows towards the fixed estimate as n′ grows). Newcombe's interval has no
    closed-form inverse, hence the search; with zero events in both arms it reduces to the Wilson
    bound, e.g. ``z²/(n′ + z²) ≤ m`` ⇒ ``n′ ≥ z²(1/m − 1)`` (765 seeds for m = 0.005).

    Returns
    -------
    int or None
        ``None`` when the point estimate itself does not meet the target, a table is empty, or not
        even ``max_seeds`` would do.
    """
    if not tables or any(t.n == 0 for t in tables):
        return None

    def interval(n: float) -> Interval:
        return combine_intervals(
            [newcombe_paired_interval(t.scaled(n), z) for t in tables], weights
        )

    start = int(max(t.n for t in tables))
    if meets(interval(start)):
        return start
    hi = max(start, 1)
    while not meets(interval(hi)):
        if hi >= max_seeds:
            return None
        hi = min(2 * hi, max_seeds)
    lo = max(start, hi // 2)
    while hi - lo > 1:  # meets(hi) is true, meets(lo) false
        mid = (lo + hi) // 2
        if meets(interval(mid)):
            hi = mid
        else:
            lo = mid
    return hi
