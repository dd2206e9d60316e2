import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from conftest import simulate_fogm
from tropobound.spectral.acf import acf, lagged_products, sample_acf


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(np.float64, st.integers(2, 3000), elements=st.floats(-1e3, 1e3)),
    st.integers(0, 2000),
)
def test_lagged_products_equal_brute_force(x, k):
    k = min(k, x.size - 1)
    got = lagged_products(x, max_lag=k)
    want = np.array([np.dot(x[: x.size - j], x[j:]) for j in range(k + 1)])
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * max(np.sum(x**2), 1.0))


def test_pair_counts_match_brute_force(rng):
    x = rng.standard_normal(5000)
    x[rng.random(5000) < 0.2] = np.nan
    x[1000:1300] = np.nan
    _, n = sample_acf(x, 400)
    m = np.isfinite(x)
    want = [int(np.sum(m[: m.size - j] & m[j:])) for j in range(401)]
    np.testing.assert_array_equal(n, want)


def test_long_fogm_acf_matches_analytic(rng):
    sigma, tau, dt, n = 0.05, 3600.0, 60.0, 2**20
    x = simulate_fogm(rng, n, sigma, tau, dt)
    R, _ = sample_acf(x, 240)
    lag = np.arange(241) * dt
    truth = sigma**2 * np.exp(-lag / tau)
    # Bartlett: sd of R(k) ~ sigma^2 sqrt(2 tau / (n dt)) for tau/dt >> 1 (~1.2 % here); 5 sd
    np.testing.assert_allclose(R, truth, atol=5 * sigma**2 * np.sqrt(2 * tau / (n * dt)))


def test_gapped_acf_is_unbiased(rng):
    """Mean over realisations of the gapped estimator equals the true ACF (no demeaning bias)."""
    sigma, tau, dt, n, reps, K = 1.0, 600.0, 60.0, 4000, 400, 40
    est = np.empty((reps, K + 1))
    for r in range(reps):
        x = simulate_fogm(rng, n, sigma, tau, dt)
        x[rng.random(n) < 0.25] = np.nan
        gap0 = rng.integers(0, n - 300)
        x[gap0 : gap0 + 300] = np.nan
        est[r], _ = sample_acf(x, K, demean=False)
    truth = sigma**2 * np.exp(-np.arange(K + 1) * dt / tau)
    se = est.std(axis=0, ddof=1) / np.sqrt(reps)
    z = (est.mean(axis=0) - truth) / se
    assert np.max(np.abs(z)) < 4.5, z


def test_all_nan_lag_is_nan():
    x = np.array([1.0, np.nan, 2.0, np.nan, 3.0])
    R, n = sample_acf(x, 3, demean=False)
    assert n[1] == 0 and n[3] == 0 and np.isnan(R[1]) and np.isnan(R[3])
    assert R[2] == pytest.approx((1 * 2 + 2 * 3) / 2)


def test_xarray_wrapper_keeps_units_and_lags(rng):
    t = np.datetime64("2018-01-01") + np.arange(1000) * np.timedelta64(300, "s")
    da = xr.DataArray(
        rng.standard_normal((2, 1000)),
        dims=("station", "time"),
        coords={"station": ["A", "B"], "time": t},
        attrs={"units": "m"},
    )
    out = acf(da, 10)
    assert out["acf"].dims == ("station", "lag")
    assert out["acf"].attrs["units"] == "m2"
    np.testing.assert_array_equal(out["lag"].values, np.arange(11) * 300.0)
    np.testing.assert_array_equal(out["n_pairs"].sel(station="A").values, 1000 - np.arange(11))
