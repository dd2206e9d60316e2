"""Biases (noise.bias): the bounds, the DC response of the filters, and the checks with the means kept."""

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from tropobound.noise.bias import bias_bounds, bias_term, window_mean_max
from tropobound.noise.models import FOGM

DT = 300.0


def test_window_mean_max_exact_values():
    x = np.r_[np.zeros(10), np.full(4, 2.0), np.zeros(10)]
    assert window_mean_max(x, 4) == 2.0
    assert window_mean_max(x, 8) == 1.0  # 4 of 8 samples at 2
    x[10:14] = np.nan  # a window with fewer than half its samples valid does not count
    assert window_mean_max(x, 4) == 0.0
    assert window_mean_max(np.array([1.0, -3.0]), 10) == 1.0  # shorter than the window: its own |mean|
    assert np.isnan(window_mean_max(np.full(5, np.nan), 2))


def test_bias_bounds_fleet_and_station():
    segs = pd.DataFrame(
        {
            "station": ["A", "A", "B", "B"],
            "segment": [0, 1, 0, 1],
            "in_envelope": [True, True, True, False],
            "mean_m": [0.01, -0.04, 0.02, 0.5],  # B's fault is not a bias of the model
            "max_abs_window_mean_m": [0.03, 0.06, 0.09, 0.6],
        }
    )
    fleet, table = bias_bounds(segs)
    assert fleet["segment_mean_m"] == 0.04 and fleet["segment_mean_where"] == {"station": "A", "segment": 1}
    assert fleet["window_mean_m"] == 0.09 and fleet["window_mean_where"] == {"station": "B", "segment": 0}
    assert list(table["station"]) == ["A", "B"]
    assert list(table["max_abs_segment_mean_m"]) == [0.04, 0.02]
    assert table["mean_of_segment_means_m"].iloc[0] == pytest.approx(-0.015)


@pytest.mark.parametrize("ins", [False, True])
def test_constant_residual_drives_exactly_the_bias_term(ins):
    """A constant residual b: the error's second moment with the mean kept is b^2 H(0) H(0)^T (Eq. 4 at 0 Hz)."""
    from tropobound.noise.kalman import error_covariances_from_series
    from tropobound.stages.verify import design_filters

    d = design_filters(FOGM(0.1, 4 * 3600.0), DT, ("gnss_ins" if ins else "gnss",))[0]
    b = -0.042
    u = np.full(3 * d.h.shape[0] + 50, b)
    kept = error_covariances_from_series((d.h,), u, remove_mean=False)[0][0]
    np.testing.assert_allclose(kept, bias_term(d.h, b), rtol=1e-9, atol=1e-15 * b**2)
    zero = error_covariances_from_series((d.h,), u)[0][0]
    assert np.max(np.abs(zero)) < 1e-30 * b**2  # the mean removed, nothing is left but rounding


def test_checks_with_means_kept_flag_a_bias_and_the_bias_term_covers_it():
    """Two FOGM stations, one with a 30 cm bias (the bound: sigma 6.7 cm): the model alone fails on it,
    the model plus the bias term holds."""
    from tropobound.noise.bound import fit_fogm
    from tropobound.stages.verify import verify_fleet
    from tropobound.synthetic.fleet import generate_fleet

    ds, truth = generate_fleet(seed=5, n_stations=2, days=40, storm_station=None, seasonal_fraction=0.0)
    ds.attrs["sample_interval_s"] = DT
    x = ds["residual"].values.copy()
    x[1] += 0.30
    ds["residual"] = (ds["residual"].dims, x)
    n = ds.sizes["time"]
    segs = pd.DataFrame(
        {
            "station": ["S000", "S001"],
            "segment": [0, 0],
            "first_index": [0, 0],
            "n_samples": [n, n],
            "category": ["wss", "wss"],
            "in_envelope": [True, True],
            "mean_m": [float(np.nanmean(x[0])), float(np.nanmean(x[1]))],
            "max_abs_window_mean_m": [window_mean_max(x[0], 216), window_mean_max(x[1], 216)],
        }
    )
    f = np.linspace(0, 0.5 / DT, 1729)
    env_psd = np.max([FOGM(t.sigma_m, t.tau_s).sampled_psd(f, DT) + t.white_sigma_m**2 * DT for t in truth], axis=0)
    env = xr.Dataset({"envelope": ("frequency", env_psd)}, coords={"frequency": f})
    fit = fit_fogm(env_psd, f, DT)
    summary, rec = verify_fleet(ds, segs, env, fit.model, DT)
    assert rec["holds"]  # the zero-mean check is unchanged by the bias
    b = rec["bias"]
    assert b["segment_mean_m"] == pytest.approx(abs(float(np.nanmean(x[1]))))
    assert not b["model_alone"]["holds"] and b["model_alone"]["where"]["station"] == "S001"
    assert b["model_plus_bias_term"]["holds"]
    zt = summary[(summary["station"] == "S001") & (summary["output"] == "zenith_tropo")]
    assert (zt["ratio_mean_kept"] > 1).all() and (zt["ratio_with_bias"] <= 1).all()
