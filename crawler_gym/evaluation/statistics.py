"""Statistics of success rates: Wilson intervals, the 50 %-success height from a logistic fit, and the
interquartile mean with stratified bootstrap intervals over seeds (rliable's definitions), in plain NumPy.

- ``wilson_interval(k, n)``: Wilson score interval of a binomial proportion.
- ``height_at_rate(heights, rates)``: the first fall through a level, linearly interpolated (a quick reading of a
  table; ``fit_height_50`` is the estimate to report).
- ``fit_height_50(heights, successes)``: a logistic model ``P(success | h) = 1 / (1 + exp(s (h - h50)))`` with
  slope ``s >= 0`` fitted by maximum likelihood to every episode (one Bernoulli outcome each), ``h50`` with its
  profile-likelihood interval (the ``h50`` values whose likelihood-ratio statistic stays below the chi-square(1)
  quantile). Complete separation (every climb below every failure, as a deterministic constant-speed crawler
  gives) is handled: the profile is flat between the highest success and the lowest failure and the interval is
  that gap. When the interval reaches an end of the tested heights, the data do not bracket 50 % and the result
  says so (``bracketed`` False, the open bound None).
- ``iqm(scores)`` and ``iqm_interval(scores)``: the interquartile mean over all runs x tasks (``scipy.stats.trim_mean``
  with 25 % cut at each end, as ``rliable.metrics.aggregate_iqm``) and its percentile interval from a stratified
  bootstrap that resamples the runs of each task independently (``rliable.library.get_interval_estimates``, which
  uses ``arch``'s ``StratifiedBootstrap``; default 50,000 replicates, 95 %). rliable itself is not a dependency:
  it pulls in arch, scipy, pandas and seaborn for these few lines.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

#: 97.5 % quantile of the standard normal (two-sided 95 %).
Z95 = 1.959963984540054
#: 95 % quantile of the chi-square distribution with one degree of freedom (= Z95 ** 2).
CHI2_1_95 = Z95 * Z95
#: Bootstrap replicates of an IQM interval (rliable's ``get_interval_estimates`` default).
BOOTSTRAP_REPS = 50_000


# ------------------------------------------------------------------------------------------------- binomial
def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (default 95 %); (0, 1) for n = 0."""
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def height_at_rate(heights: np.ndarray, rates: np.ndarray, level: float = 0.5) -> float | None:
    """The step height where the success rate falls through ``level``, linearly interpolated between the last
    height at or above it and the next one below it (the first such fall going up); None if it never falls below
    ``level`` or is below it from the first height on."""
    h = np.asarray(heights, dtype=float)
    r = np.asarray(rates, dtype=float)
    order = np.argsort(h)
    h, r = h[order], r[order]
    if len(h) == 0 or r[0] < level:
        return None
    for i in range(1, len(h)):
        if r[i] < level <= r[i - 1]:
            return float(h[i - 1] + (r[i - 1] - level) / (r[i - 1] - r[i]) * (h[i] - h[i - 1]))
    return None


# ------------------------------------------------------------------------------------------ logistic fit
@dataclass(frozen=True)
class Height50:
    """The 50 %-success height of a logistic fit (see ``fit_height_50``); heights in metres.

    ``height_50_m`` is None when the likelihood is largest at an end of the tested heights (``side`` then says
    which: "above" the highest or "below" the lowest) or when success does not fall with height at all
    (``side`` "flat"); ``ci_low_m`` / ``ci_high_m`` are None where the interval runs into an end of the tested
    heights. ``bracketed`` is True only when the estimate and its whole interval lie inside them. ``resolved`` is
    False when fewer than two tested heights have a success rate strictly between 0 and 100 %: the slope is then
    not identified and the interval is widened to the grid cell(s) where the observed rate crosses 50 %."""

    height_50_m: float | None
    ci_low_m: float | None
    ci_high_m: float | None
    slope_per_m: float
    bracketed: bool
    side: str | None
    separated: bool
    resolved: bool
    episodes: int
    heights_tested: tuple[float, float]
    method: str = "logistic MLE on every episode, 95 % profile-likelihood interval"

    def to_dict(self) -> dict:
        return asdict(self)

    def describe(self) -> str:
        """One line, e.g. ``162.4 mm (95 % CI 160.3-164.8 mm)`` or ``not bracketed: ...``."""
        lo, hi = (v * 1e3 for v in self.heights_tested)
        h50, ci_low, ci_high = self.height_50_m, self.ci_low_m, self.ci_high_m
        if self.bracketed:
            if h50 is None or ci_low is None or ci_high is None:
                raise ValueError(f"a bracketed Height50 has an estimate and both interval ends, got {self!r}")
            line = f"{h50 * 1e3:.1f} mm (95 % CI {ci_low * 1e3:.1f}-{ci_high * 1e3:.1f} mm)"
            if not self.resolved and not self.separated:
                line += "; the fall is sharper than the height grid: test more heights inside the interval"
            return line
        if self.side == "flat":
            return f"not bracketed: success does not fall with step height over {lo:.1f}-{hi:.1f} mm"
        if self.side == "above":
            return f"not bracketed: success stays at or above 50 % up to the highest tested height, {hi:.1f} mm"
        if self.side == "below":
            return f"not bracketed: success is below 50 % from the lowest tested height, {lo:.1f} mm, on"
        if h50 is None:
            raise ValueError(f"a Height50 without an estimate has a side (above, below or flat), got {self!r}")
        est = h50 * 1e3
        a = f"{ci_low * 1e3:.1f}" if ci_low is not None else f"below {lo:.1f}"
        b = f"{ci_high * 1e3:.1f}" if ci_high is not None else f"above {hi:.1f}"
        return f"not bracketed: {est:.1f} mm but the 95 % CI ({a} to {b} mm) runs past the tested heights"


def _log_sigmoid(z: np.ndarray) -> np.ndarray:
    return -np.logaddexp(0.0, -z)


def _profile(h50: np.ndarray, x: np.ndarray, k: np.ndarray, n: np.ndarray, s_max: float):
    """For every ``h50``: the maximum over 0 <= s <= s_max of the binomial log likelihood of ``k`` successes in
    ``n`` episodes at heights ``x`` under ``P = sigmoid(s (h50 - x))``, and the maximising ``s``. The problem is
    concave in ``s`` for fixed ``h50``, so the sign of its derivative is bisected (geometrically: ``s`` spans
    decades)."""
    d = h50[:, None] - x[None, :]  # (G, H)
    f = n - k

    def grad(s: np.ndarray, dd: np.ndarray) -> np.ndarray:
        z = np.clip(s[:, None] * dd, -700, 700)
        sig_pos = 1.0 / (1.0 + np.exp(-z))
        return (dd * (k * (1.0 - sig_pos) - f * sig_pos)).sum(axis=1)

    g = len(h50)
    s = np.full(g, np.nan)
    s[grad(np.zeros(g), d) <= 0] = 0.0
    s[np.isnan(s) & (grad(np.full(g, s_max), d) >= 0)] = s_max
    todo = np.isnan(s)
    if todo.any():
        dd = d[todo]
        a, b = np.full(len(dd), s_max * 1e-16), np.full(len(dd), s_max)
        for _ in range(80):
            m = np.sqrt(a * b)
            up = grad(m, dd) > 0
            a, b = np.where(up, m, a), np.where(up, b, m)
        s[todo] = np.sqrt(a * b)
    eta = s[:, None] * d
    ll = (k * _log_sigmoid(eta) + f * _log_sigmoid(-eta)).sum(axis=1)
    return ll, s


def fit_height_50(
    heights: Sequence[float] | np.ndarray,
    successes: Sequence[bool] | np.ndarray,
    level: float = 0.95,
    resolution: float = 1e-5,
) -> Height50:
    """The 50 %-success height of the logistic model ``P(success | h) = 1 / (1 + exp(s (h - h50)))``, ``s >= 0``,
    fitted to one outcome per episode, with its profile-likelihood interval at ``level``.

    Args:
        heights: step height of each episode [m].
        successes: outcome of each episode.
        level: confidence level of the interval (0.95: the chi-square(1) quantile 3.841).
        resolution: grid spacing of the profile over ``h50`` [m] (default 0.01 mm).

    The slope is capped at ``1 / resolution`` per metre (a transition sharper than the grid is a step), which is
    what makes a completely separated sample (a deterministic crawler) give the middle of its gap as the estimate.
    """
    h = np.asarray(heights, dtype=float).reshape(-1)
    y = np.asarray(successes, dtype=bool).reshape(-1)
    if h.shape != y.shape:
        raise ValueError(f"heights and successes must have the same length, got {h.shape} and {y.shape}")
    if not np.all(np.isfinite(h)):
        raise ValueError("heights must be finite")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if len(h) == 0:
        raise ValueError("fit_height_50 needs at least one episode")
    lo, hi = float(h.min()), float(h.max())
    if hi - lo < resolution:
        hi = lo + resolution
    crit = _chi2_1_quantile(level)
    grid = np.linspace(lo, hi, int(round((hi - lo) / resolution)) + 1)
    x, inv = np.unique(h, return_inverse=True)
    n = np.bincount(inv).astype(float)
    k = np.bincount(inv, weights=y.astype(float))
    ll, s = _profile(grid, x, k, n, s_max=1.0 / resolution)
    best = float(ll.max())
    at_max = np.flatnonzero(ll >= best - 1e-9)
    inside = ll >= best - crit / 2.0
    # The interval is the connected set of grid points around the maximum (the profile is unimodal here).
    i0, i1 = int(at_max[0]), int(at_max[-1])
    while i0 > 0 and inside[i0 - 1]:
        i0 -= 1
    while i1 < len(grid) - 1 and inside[i1 + 1]:
        i1 += 1
    mid = int(round((at_max[0] + at_max[-1]) / 2))
    flat = bool(np.all(s[at_max] == 0.0))
    ci_low = float(grid[i0]) if i0 > 0 else None
    ci_high = float(grid[i1]) if i1 < len(grid) - 1 else None
    side = None
    if flat:
        side = "flat"
    elif at_max[-1] == len(grid) - 1:
        side = "above"
    elif at_max[0] == 0:
        side = "below"
    est = None if side else float(grid[mid])
    # With fewer than two heights strictly between 0 and 100 % the slope is not identified: the likelihood then
    # prefers a step at the one partial height, and the profile interval can exclude heights where the data
    # say nothing (a steep fall between two grid heights). Widen the interval to the grid cell(s) where the
    # observed rate crosses 50 % and say that the height grid limits the answer.
    rate = k / n
    resolved = int(np.sum((k > 0) & (k < n))) >= 2
    if est is not None and not resolved:
        below = x[(x <= est) & (rate >= 0.5)]
        above = x[(x >= est) & (rate <= 0.5)]
        if len(below) and ci_low is not None:
            ci_low = min(ci_low, float(below.max()))
        if len(above) and ci_high is not None:
            ci_high = max(ci_high, float(above.min()))
    return Height50(
        height_50_m=est,
        ci_low_m=ci_low,
        ci_high_m=ci_high,
        slope_per_m=0.0 if flat else float(s[mid]),
        bracketed=est is not None and ci_low is not None and ci_high is not None,
        side=side,
        separated=bool(y.any() and not y.all() and h[y].max() < h[~y].min()),
        resolved=resolved,
        episodes=int(len(h)),
        heights_tested=(float(h.min()), float(h.max())),
    )


def _chi2_1_quantile(level: float) -> float:
    """Quantile of chi-square(1) at ``level``: the square of the normal quantile of (1 + level) / 2."""
    if abs(level - 0.95) < 1e-15:
        return CHI2_1_95
    p = (1.0 + level) / 2.0
    z = _norm_ppf(p)
    return z * z


def _norm_ppf(p: float) -> float:
    # Bisection on the erf-based normal CDF (no scipy needed; exact to double precision after 200 halvings).
    a, b = -40.0, 40.0
    for _ in range(200):
        m = 0.5 * (a + b)
        if 0.5 * (1 + math.erf(m / math.sqrt(2))) < p:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


# ------------------------------------------------------------------------------------- IQM over seeds
def iqm(scores: np.ndarray | Sequence[float]) -> float:
    """Interquartile mean of all values (runs x tasks flattened): the mean after cutting ``int(0.25 n)`` values
    from each end, as ``scipy.stats.trim_mean(scores, 0.25, axis=None)`` (rliable's ``aggregate_iqm``)."""
    v = np.sort(np.asarray(scores, dtype=float).reshape(-1))
    if v.size == 0:
        raise ValueError("iqm needs at least one score")
    if not np.all(np.isfinite(v)):
        raise ValueError("iqm: scores must be finite")
    cut = int(0.25 * v.size)
    return float(v[cut : v.size - cut].mean())


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    """IQM of each replicate: samples (reps, n) -> (reps,)."""
    v = np.sort(samples, axis=1)
    n = v.shape[1]
    cut = int(0.25 * n)
    return v[:, cut : n - cut].mean(axis=1)


def stratified_bootstrap(
    scores: np.ndarray,
    reps: int = BOOTSTRAP_REPS,
    seed: int | None = 0,
    chunk: int = 5_000,
) -> np.ndarray:
    """IQM replicates of a stratified bootstrap of ``scores`` (runs, tasks): in every replicate each task's runs
    are resampled with replacement independently of the other tasks (arch's ``StratifiedBootstrap`` with the
    task as stratum, what rliable does). Returns (reps,) values."""
    x = np.asarray(scores, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 1 or x.shape[1] < 1:
        raise ValueError(f"scores must be (runs, tasks) with at least one of each, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("scores must be finite")
    if reps < 1:
        raise ValueError(f"reps must be >= 1, got {reps}")
    runs, tasks = x.shape
    rng = np.random.default_rng(seed)
    out = np.empty(reps)
    cols = np.arange(tasks)[None, None, :]
    for start in range(0, reps, chunk):
        r = min(chunk, reps - start)
        idx = rng.integers(0, runs, size=(r, runs, tasks))
        out[start : start + r] = _iqm_rows(x[idx, cols].reshape(r, runs * tasks))
    return out


def iqm_interval(
    scores: np.ndarray, reps: int = BOOTSTRAP_REPS, level: float = 0.95, seed: int | None = 0
) -> tuple[float, float, float]:
    """(IQM, low, high): the IQM of ``scores`` (runs, tasks) and its percentile interval at ``level`` from
    ``stratified_bootstrap`` (rliable's ``get_interval_estimates`` defaults: 50,000 replicates, 95 %)."""
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    boot = stratified_bootstrap(scores, reps=reps, seed=seed)
    a = (1 - level) / 2
    lo, hi = np.percentile(boot, [100 * a, 100 * (1 - a)])
    return iqm(scores), float(lo), float(hi)
