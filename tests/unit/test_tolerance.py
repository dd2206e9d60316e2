"""Tolerance limits (tropobound.tolerance): order statistics, the noise correction, the GPD tail, by Monte Carlo."""

import numpy as np
import pytest
from scipy import special, stats

from tropobound.config import settings
from tropobound.tolerance import (
    coverage_at_confidence,
    deconvolved_scores,
    mean_excess,
    order_statistic_rank,
    score_noise,
    tail_exceedances,
    tail_fit,
    units_needed,
)

TAIL = settings()["bound"]["tail"]  # the schema's defaults: 2.5 sqrt(n) exceedances, at least 15, shape <= 0


@pytest.mark.parametrize(("n", "p", "c"), [(59, 0.95, 0.95), (100, 0.95, 0.95), (100, 0.9, 0.99), (30, 0.8, 0.95)])
def test_the_rank_is_the_smallest_order_statistic_wilks_allows(n, p, c):
    k = order_statistic_rank(n, p, c)
    assert stats.binom.cdf(k - 1, n, p) >= c and (k == 1 or stats.binom.cdf(k - 2, n, p) < c)
    assert coverage_at_confidence(k, n, c) >= p > coverage_at_confidence(k - 1, n, c)


def test_the_95_95_rule_and_what_100_units_support():
    assert units_needed(0.95, 0.95) == 59 and order_statistic_rank(59, 0.95, 0.95) == 59
    assert order_statistic_rank(58, 0.95, 0.95) is None and units_needed(0.99, 0.95) == 299
    assert coverage_at_confidence(100, 100, 0.95) == pytest.approx(0.05 ** (1 / 100))  # 0.970: the largest of 100


def test_an_order_statistic_covers_its_level_with_its_confidence_by_monte_carlo():
    """Uniform units (F(x) = x): the k-th smallest of 100 covers 0.95 in at least 95 % of fleets, and not much more."""
    rng = np.random.default_rng(3)
    k = order_statistic_rank(100, 0.95, 0.95)
    covers = np.sort(rng.random((20000, 100)), axis=1)[:, k - 1] >= 0.95
    exact = stats.binom.cdf(k - 1, 100, 0.95)
    assert covers.mean() == pytest.approx(exact, abs=4 * np.sqrt(exact * (1 - exact) / covers.size))
    assert exact >= 0.95


def test_the_noise_correction_restores_the_true_scores_spread():
    rng = np.random.default_rng(1)
    t = rng.normal(0.0, 1.0, 4000)
    s = t + rng.normal(0.0, 0.7, t.size)
    corrected, kappa = deconvolved_scores(s, np.full(s.size, 0.49))
    assert kappa == pytest.approx(1 / np.sqrt(1.49), rel=0.03)
    assert np.std(corrected) == pytest.approx(1.0, rel=0.03) and np.mean(corrected) == pytest.approx(np.mean(s))
    same, one = deconvolved_scores(s, np.zeros(s.size))
    assert one == 1.0 and np.array_equal(same, s)
    few = s[:5]
    limit = 4 * np.var(few, ddof=1) / stats.chi2.ppf(0.05, 4)  # the variance's upper 0.95 limit on 5 units
    _, k5 = deconvolved_scores(few, np.full(5, 0.49), confidence=0.95)
    assert k5 == pytest.approx(np.sqrt(max(0.0, 1 - 0.49 / limit)))
    assert deconvolved_scores(s, np.full(s.size, 0.49), confidence=0.95)[1] > kappa  # less is taken out


@pytest.mark.parametrize("nu", [8.0, 60.0])
def test_the_score_noise_is_the_chi_square_estimates_log_variance(nu):
    """One frequency: the score noise is 10 log10(chi2_nu / nu), whose variance is (10 / ln 10)**2 psi'(nu / 2)
    and mean (10 / ln 10) (psi(nu / 2) - ln(nu / 2)); the Wilson-Hilferty draws of the correlated bootstrap too."""
    rows, bounds = np.full((3, 1), 2.0), np.ones((3, 1))
    var = (10 / np.log(10)) ** 2 * special.polygamma(1, nu / 2)
    mean = 10 / np.log(10) * (special.digamma(nu / 2) - np.log(nu / 2))
    bias, v = score_noise(rows, bounds, np.full((3, 1), nu), draws=4000)
    np.testing.assert_allclose(v, var, rtol=0.1)
    np.testing.assert_allclose(bias, mean, atol=4 * np.sqrt(var / 4000))
    # a lag window of two lags (K = 2, pad 1: a grid of three frequencies) gives the same marginal
    rows2, bounds2 = np.array([[2.0, 1e-9, 1e-9]] * 3), np.ones((3, 3))
    lags = np.array([1.0, 0.5, 0.0])
    bias2, v2 = score_noise(rows2, bounds2, np.full((3, 3), nu), lag_window=lags, pad_factor=1, draws=4000)
    np.testing.assert_allclose(v2, var, rtol=0.15)
    np.testing.assert_allclose(bias2, mean, atol=4 * np.sqrt(var / 4000) + 0.02)
    assert np.all(score_noise(rows, bounds, np.full((3, 1), np.inf))[1] == 0)  # noise-free


def test_the_correlated_bootstrap_gives_the_maximum_of_eq13_noise():
    """Many frequencies: the score of a flat ratio is the maximum of the estimates' noise. Drawn independently per
    frequency its spread is smaller than with the Eq. 13 estimates' correlation (fewer independent frequencies), and
    the correlated draws' normals have unit variance and the lag window's correlation."""
    from tropobound.spectral.confidence import estimate_noise_normals
    from tropobound.spectral.window import langel

    w = langel(np.arange(49) * 300.0, 7200.0, 14400.0)
    z = estimate_noise_normals(np.random.default_rng(0), 20000, w, 4)
    np.testing.assert_allclose(z.std(axis=0), 1.0, atol=0.03)
    theta = 2 * np.pi * 50 * np.arange(49) / (2 * 48 * 4)  # frequencies 50 and 50 + 4 bins apart (mid-band)
    expected = (w[0] ** 2 + 2 * np.sum(w[1:] ** 2 * np.cos(np.arange(1, 49) * 2 * np.pi * 4 / (2 * 48 * 4)))) / (
        w[0] ** 2 + 2 * np.sum(w[1:] ** 2)
    )
    assert np.corrcoef(z[:, 50], z[:, 54])[0, 1] == pytest.approx(expected, abs=0.03) and theta.size == 49
    rows, bounds, dof = np.ones((2, 193)), np.ones((2, 193)), np.full((2, 193), 100.0)
    _, v_ind = score_noise(rows, bounds, dof, draws=2000)
    _, v_cor = score_noise(rows, bounds, dof, lag_window=w, pad_factor=4, draws=2000)
    assert np.all(v_cor > 1.2 * v_ind)


LAWS = {
    "exponential": stats.expon(0, 1.5),
    "normal": stats.norm(0, 2.0),
    "uniform": stats.uniform(0, 8.0),
    "bounded gpd": stats.genpareto(-0.3, scale=2.0),
}


@pytest.mark.slow
@pytest.mark.parametrize("law", list(LAWS))
def test_the_tail_limit_covers_the_true_quantile_with_its_confidence(law):
    """100 units, exceedance 1e-3 (beyond any order statistic): the upper limit is under the law's true quantile in
    at most 5 % of 80 fleets (within two binomial standard errors)."""
    rng = np.random.default_rng(list(LAWS).index(law))
    dist, p, fleets = LAWS[law], 1e-3, 80
    truth = dist.isf(p)
    misses = [tail_fit(dist.rvs(100, random_state=rng), p, 0.95, **TAIL).upper_db < truth for _ in range(fleets)]
    assert np.mean(misses) <= 0.05 + 2 * np.sqrt(0.05 * 0.95 / fleets)


def test_a_bounded_tail_gets_an_endpoint_and_an_exponential_one_does_not():
    rng = np.random.default_rng(4)
    bounded = tail_fit(stats.uniform(0, 8).rvs(400, random_state=rng), 1e-5, 0.95, **TAIL)
    assert bounded.shape < 0 and bounded.upper_db < 8.0 + 1.5  # near the endpoint, though 1e-5 is far beyond
    expo = tail_fit(stats.expon(0, 1.5).rvs(400, random_state=rng), 1e-5, 0.95, **TAIL)
    assert expo.upper_db > stats.expon(0, 1.5).isf(1e-5)  # an exponential tail is extrapolated, not cut


def test_the_tail_fit_refuses_too_few_units_and_a_level_inside_the_tail():
    with pytest.raises(ValueError, match="at least 60 units"):
        tail_fit(np.arange(59.0), 1e-4, 0.95, **TAIL)
    with pytest.raises(ValueError, match="not beyond the tail"):
        tail_fit(np.arange(100.0), 0.3, 0.95, **TAIL)
    assert tail_exceedances(100, 2.5, 15) == 25 and tail_exceedances(60, 2.5, 15) == 15  # at most a quarter
    assert tail_exceedances(1000, 2.5, 15) == 80 and tail_exceedances(10000, 2.5, 15) == 250


def test_a_heavy_shape_bound_widens_the_search_until_the_likelihood_region_closes():
    """max_shape 0.5, p = 1e-8, 60 units: the region's upper end lies beyond the first search range; the limit
    taken is that end (the profile likelihood there is the region's critical value), never the range's end."""
    from tropobound import tolerance

    rng = np.random.default_rng(8)
    beyond = 0
    for _ in range(20):
        fit = tail_fit(stats.expon(0, 1.0).rvs(60, random_state=rng), 1e-8, 0.95, **{**TAIL, "max_shape": 0.5})
        y, u = fit.excesses, fit.threshold_db
        shapes = np.linspace(tolerance.MIN_SHAPE, 0.5, tolerance.SHAPE_GRID)
        ratio = (fit.n_exceedances / fit.n_units) / 1e-8
        ll_hat = tolerance._profile(y, fit.quantile_db - u, shapes, ratio)
        crit = ll_hat - 0.5 * stats.chi2.ppf(0.95, 2)
        assert tolerance._profile(y, fit.upper_db - u, shapes, ratio) == pytest.approx(crit, abs=1e-6)
        beyond += fit.upper_db - u > 1e3 * y.max()  # where the first range ended
    assert beyond > 0


def test_the_mean_excess_of_an_exponential_is_its_scale():
    x = stats.expon(0, 2.0).rvs(20000, random_state=np.random.default_rng(5))
    np.testing.assert_allclose(mean_excess(x, np.array([0.5, 1.0, 2.0])), 2.0, rtol=0.05)
    assert np.isnan(mean_excess(x, np.array([1e9]))[0])
