"""Unstable segments the paper's way (Section 5.2): periodogram envelope, composite bound, its Kalman check."""

import numpy as np
import pytest

from tropobound.config_types import section
from tropobound.spectral.psd import binned_periodogram, unstable_bin_edges

DT = 300.0


def test_bin_edges_are_anchored_at_nyquist_and_shared():
    e = unstable_bin_edges(DT)
    assert e[-1] == 0.5 / DT and e[0] <= 1e-9 < e[1]
    np.testing.assert_allclose(np.diff(np.log10(e)), 0.1, rtol=1e-12)
    np.testing.assert_array_equal(unstable_bin_edges(DT), e)


@pytest.mark.parametrize("missing", [0.0, 0.3])
def test_binned_periodogram_of_white_noise_is_flat_at_sigma2_dt(rng, missing):
    """Two-sided PSD of white noise is sigma^2 dt at every frequency, with gaps too (taper energy corrected)."""
    n, sigma = 2**16, 0.02
    x = rng.normal(0, sigma, n) + 0.5
    x[rng.random(n) < missing] = np.nan
    e = unstable_bin_edges(DT)
    S, k = binned_periodogram(x, DT, e)
    busy = k >= 200  # bins averaging many ordinates: sampling error about 1/sqrt(k/2)
    assert busy.sum() >= 10
    np.testing.assert_allclose(S[busy], sigma**2 * DT, rtol=0.2)
    assert np.average(S[busy], weights=k[busy]) == pytest.approx(sigma**2 * DT, rel=0.03)
    assert k.sum() == n // 2  # every ordinate but 0 Hz falls in a bin
    assert np.all(np.isnan(S[k == 0]))


def _fleet(days=120, n=4):
    from tropobound.io.residuals import validate_residuals
    from tropobound.segmentation.segment import Segment
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=5, n_stations=n, days=days, storm_station=None)
    x = ds["residual"].values.copy()
    rng = np.random.default_rng(1)
    x[n - 1] = 0.2 * x[n - 1] + np.cumsum(rng.normal(0, 0.004, x.shape[1]))  # a random walk: unstable
    ds["residual"] = (ds["residual"].dims, x, ds["residual"].attrs)
    valid = validate_residuals(ds, "t", min_valid=10)
    m = valid.sizes["time"]
    segs = {f"S{i:03d}": [Segment(0, m, "unstable" if i == n - 1 else "wss", "test")] for i in range(n)}
    return valid, segs


@pytest.fixture(scope="module")
def unstable_fleet():
    from tropobound.stages.fit import fleet_envelope
    from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra

    valid, segs = _fleet()
    params = SpectralParams(18 * 3600.0, 36 * 3600.0, confidence=0.95)
    spectra = batch_spectra(valid, params, segments=segs)
    env = fleet_envelope([batch_envelope(spectra[:2]), batch_envelope(spectra[2:])])
    return valid, spectra, env


def test_unstable_envelope_is_the_max_of_the_unstable_segments_upper_limits(unstable_fleet):
    _, spectra, env = unstable_fleet
    up = spectra[-1]["unstable_psd_upper"].values[0]
    u = env["unstable_envelope"].values
    np.testing.assert_array_equal(u[np.isfinite(up)], up[np.isfinite(up)])
    assert np.all(u[~np.isfinite(up)] == -np.inf)
    assert set(env["unstable_envelope_station"].values[np.isfinite(up)]) == {"S003"}
    for ds in spectra[:-1]:  # stable segments have no periodogram
        assert np.isnan(ds["unstable_psd"].values).all()
    assert np.all(
        spectra[-1]["unstable_psd_upper"].values[0][np.isfinite(up)]
        >= spectra[-1]["unstable_psd"].values[0][np.isfinite(up)]
    )


@pytest.mark.parametrize("tau_max", [1e6, 4 * 3600.0])
def test_the_bound_covers_both_envelopes_and_a_pinned_fogm_gives_the_composite(unstable_fleet, tau_max):
    from tropobound.stages.fit import COMPOSITE_MODEL, fleet_model

    _, _, env = unstable_fleet
    cfg = {
        "model": "fogm",
        "tau_criterion": "min_sigma",
        "tau_s": None,
        "tau_grid": {"min_s": 600, "max_s": tau_max, "n": 40},
    }
    fit, out, cands = fleet_model(env, DT, section("bound", cfg))
    assert COMPOSITE_MODEL in cands
    assert np.all(out["bound"].values >= out["envelope"].values)
    keep = out["unstable_envelope"].values > -np.inf
    assert np.all(out["unstable_bound"].values[keep] >= out["unstable_envelope"].values[keep])
    assert np.min(out["unstable_margin"].values) >= 0
    pinned = cands["fogm"].tau >= tau_max * (1 - 1e-9)
    assert fit.kind == (COMPOSITE_MODEL if pinned else "fogm")
    if tau_max < 1e5:
        assert pinned and fit.random_walk_K > 0


@pytest.mark.slow
def test_the_kalman_check_runs_on_the_composite_and_holds(unstable_fleet):
    from tropobound.stages.fit import COMPOSITE_MODEL, fleet_model
    from tropobound.stages.spectra import segments_table
    from tropobound.stages.verify import verify_fleet

    valid, spectra, env = unstable_fleet
    cfg = {
        "model": COMPOSITE_MODEL,
        "tau_criterion": "min_sigma",
        "tau_s": None,
        "tau_grid": {"min_s": 600, "max_s": 1e6, "n": 40},
    }
    fit, out, _ = fleet_model(env, DT, section("bound", cfg))
    assert fit.kind == COMPOSITE_MODEL
    summary, rec = verify_fleet(valid, segments_table(spectra), out, fit.model, DT)
    assert rec["holds"] and rec["n_segments_checked"] == 4
    assert rec["envelope_quadrature_relative_error"] < 0.05
    assert rec["worst_tropo_ratio"] < 1


def test_held_out_envelopes_carry_the_unstable_bins(unstable_fleet):
    """Coverage folds see the unstable envelope too: its bins follow the Eq. 13 grid on the constraint axis."""
    from tropobound.stages.coverage import held_out_envelopes

    valid, spectra, env = unstable_fleet
    ho = held_out_envelopes(spectra, valid["time"].values[0])
    grid = ho["constraint_grid"].values
    top = ho["held_out_envelope"].values.max(axis=(0, 1))
    np.testing.assert_array_equal(top[grid == "eq13"], env["envelope"].values)
    np.testing.assert_array_equal(top[grid == "unstable"], env["unstable_envelope"].values)
