"""Equivalent degrees of freedom and upper confidence limits of Eq. 13 estimates, against Monte Carlo truth."""

import numpy as np
import pytest
import scipy.signal as ss

from tropobound.spectral.confidence import lag_window_bandwidth, lag_window_dof, upper_limit
from tropobound.spectral.psd import psd_from_acf, segment_psds
from tropobound.spectral.window import langel

DT, T1, T2 = 1.0, 12.0, 32.0
K = 32


def test_upper_limit_exact_values():
    # with 2 degrees of freedom chi2.ppf(q, 2) = -2 ln(1 - q)
    assert upper_limit(3.0, 2.0, 0.95) == pytest.approx(3.0 * 2.0 / (-2.0 * np.log(0.95)), rel=1e-12)
    np.testing.assert_array_equal(upper_limit([1.0, 2.0], 7.0, 0.0), [1.0, 2.0])
    with pytest.raises(ValueError, match="confidence"):
        upper_limit(1.0, 2.0, 1.0)


def test_dof_without_gaps_is_the_classical_lag_window_figure():
    N = 5000
    w2 = langel(np.arange(-K, K + 1) * DT, T1, T2) ** 2
    assert lag_window_dof(np.full(K + 1, N), DT, T1, T2) == pytest.approx(2 * N / w2.sum(), rel=1e-12)
    assert lag_window_bandwidth(K, DT, T1, T2) == pytest.approx(1 / (DT * w2.sum()), rel=1e-12)
    # fewer pairs, fewer degrees of freedom
    assert lag_window_dof(np.full(K + 1, N // 2), DT, T1, T2) == pytest.approx(N / w2.sum(), rel=1e-12)


def _mid_band(f):
    B = lag_window_bandwidth(K, DT, T1, T2)
    return (f > B) & (f < f[-1] - B)


def _monte_carlo(rng, M, N, phi, gap, estimator="prewhitened"):
    x = ss.lfilter([1.0], [1.0, -phi], rng.standard_normal((M, N)), axis=1)
    x[rng.random((M, N)) < gap] = np.nan
    spec = segment_psds(x, DT, T1, T2, estimator=estimator)
    R = phi ** np.arange(K + 1) / (1 - phi**2)  # the true ACF of the AR(1)
    S_w = psd_from_acf(R, DT, T1, T2)  # what Eq. 13 estimates: the truth seen through the window
    return spec, S_w, lag_window_dof(spec.n_pairs, DT, T1, T2)


@pytest.mark.parametrize(("phi", "gap"), [(0.0, 0.0), (0.75, 0.1)])
def test_dof_matches_the_scatter_of_the_estimates(phi, gap):
    """var(S_hat) / E(S_hat)**2 = 2 / nu: white noise without gaps, and an AR(1) with 10 % random gaps."""
    rng = np.random.default_rng(7)
    spec, S_w, nu = _monte_carlo(rng, 400, 4096, phi, gap)
    mid = _mid_band(spec.frequency)
    ratio = spec.psd[:, mid] / S_w[mid]
    np.testing.assert_allclose(ratio.mean(axis=0), 1.0, atol=4 * np.sqrt(2 / nu.mean() / 400))
    nu_emp = 2 * ratio.mean() ** 2 / ratio.var(axis=0, ddof=1).mean()
    assert nu_emp == pytest.approx(nu.mean(), rel=0.1)


@pytest.mark.parametrize("confidence", [0.9, 0.95])
def test_upper_limit_covers_at_its_level(confidence):
    """The windowed truth lies below the upper limit in a fraction `confidence` of segments (within 3 sd)."""
    rng = np.random.default_rng(11)
    M = 600
    spec, S_w, nu = _monte_carlo(rng, M, 4096, 0.75, 0.1)
    mid = np.flatnonzero(_mid_band(spec.frequency))
    for j in mid[:: max(1, mid.size // 4)][:4]:  # a few frequencies across the band, each its own check
        covered = np.mean(S_w[j] <= upper_limit(spec.psd[:, j], nu, confidence))
        assert abs(covered - confidence) <= 3 * np.sqrt(confidence * (1 - confidence) / M), (j, covered)


def test_dof_is_optimistic_at_low_frequency_when_tau_nears_the_lag_range():
    """The chi-square figure assumes the PSD is smooth over the window's bandwidth. An AR(1) whose correlation
    time (20 samples) is close to the lag range (T2 = 32) has a low-frequency peak narrower than that: there the
    estimates scatter far more than nu says (a limit of the approximation, measured here so that it is known)."""
    rng = np.random.default_rng(7)
    spec, S_w, nu = _monte_carlo(rng, 400, 4096, 0.95, 0.1)
    mid = _mid_band(spec.frequency)
    ratio = spec.psd[:, mid] / S_w[mid]
    nu_emp = 2 * ratio.mean(axis=0) ** 2 / ratio.var(axis=0, ddof=1)
    assert nu_emp[:5].mean() < 0.25 * nu.mean()  # lowest frequencies: a fraction of nu
    assert nu_emp[-5:].mean() == pytest.approx(nu.mean(), rel=0.15)  # high frequencies: as nu says


def test_confidence_raises_the_envelope_by_the_chi_square_factor(rng):
    """psd.confidence p: every segment gets dof and psd_upper, and the batch envelope is their maximum."""
    import xarray as xr

    from conftest import simulate_fogm
    from tropobound.spectral.confidence import lag_window_dof
    from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra

    dt, n = 300.0, 40 * 288
    x = np.stack([simulate_fogm(rng, n, 0.03, 3 * 3600.0, dt) for _ in range(2)])
    ds = xr.Dataset(
        {"residual": (("station", "time"), x)},
        coords={
            "station": ["AAAA", "BBBB"],
            "time": np.datetime64("2020-01-01") + np.arange(n) * np.timedelta64(300, "s"),
            "lat": ("station", [0.0, 1.0]),
            "lon": ("station", [0.0, 1.0]),
            "height": ("station", [0.0, 0.0]),
        },
        attrs={"sample_interval_s": dt},
    )
    base = SpectralParams(T1=6 * 3600.0, T2=12 * 3600.0)
    plain = batch_spectra(ds, base)
    upper = batch_spectra(ds, SpectralParams(T1=base.T1, T2=base.T2, confidence=0.95))
    assert "psd_upper" not in plain[0]
    for p, u in zip(plain, upper):
        np.testing.assert_array_equal(p["psd"].values, u["psd"].values)
        nu = lag_window_dof(u["n_pairs"].values, dt, base.T1, base.T2)
        np.testing.assert_allclose(u["dof"].values, nu, rtol=1e-12)
        mid = u["frequency"].size // 2
        factor = u["psd_upper"].values[:, mid] / u["psd"].values[:, mid]
        from scipy.stats import chi2

        np.testing.assert_allclose(factor, nu / chi2.ppf(0.05, nu), rtol=1e-12)
    env = batch_envelope(upper)["envelope"].values
    np.testing.assert_array_equal(env, np.max([u["psd_upper"].values.max(axis=0) for u in upper], axis=0))
    assert np.all(env > batch_envelope(plain)["envelope"].values)
