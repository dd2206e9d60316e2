"""Held-out coverage (stages.coverage) and inflated bounds (noise.models.scaled, FleetFit/CompositeFit.inflated)."""

import numpy as np
import pytest
import xarray as xr

from tropobound.errors import ConfigError
from tropobound.noise.models import FOGM, RandomWalk, SumModel, WhiteNoise, scaled
from tropobound.stages.coverage import (
    coverage_record,
    fold_envelopes,
    held_out_envelopes,
    held_out_fits,
    inflation_db,
    record_years,
    station_folds,
)
from tropobound.stages.fit import fit_bound_model

DT = 300.0
BOUND = {
    "model": "fogm",
    "tau_criterion": "min_sigma",
    "tau_s": None,
    "tau_grid": {"min_s": 600, "max_s": 1e6, "n": 60},
}


@pytest.mark.parametrize(
    "model",
    [
        FOGM(0.1, 3600.0),
        WhiteNoise(2e-4),
        RandomWalk(1e-5),
        SumModel((WhiteNoise(1e-4), FOGM(0.2, 7200.0), RandomWalk(3e-6))),
    ],
)
@pytest.mark.parametrize("db", [0.0, 0.5, 3.0])
def test_scaled_raises_the_psd_by_exactly_db(model, db):
    f = np.linspace(1e-6, 0.5 / DT, 200)
    g = 10 ** (db / 10)
    np.testing.assert_allclose(scaled(model, db).sampled_psd(f, DT), g * model.sampled_psd(f, DT), rtol=1e-13)
    a, b = model.state_space(DT), scaled(model, db).state_space(DT)
    np.testing.assert_array_equal(a.F, b.F)  # phi (tau) kept
    np.testing.assert_allclose(b.Q, g * a.Q, rtol=1e-13)
    np.testing.assert_allclose(b.R, g * a.R, rtol=1e-13)


def test_station_folds_are_balanced_seeded_and_order_free():
    ids = [f"S{i:03d}" for i in range(23)]
    a = station_folds(ids, 5, seed=3)
    assert a == station_folds(ids[::-1], 5, seed=3)
    assert a != station_folds(ids, 5, seed=4)
    sizes = np.bincount(list(a.values()))
    assert sizes.size == 5 and sizes.max() - sizes.min() <= 1
    assert set(station_folds(ids[:3], 5, seed=0).values()) == {0, 1, 2}  # at most one fold per station


def _curves(rng, n, nf, S):
    """Exchangeable station envelopes: upper limits of chi-square(10) estimates of the same PSD ``S``."""
    x = rng.chisquare(10, size=(n, nf)) / 10
    return S[None, :] * x / 0.394  # the 0.95 limit of a 10-dof estimate: chi2.ppf(0.05, 10) / 10 = 0.394


def test_exactly_one_fold_per_frequency_exceeds_its_training_envelope(rng):
    """Exchangeable stations: the fold holding the fleet maximum is the one exceeding, so the fraction is 1/K."""
    n, nf, k = 60, 300, 5
    f = np.linspace(0, 0.5 / DT, nf)
    env = _curves(rng, n, nf, FOGM(0.1, 4 * 3600.0).sampled_psd(f, DT))
    folds = station_folds([f"S{i:02d}" for i in range(n)], k, seed=1)
    rows = np.full((k, nf), -np.inf)
    for i in range(n):
        rows[folds[f"S{i:02d}"]] = np.maximum(rows[folds[f"S{i:02d}"]], env[i])
    identity = held_out_fits(rows, list("01234"), [12] * k, lambda e: (None, e), f, "station")
    exceed = np.array([c.held_out > c.training for c in identity])
    np.testing.assert_array_equal(exceed.sum(axis=0), np.ones(nf))
    assert [c.inflation_needed_db > 0 for c in identity].count(True) >= 1
    fogm = held_out_fits(rows, list("01234"), [12] * k, _fogm_fit(f), f, "station")
    for c in fogm:
        assert np.all(c.bound >= c.training)  # the bound lies above its training envelope ...
        assert np.all((c.margin_db < 0) <= (c.held_out > c.training))  # ... so it is exceeded only where that is
    assert np.mean([np.mean(c.margin_db < 0) for c in fogm]) <= 1 / k


def _fogm_fit(f):
    def fit(e):
        b = fit_bound_model(e, f, DT, BOUND, "fogm")
        return b.model, b.model.sampled_psd(f, DT)

    return fit


def test_a_fold_of_the_same_process_needs_no_inflation_on_average():
    """Stations of one FOGM: over replications, the typical fold needs no inflation and the margin is positive."""
    rng = np.random.default_rng(2026)
    nf, k = 200, 5
    f = np.linspace(0, 0.5 / DT, nf)
    S = FOGM(0.1, 4 * 3600.0).sampled_psd(f, DT)
    needed, margins, exceed = [], [], []
    for _ in range(20):
        env = _curves(rng, 50, nf, S)
        rows = np.stack([env[j::k].max(axis=0) for j in range(k)])
        for c in held_out_fits(rows, list("01234"), [10] * k, _fogm_fit(f), f, "station"):
            needed.append(c.inflation_needed_db)
            margins.append(np.median(c.margin_db))
            exceed.append(np.mean(c.margin_db < 0))
    assert np.median(needed) == 0.0
    assert np.mean(margins) > 0.0
    assert np.mean(exceed) <= 1 / k
    # and the fitted bound covers the truth: the training envelopes are upper limits
    assert max(needed) < 3.0


def test_held_out_envelopes_reduce_to_the_fleet_envelope_and_years_by_midpoint():
    from tropobound.io.residuals import validate_residuals
    from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=5, n_stations=5, days=30, storm_station=2)
    valid = validate_residuals(ds, "t", min_valid=10)
    spectra = batch_spectra(valid, SpectralParams(3 * 3600.0, 6 * 3600.0, confidence=0.9))
    t0 = valid["time"].values[0]
    ho = held_out_envelopes(spectra, t0)
    eq13 = ho["constraint_grid"].values == "eq13"
    np.testing.assert_array_equal(
        ho["held_out_envelope"].values.max(axis=(0, 1))[eq13], batch_envelope(spectra)["envelope"].values
    )
    assert np.all(ho["held_out_envelope"].values[..., ~eq13] == -np.inf)  # no unstable segment here
    # a fake one-year-on start puts every segment in record year -1 ... and the mid-point decides
    start = np.array(["2019-01-01T00", "2019-12-31T00", "2019-12-20T00"], dtype="datetime64[s]")
    end = np.array(["2019-02-01T00", "2020-01-10T00", "2020-01-04T00"], dtype="datetime64[s]")
    np.testing.assert_array_equal(record_years(start, end, np.datetime64("2019-01-01T00", "s")), [0, 1, 0])
    folds = station_folds([str(s) for s in ho["station"].values], 2, seed=0)
    f, by_station, by_year, counts, year_counts = fold_envelopes([ho], folds)
    np.testing.assert_array_equal(by_station.max(axis=0)[eq13], batch_envelope(spectra)["envelope"].values)
    assert counts.sum() == 5 and list(by_year) == [0] and year_counts == {0: 5}


def test_coverage_record_and_inflation_setting():
    f = np.linspace(0, 1e-3, 4)
    rows = np.array([[1.0, 2.0, 1.0, 0.5], [1.0, 1.0, 3.0, 0.5]])
    folds = held_out_fits(rows, ["a", "b"], [1, 1], lambda e: (None, e), f, "recording", "gyro_x")
    rec = coverage_record(folds, lambda m: None, {})
    # held out a: bound = b's row, exceeded at 2 Hz-index 1 by 10 log10(2); b: by 10 log10(3)
    assert rec["inflation_needed_db"] == pytest.approx(10 * np.log10(3))
    assert [r["bands_exceeding_bound_hz"] for r in rec["folds"]] == [[[f[1], f[1]]], [[f[2], f[2]]]]
    assert inflation_db("none", rec) == 0.0
    assert inflation_db("cross_validated", rec) == rec["inflation_needed_db"]
    assert inflation_db(1.5, rec) == 1.5
    for bad in (-1.0, True, "half", float("inf")):
        with pytest.raises(ConfigError, match="bound.inflation"):
            inflation_db(bad, rec)
    assert inflation_db("cross_validated", coverage_record([], lambda m: None, {})) == 0.0  # one station: no fold


def test_inflated_fits_keep_tau_and_raise_the_margin():
    from tropobound.noise.bound import fit_composite
    from tropobound.stages.fit import inflated

    f = np.linspace(0, 0.5 / DT, 100)
    env = FOGM(0.1, 3600.0).sampled_psd(f, DT) + 1e-3
    for kind in ("fogm", "fogm_white"):
        fit = fit_bound_model(env, f, DT, BOUND, kind)
        up = inflated(fit, 2.0, env, f, DT)
        assert up.tau == fit.tau and up.sigma == pytest.approx(fit.sigma * 10 ** (2 / 20), rel=1e-13)
        assert up.min_margin_db == pytest.approx(fit.min_margin_db + 2.0, abs=1e-9)
        np.testing.assert_allclose(up.model.sampled_psd(f, DT), 10**0.2 * fit.model.sampled_psd(f, DT), rtol=1e-13)
    comp = fit_composite(env[1:], f[1:], DT, [3600.0, 7200.0])
    c2 = comp.inflated(1.0, env[1:], f[1:], DT)
    assert c2.tau_g == comp.tau_g and c2.min_margin_db == pytest.approx(comp.min_margin_db + 1.0, abs=1e-9)
    np.testing.assert_allclose(c2.model.sampled_psd(f[1:], DT), 10**0.1 * comp.model.sampled_psd(f[1:], DT), rtol=1e-13)


def test_fleet_coverage_reads_summaries_from_files(tmp_path):
    from tropobound.io.files import write_netcdf
    from tropobound.io.residuals import validate_residuals
    from tropobound.stages.coverage import fleet_coverage
    from tropobound.stages.spectra import SpectralParams, batch_spectra
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=7, n_stations=8, days=20)
    valid = validate_residuals(ds, "t", min_valid=10)
    spectra = batch_spectra(valid, SpectralParams(3 * 3600.0, 6 * 3600.0))
    files = []
    for k, part in enumerate((spectra[:3], spectra[3:])):
        files.append(tmp_path / f"{k}.summary.nc")
        write_netcdf(held_out_envelopes(part, valid["time"].values[0]), files[-1])
    with xr.open_dataset(files[0]) as sm:
        f = sm["constraint_frequency"].values
    folds = fleet_coverage(files, {"folds": 4, "seed": 0, "by_year": True}, _fogm_fit(f))
    assert [c.split for c in folds] == ["station"] * 4 and sum(c.n_held_out for c in folds) == 8
    for c in folds:  # each fold's envelope is the maximum of its stations' PSDs
        with xr.open_dataset(files[0]) as a, xr.open_dataset(files[1]) as b:
            assert np.all(
                c.held_out
                <= np.maximum(
                    a["held_out_envelope"].max(("station", "record_year")),
                    b["held_out_envelope"].max(("station", "record_year")),
                ).values
            )


def test_leave_one_recording_out_per_channel():
    """IMU folds: one per recording and channel, on the bins every recording has; the exchangeability identity."""
    from tropobound.stages.coverage import recording_coverage

    rng = np.random.default_rng(3)
    f = np.geomspace(1e-3, 10, 40)
    specs = []
    for r in range(4):
        n = 40 - r  # a shorter record lacks the lowest bins
        up = rng.chisquare(4, size=(2, n)) / 4 * 1e-6
        specs.append(
            xr.Dataset(
                {"psd_upper": (("channel", "frequency"), up)},
                coords={"channel": ["gyro_x", "accel_x"], "frequency": f[40 - n :]},
                attrs={"recording": f"rec{r}"},
            )
        )
    folds = recording_coverage(specs, lambda e, ff: (None, e))
    assert [(c.channel, c.fold) for c in folds] == [(ch, f"rec{r}") for ch in ("gyro_x", "accel_x") for r in range(4)]
    assert all(c.frequency.size == 37 for c in folds)  # the common bins
    for ch in ("gyro_x", "accel_x"):
        exceed = np.array([c.held_out > c.training for c in folds if c.channel == ch])
        np.testing.assert_array_equal(exceed.sum(axis=0), 1)
