"""Tolerance limits: a coverage with a stated confidence, for the fleet at hand, and a tail beyond the sample.

An integrity budget needs a statement of the form *"a new unit's true PSD lies
under the bound with probability at least p, and this holds with confidence c
for the units fitted"*: a one-sided tolerance limit (Wilks 1941; the 95/95 rule
of nuclear safety analysis), not a coverage averaged over the draw of the
fitted units. This module holds the statistics; :mod:`tropobound.stages.coverage`
applies them to the held-out units' scores.

Three steps, each a function here:

1. **The estimation noise taken out** (:func:`score_noise_variance`,
   :func:`deconvolved_scores`). A held-out unit's score is computed from its
   Eq. 13 estimates, which scatter about its true (windowed) PSD as
   ``chi2_nu / nu`` (:mod:`tropobound.spectral.confidence`). The scores' spread
   is then the spread of the units' true scores plus that noise. Its bias and
   variance are measured by a parametric bootstrap (:func:`score_noise`: the
   unit's own estimate as the truth, redrawn with its degrees of freedom and,
   given the lag window, correlated across frequency as Eq. 13's errors are,
   scored against the same bound); each unit's bias is subtracted and the
   variance removed by variance matching (the constrained-Bayes estimator of
   Louis 1984): ``t_i = m + kappa (s'_i - m)``, ``kappa = sqrt(1 - v /
   Var(s'))``, ``Var(s')`` at its upper confidence limit. It matches the true
   scores' first two moments (for Gaussian scores and noise, their whole
   distribution). The redraw about a noisy maximum understates its bias, so
   less is taken out than there is: the safe side.
2. **Order statistics** (:func:`order_statistic_rank`,
   :func:`coverage_at_confidence`). Of ``n`` exchangeable scores the ``k``-th
   smallest ``X_(k)`` covers a fraction ``F(X_(k)) ~ Beta(k, n - k + 1)`` of
   the population, so it covers at least ``p`` with confidence
   ``P(Binom(n, p) <= k - 1)``. With 59 units the largest covers 0.95 at 0.95.
3. **A generalized Pareto tail** (:func:`tail_fit`) for levels no order
   statistic reaches: peaks over a threshold (the ``2.5 sqrt(n)`` largest
   scores, at most a quarter of them), the shape bounded above (``max_shape``, 0 by default: a tail in dB
   no heavier than exponential, i.e. a PSD tail no heavier than a power law of
   any exponent; negative shapes give a bounded population its endpoint), and
   the quantile taken at its largest over the joint likelihood-ratio
   confidence region of the shape and the scale (the profile likelihood of
   Coles 2001, Section 4.3.3, with the two-parameter critical value: with 25
   exceedances the one-parameter interval is too short).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "TailFit",
    "order_statistic_rank",
    "units_needed",
    "coverage_at_confidence",
    "score_noise",
    "deconvolved_scores",
    "tail_exceedances",
    "tail_units_needed",
    "tail_fit",
    "mean_excess",
    "percent",
]

#: The GPD shape's lower end: below -0.5 the maximum-likelihood estimate is not regular (Smith 1985), and a
#: sample of a light unbounded tail can put its endpoint at its own largest value.
MIN_SHAPE = -0.5
#: Points of the shape grid over which the profile likelihood is maximised.
SHAPE_GRID = 201


def order_statistic_rank(n: int, coverage: float, confidence: float) -> int | None:
    """Return the smallest ``k <= n`` whose ``k``-th smallest score covers ``coverage`` with ``confidence``, or None.

    ``P(F(X_(k)) >= p) = P(Binom(n, p) <= k - 1)`` (Wilks): the smallest ``k``
    with that at least ``confidence``; None when even ``k = n`` falls short.
    """
    from scipy.stats import binom

    if n < 1:
        return None
    k = np.arange(1, n + 1)
    ok = binom.cdf(k - 1, n, coverage) >= confidence - 1e-12
    return int(k[ok][0]) if ok.any() else None


def units_needed(coverage: float, confidence: float) -> int:
    """Return the fewest units whose largest score covers ``coverage`` with ``confidence``: ``ln(1-c) / ln p``."""
    return int(math.ceil(math.log1p(-confidence) / math.log(coverage) - 1e-9))


def coverage_at_confidence(m: int, n: int, confidence: float) -> float:
    """Return the coverage that ``m`` of ``n`` units under a lift support with ``confidence``.

    The ``m``-th smallest of ``n`` scores covers ``Beta(m, n - m + 1)`` of the
    population: its ``1 - confidence`` quantile (0 when ``m = 0``).
    """
    from scipy.stats import beta

    return float(beta.ppf(1.0 - confidence, m, n - m + 1)) if m >= 1 else 0.0


def score_noise(
    rows: np.ndarray,
    bounds: np.ndarray,
    dof: np.ndarray,
    shapes: np.ndarray | None = None,
    *,
    lag_window: np.ndarray | None = None,
    pad_factor: int = 4,
    draws: int = 200,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Return each unit's score bias and variance (dB, dB**2) owed to its estimates' sampling noise (bootstrap).

    The unit's envelope ``rows[i]`` (m2/Hz) is taken as its truth and redrawn
    ``draws`` times as ``rows[i] chi2_nu / nu`` per frequency, ``nu = dof[i]``
    (``inf``: noise-free there, as the unstable periodogram limits and upper
    confidence limits are taken); each draw is scored as the unit was,
    ``max_f 10 log10(E / bounds[i]) / shapes[i]``. The bias is the draws' mean
    score less the unit's own.

    With ``lag_window`` the draws are correlated across frequency as Eq. 13
    estimates' errors are (:func:`tropobound.spectral.confidence.estimate_noise_normals`
    on the first ``K pad_factor + 1`` constraints, the Eq. 13 grid; chi2 marginals by the Wilson-Hilferty
    transform); without, independent per frequency.

    The bias of a maximum over noisy frequencies, redrawn about an estimate that is itself a noisy maximum,
    comes out smaller than the estimate's own (about half of it where the bound follows the PSD: the redraw's
    maximum competes with a curve already peaked at its noise): taking it out leaves the scores biased upwards,
    the safe side, which ``benchmarks/tail.py`` measures against the true scores.

    Parameters
    ----------
    rows, bounds, dof : numpy.ndarray
        ``(n_units, n_constraints)``: envelopes (``-inf`` or 0: no data), the bound
        each unit was scored against (m2/Hz) and the estimates' degrees of freedom.
    shapes : numpy.ndarray, optional
        The lift's shape per unit (``(n_units, n_constraints)``); None: uniform.
    lag_window : numpy.ndarray, optional
        The Langel window on lags ``0..K`` of the Eq. 13 estimates; ``pad_factor`` their grid's padding.
    draws, seed : int
        Bootstrap draws per unit and the generator's seed (the result is reproducible).
    """
    from tropobound.spectral.confidence import estimate_noise_normals

    rng = np.random.default_rng(seed)
    noisy = np.isfinite(dof) & (dof > 0)
    nu = np.where(noisy, dof, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        base = np.where(rows > 0, 10.0 * np.log10(rows / bounds), -np.inf)
    own = (base if shapes is None else base / shapes).max(axis=-1)
    width = 0 if lag_window is None else (len(lag_window) - 1) * pad_factor + 1
    # one draw at a time (the same stream as all at once): memory of one (n_units, n_constraints) array, not `draws`
    scores = np.empty((draws, rows.shape[0]))
    for b in range(draws):
        if lag_window is None:
            g = rng.gamma(nu / 2.0, 2.0 / nu)
        else:
            z = np.zeros(rows.shape)
            z[:, :width] = estimate_noise_normals(rng, rows.shape[0], lag_window, pad_factor)
            g = np.maximum(1.0 - 2.0 / (9.0 * nu) + z * np.sqrt(2.0 / (9.0 * nu)), 1e-3) ** 3
        excess = base + np.where(noisy, 10.0 * np.log10(g), 0.0)
        scores[b] = (excess if shapes is None else excess / shapes).max(axis=-1)
    finite = np.isfinite(scores).all(axis=0) & np.isfinite(own)
    bias, var = np.zeros(rows.shape[0]), np.zeros(rows.shape[0])
    bias[finite] = scores[:, finite].mean(axis=0) - own[finite]
    var[finite] = scores[:, finite].var(axis=0, ddof=1)
    return bias, var


def deconvolved_scores(
    scores: np.ndarray,
    noise_variance: np.ndarray,
    confidence: float | None = None,
    bias: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    """Return the scores with the estimation noise taken out (its bias, then its share of the spread), and kappa.

    ``s'_i = s_i - b_i`` (``bias``: each unit's, :func:`score_noise`; none when None), then
    ``t_i = m + kappa (s'_i - m)``, ``m`` their mean and ``kappa =
    sqrt(max(0, 1 - mean(v) / Var(s')))``: the spread shrunk to what is
    left of it without the noise (variance matching, Louis 1984). With a
    ``confidence``, ``Var(s')`` is its upper confidence limit ``(n - 1) s**2 /
    chi2_{n-1}(1 - confidence)``: a few units' sample variance may be small by
    chance, and the share taken out is then at most the noise's share of that
    limit (on 5 units the limit is 5.6 times the sample variance, on 100 1.29).
    Fewer than three units, or no noise, return the scores unchanged (``kappa = 1``).
    """
    from scipy.stats import chi2

    s = np.asarray(scores, dtype=float)
    if s.size < 3 or not np.any(noise_variance > 0):
        return s.copy(), 1.0
    if bias is not None:
        s = s - np.asarray(bias, dtype=float)
    var = float(np.var(s, ddof=1))
    if confidence is not None:
        var *= (s.size - 1) / float(chi2.ppf(1.0 - confidence, s.size - 1))
    kappa = math.sqrt(max(0.0, 1.0 - float(np.mean(noise_variance)) / var)) if var > 0 else 1.0
    m = float(np.mean(s))
    return m + kappa * (s - m), kappa


@dataclass(frozen=True)
class TailFit:
    """A generalized Pareto tail of the scores and its quantile at an exceedance probability.

    Attributes
    ----------
    threshold_db : float
        ``u``: the scores above it are the tail (dB).
    n_units, n_exceedances : int
        Units scored; how many lie above ``u`` (``zeta = n_exceedances / n_units``).
    shape, scale_db : float
        The maximum-likelihood GPD shape ``xi`` (bounded to ``[MIN_SHAPE, max_shape]``) and scale (dB).
    exceedance : float
        ``p``: the probability of a new unit's score above the quantile.
    quantile_db : float
        The maximum-likelihood ``(1 - p)`` quantile, dB.
    upper_db : float
        Its upper profile-likelihood limit at ``confidence``, dB (what the lift takes).
    confidence : float
    max_shape : float
        The shape's upper bound.
    excesses : numpy.ndarray
        The scores above ``u`` minus ``u``, increasing (dB): for the QQ plot.
    """

    threshold_db: float
    n_units: int
    n_exceedances: int
    shape: float
    scale_db: float
    exceedance: float
    quantile_db: float
    upper_db: float
    confidence: float
    max_shape: float
    excesses: np.ndarray

    def record(self) -> dict:
        """Return the fit's numbers for the model and coverage records."""
        return {
            "threshold_db": self.threshold_db,
            "n_exceedances": self.n_exceedances,
            "threshold_share": self.n_exceedances / self.n_units,
            "shape": self.shape,
            "scale_db": self.scale_db,
            "max_shape": self.max_shape,
            "exceedance": self.exceedance,
            "quantile_db": self.quantile_db,
            "upper_db": self.upper_db,
            "confidence": self.confidence,
            "excesses_db": [float(v) for v in self.excesses],
        }

    def model_quantiles(self, probabilities: np.ndarray) -> np.ndarray:
        """Return the fitted GPD's excess quantiles at ``probabilities`` (dB): the QQ plot's model axis."""
        from scipy.stats import genpareto

        return genpareto.ppf(probabilities, self.shape, scale=self.scale_db)


#: The most of the units a tail may take: below this share of them the threshold is in the tail, not the body.
MAX_TAIL_SHARE = 0.25


def tail_exceedances(n: int, per_sqrt_n: float, minimum: int) -> int:
    """Return how many of ``n`` scores form the tail: ``ceil(per_sqrt_n sqrt(n))``, at least ``minimum``.

    At most a quarter of the units (:data:`MAX_TAIL_SHARE`): the threshold rises with ``n`` as ``sqrt(n)``
    exceedances do, so that a larger fleet fits the tail nearer its asymptotic form (a threshold at a fixed share
    of 1,000 units sits in the body of a normal population and bends the shape down).
    """
    return min(int(MAX_TAIL_SHARE * n), max(int(minimum), int(math.ceil(per_sqrt_n * math.sqrt(n) - 1e-9))))


def tail_units_needed(min_exceedances: int) -> int:
    """Return the fewest units a tail fit takes: ``min_exceedances`` over the tail's largest share of them."""
    return int(math.ceil(min_exceedances / MAX_TAIL_SHARE - 1e-9))


#: How many times the quantile's search range is widened (by 1e3 each) before a region that does not close is refused.
MAX_WIDENINGS = 8


def _growth(shape: np.ndarray, ratio: float) -> np.ndarray:
    """``(ratio**xi - 1) / xi`` (``ln ratio`` at 0): the quantile's excess over the threshold per unit of scale."""
    lr = math.log(ratio)
    small = np.abs(shape) < 1e-8
    safe = np.where(small, 1.0, shape)
    return np.where(small, lr, np.expm1(safe * lr) / safe)


def _loglik(y: np.ndarray, shape: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """GPD log-likelihood of the excesses ``y`` at each (shape, scale) pair (``-inf`` outside the support).

    ``shape`` and ``scale`` broadcast together; the excesses run along a new last axis.
    """
    from scipy.stats import genpareto

    with np.errstate(divide="ignore", invalid="ignore"):
        ll = genpareto.logpdf(y, np.asarray(shape)[..., None], scale=np.asarray(scale)[..., None]).sum(axis=-1)
    return np.where(np.isfinite(ll), ll, -np.inf)


def _profile(y: np.ndarray, z: float, shapes: np.ndarray, ratio: float) -> float:
    """Profile log-likelihood of the quantile's excess ``z`` over the threshold (maximised over the shape)."""
    if z <= 0:
        return -np.inf
    return float(np.max(_loglik(y, shapes, z / _growth(shapes, ratio))))


def _grid_profile(y: np.ndarray, z_grid: np.ndarray, shapes: np.ndarray, ratio: float) -> np.ndarray:
    """Return the profile log-likelihood (:func:`_profile`) at every point of ``z_grid``."""
    return _loglik(y, shapes[None, :], z_grid[:, None] / _growth(shapes, ratio)[None, :]).max(axis=1)


def _closed(
    y: np.ndarray, z_grid: np.ndarray, ll_grid: np.ndarray, z_hat: float, crit: float, shapes: np.ndarray, ratio: float
) -> tuple[np.ndarray, np.ndarray]:
    """Widen the quantile's search range upwards until the likelihood region closes inside it.

    With a heavy shape bound and a small exceedance the region's upper end can lie far beyond the first range;
    taking the range's end there would understate the quantile. Raises ValueError when it has not closed after
    :data:`MAX_WIDENINGS` widenings (a level these units cannot bound).
    """
    for _ in range(MAX_WIDENINGS):
        if np.any((z_grid > z_hat) & (ll_grid < crit)):
            return z_grid, ll_grid
        more = np.geomspace(z_grid[-1], z_grid[-1] * 1e3, 61)[1:]
        z_grid = np.concatenate([z_grid, more])
        ll_grid = np.concatenate([ll_grid, _grid_profile(y, more, shapes, ratio)])
    raise ValueError(
        f"the likelihood region of the quantile does not close below {z_grid[-1]:.3g} dB over the threshold: "
        "the tail fit cannot bound this level"
    )


def tail_fit(
    scores: np.ndarray,
    exceedance: float,
    confidence: float,
    *,
    per_sqrt_n: float,
    min_exceedances: int,
    max_shape: float,
) -> TailFit:
    """Fit a generalized Pareto tail to the largest scores and take the ``1 - exceedance`` quantile's upper limit.

    Parameters
    ----------
    scores : numpy.ndarray
        The units' (corrected) scores, dB.
    exceedance : float
        ``p``, below the tail's share ``zeta``.
    confidence : float
        Of the upper limit: the largest quantile over the joint likelihood-ratio confidence region of the shape
        and the scale (``2 (l_max - l) <= chi2_2(c)``). The one-parameter profile interval (``chi2_1``) missed
        the true quantile in 13 to 26 % of samples of 100 units at 0.95 (25 exceedances), the joint one in at
        most 6 % (``tests/unit/test_tolerance.py`` measures it).
    per_sqrt_n, min_exceedances : float, int
        The tail: the ``max(min_exceedances, ceil(per_sqrt_n sqrt(n)))`` largest scores, at most a quarter
        (:func:`tail_exceedances`); the threshold is the next one down (``bound.tail``).
    max_shape : float
        The shape's upper bound (0: an exponential tail in dB at the heaviest; ``bound.tail``).

    Raises
    ------
    ValueError
        Fewer scores than ``min_exceedances / MAX_TAIL_SHARE``, ``exceedance`` not below the tail's share, or a
        likelihood region that does not close (:func:`_closed`): never the search range's end in its place.
    """
    from scipy.optimize import brentq, minimize_scalar
    from scipy.stats import chi2

    s = np.sort(np.asarray(scores, dtype=float))
    n = s.size
    need = tail_units_needed(min_exceedances)
    if n < need:
        raise ValueError(f"a tail fit needs at least {need} units, got {n}")
    k = tail_exceedances(n, per_sqrt_n, min_exceedances)
    u = float(s[n - k - 1])
    y = np.maximum(s[n - k :] - u, 1e-9)
    ratio = (k / n) / exceedance
    if ratio <= 1:
        raise ValueError(f"exceedance {exceedance:g} is not beyond the tail's share {k / n:g}")
    shapes = np.linspace(MIN_SHAPE, max_shape, SHAPE_GRID)
    prof = lambda z: _profile(y, z, shapes, ratio)  # noqa: E731
    z_grid = np.geomspace(1e-3, 1e3, 241) * max(float(y.max()), 1e-6)
    ll_grid = _grid_profile(y, z_grid, shapes, ratio)
    best = int(np.argmax(ll_grid))
    lo_z, hi_z = z_grid[max(best - 1, 0)], z_grid[min(best + 1, z_grid.size - 1)]
    found = minimize_scalar(lambda z: -prof(z), bounds=(lo_z, hi_z), method="bounded")
    z_hat, ll_hat = (float(found.x), -float(found.fun)) if -found.fun > ll_grid[best] else (z_grid[best], ll_grid[best])
    z_hat, ll_hat = float(z_hat), float(ll_hat)
    crit = ll_hat - 0.5 * float(chi2.ppf(confidence, 2))  # the joint region of (shape, scale)
    z_grid, ll_grid = _closed(y, z_grid, ll_grid, z_hat, crit, shapes, ratio)
    above = np.nonzero((z_grid > z_hat) & (ll_grid < crit))[0]
    z_up = brentq(lambda z: prof(z) - crit, z_hat, float(z_grid[above[0]]))
    ll = _loglik(y, shapes, z_hat / _growth(shapes, ratio))
    xi = float(shapes[int(np.argmax(ll))])
    return TailFit(
        threshold_db=u,
        n_units=n,
        n_exceedances=k,
        shape=xi,
        scale_db=float(z_hat / _growth(np.array([xi]), ratio)[0]),
        exceedance=float(exceedance),
        quantile_db=u + z_hat,
        upper_db=u + float(z_up),
        confidence=float(confidence),
        max_shape=float(max_shape),
        excesses=y,
    )


def percent(p: float) -> str:
    """Write a probability as a percentage with the digits it needs (95.0 %, 99.99 %, 99.999 %)."""
    digits = max(1, math.ceil(-math.log10(max(1.0 - p, 1e-12)) - 1e-9) - 2)
    return f"{100 * p:.{digits}f} %"


def mean_excess(scores: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
    """Return the mean excess ``E[s - u | s > u]`` of the scores over each threshold (NaN where none exceeds): dB."""
    s = np.asarray(scores, dtype=float)
    out = np.full(len(thresholds), np.nan)
    for i, u in enumerate(thresholds):
        over = s[s > u]
        if over.size:
            out[i] = float(np.mean(over - u))
    return out
