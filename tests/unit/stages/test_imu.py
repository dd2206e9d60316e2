"""Inertial sensors (Section 5.2): readers, periodogram PSDs, Allan variance, the white + FOGM + RW bound."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import SHARED, dataset_file, requires_dataset, requires_shared
from tropobound.errors import BoundViolation, InputError
from tropobound.io.imu import read_imu, read_imu_rda
from tropobound.noise.allan import (
    FLICKER_FLOOR,
    allan_deviation,
    allan_parameters,
    avar_fogm,
    avar_from_psd,
    model_avar,
    spec_model,
)
from tropobound.noise.bound import check_bound, composite_columns, composite_lp, fit_composite
from tropobound.noise.models import FOGM, Flicker, RandomWalk, SumModel, WhiteNoise
from tropobound.spectral.psd import log_bins, periodogram_psd, welch_psd
from tropobound.stages.imu import ImuSpectraParams, channel_envelope, fit_channels, imu_model_record, spec_for, spectra
from tropobound.synthetic.imu import synthetic_recording, truth_psd
from tropobound.units import DEG, G0, to_si

ADIS = dataset_file("adis16405-calgary", "")
SMAC = SHARED / "data" / "imu_allan_reference_smac" / "allan_reference.csv"
TRUTH = {
    "gyro_x": {
        "kind": "gyro",
        "N": 0.15 * DEG / 60,
        "B": 0.5 * DEG / 3600 / FLICKER_FLOOR,
        "K": 0.05 * DEG / 3600 / 60,
        "bias_sd": 5 * DEG / 3600,
    },
    "accel_x": {
        "kind": "accel",
        "N": 0.06 / 60,
        "B": 0.05e-3 * G0 / FLICKER_FLOOR,
        "K": 2e-4 / 60,
        "bias_sd": 0.75e-3 * G0,
    },
}


# --- Allan variance ------------------------------------------------------------------------------------------


@requires_shared("data", "imu_allan_reference_smac", "allan_reference.csv")
@requires_dataset("adis16405-calgary")
def test_allan_deviation_matches_the_published_adis_curve():
    """adis_16405_imu1 against SMAC-Group avar's adis_av (the same data): 6 significant digits, all channels."""
    ref = pd.read_csv(SMAC)
    ref = ref[ref["dataset"] == "adis_av"]
    rec = read_imu_rda(ADIS / "adis_16405_imu1.rda", units={"gyro": "deg/s", "accel": "g"})
    assert rec.sizes["time"] == 1_000_000 and list(rec["source_units"].values[:1]) == ["deg/s"]
    for ch in rec["channel"].values:
        r = ref[ref["channel"] == ch]
        x = rec["signal"].sel(channel=ch).values / to_si(str(rec["source_units"].sel(channel=ch).values), "")[1]
        taus, adev, _, _ = allan_deviation(x, 100.0, r["tau_s"].to_numpy())
        np.testing.assert_allclose(taus, r["tau_s"], rtol=1e-12)
        np.testing.assert_allclose(adev, r["adev"], rtol=5e-6, err_msg=str(ch))  # 6 significant digits
    gx = ref[(ref["channel"] == "Gyro. X")]["avar"].to_numpy()[:3]
    np.testing.assert_allclose(gx, [0.066291, 0.037163, 0.019470], atol=5e-7)  # SOURCE.md's check values


def test_allan_closed_forms_equal_the_ieee952_integral_of_the_psd():
    T = np.array([0.01, 0.3, 1.0, 10.0, 300.0])
    for m in (WhiteNoise(3e-6), RandomWalk(2e-4), Flicker(7e-4), FOGM(1e-3, 20.0)):
        np.testing.assert_allclose(avar_from_psd(m.psd, T), model_avar(m, T), rtol=2e-4, err_msg=type(m).__name__)
    s = SumModel((WhiteNoise(3e-6), FOGM(1e-3, 20.0), RandomWalk(2e-4)))
    np.testing.assert_allclose(avar_from_psd(s.psd, T), model_avar(s, T), rtol=2e-4)
    # the small-ratio series of the FOGM formula continues the exact one (written with expm1)
    for r in (0.9e-3, 0.999e-3, 1.001e-3, 2e-3):
        exact = 2 / r * (1 - (-4 * np.expm1(-r) + np.expm1(-2 * r)) / (2 * r))
        assert avar_fogm(1.0, 1.0, r) == pytest.approx(exact, rel=1e-6)
    assert avar_fogm(1.0, 1.0, 1e-4) == pytest.approx(2 * 1e-4 / 3, rel=1e-3)  # 2 sigma**2 T / (3 tau)


@settings(max_examples=30, deadline=None)
@given(N=st.floats(1e-6, 1e-1), K=st.floats(1e-8, 1e-2), B=st.floats(1e-7, 1e-2))
def test_allan_parameters_round_trip_each_term(N, K, B):
    """N, K, B -> PSD -> Allan curve -> N, K, B, each read where the textbook reads it."""
    T = np.geomspace(1e-3, 1e5, 81)
    assert allan_parameters(T, np.sqrt(model_avar(WhiteNoise(N**2), T)))["N"] == pytest.approx(N, rel=1e-12)
    assert allan_parameters(T, np.sqrt(model_avar(RandomWalk(K), T)))["K"] == pytest.approx(K, rel=1e-12)
    assert allan_parameters(T, np.sqrt(model_avar(Flicker(B), T)))["B"] == pytest.approx(B, rel=1e-12)


def test_datasheet_figures_become_the_psd_they_describe():
    g = spec_model("gyro", 0.15, 0.5)  # STIM300: 0.15 deg/sqrt(h), 0.5 deg/h
    white, flick = g.components
    assert np.sqrt(white.level) / DEG * 60 == pytest.approx(0.15)
    assert np.sqrt(model_avar(flick, 100.0)) / DEG * 3600 == pytest.approx(0.5)  # the floor is the spec figure
    a = spec_model("accel", 0.06, 0.05)
    assert np.sqrt(a.components[0].level) * 60 == pytest.approx(0.06)
    assert np.sqrt(model_avar(a.components[1], 100.0)) / G0 * 1e3 == pytest.approx(0.05)
    assert spec_for("ADIS16405", "gyro").components[0].level == pytest.approx((2.0 * DEG / 60) ** 2)


def test_allan_deviation_of_white_noise_is_n_over_root_tau(rng):
    level, rate = 4e-6, 100.0
    x = rng.standard_normal(400_000) * np.sqrt(level * rate)
    taus, adev, err, n = allan_deviation(x, rate)
    good = n > 100
    z = (adev[good] - np.sqrt(level / taus[good])) / np.sqrt(level / taus[good])
    assert np.all(np.abs(z) < 5 * np.sqrt(taus[good] * rate / n[good]) + 0.01)


# --- PSD estimates -------------------------------------------------------------------------------------------


def test_welch_and_periodogram_are_two_sided_and_keep_parseval(rng):
    dt = 0.01
    x = rng.standard_normal(2**16) * 0.3
    for f, S in (welch_psd(x, dt, 8), periodogram_psd(x, dt, window="boxcar")):
        df = f[1] - f[0]
        two_sided_integral = S[0] * df + 2 * np.sum(S[1:-1]) * df + S[-1] * df
        assert two_sided_integral == pytest.approx(np.var(x), rel=0.03)
        assert np.mean(S[1:-1]) == pytest.approx(0.09 * dt, rel=0.03)  # white two-sided level sigma**2 dt


@pytest.mark.parametrize("method", ["welch", "periodogram"])
def test_periodogram_estimates_are_unbiased_on_average(method):
    """White + random walk + flicker of known PSD: the mean estimate over 24 records is the truth."""
    params = ImuSpectraParams(method=method, segments=4, bins_per_decade=8, confidence=0.95)
    dt = 1 / 125
    ratios, uppers, ords = [], [], None
    for k in range(24):
        rec = synthetic_recording("r", 1000 + k, 0.25, 125.0, TRUTH)
        sp = spectra(rec, params)
        f = sp["frequency"].values
        ords = sp["n_ordinates"].values
        truth = np.stack([truth_psd(TRUTH[c], f, dt) for c in TRUTH])
        ratios.append(sp["psd"].sel(channel=list(TRUTH)).values / truth)
        uppers.append(sp["psd_upper"].sel(channel=list(TRUTH)).values / truth)
    mean = np.mean(ratios, axis=0)
    # the 0.95 upper confidence limit is below the truth about 5 % of the time (within the sampling error of
    # 24 records x 2 channels x the bins; leakage of the steep low end makes it a little more often there)
    below = np.mean(np.array(uppers)[:, :, 2:] < 1)
    assert below < 0.1, below
    # every bin but the two lowest (leakage of the walk below the record's resolution) within 4 standard errors
    dof = 2 * ords * (2 * params.segments - 1 if method == "welch" else 1) * 24 / 2  # conservative (overlap)
    tol = 4 / np.sqrt(dof) + 0.02
    assert np.all(np.abs(mean[:, 2:] - 1) < tol[2:]), (mean, tol)


def test_log_bins_average_constant_and_keep_counts():
    f = np.linspace(0, 50, 5001)
    fb, Sb, n = log_bins(f, np.stack([np.full(f.size, 2.0), f]), per_decade=5)
    assert n.sum() == 5000 and np.all(np.diff(fb) > 0)
    np.testing.assert_allclose(Sb[0], 2.0)
    np.testing.assert_allclose(Sb[1], fb)  # a linear PSD averages to its value at the mean frequency


def test_turn_on_bias_is_reported_and_removed():
    rec = synthetic_recording("r", 5, 0.25, 125.0, TRUTH)
    x = rec["signal"].values
    sp = spectra(rec)
    np.testing.assert_allclose(sp["turn_on_bias"].values, x.mean(axis=0))
    shifted = rec.copy(deep=True)
    shifted["signal"] = rec["signal"] + 1.0  # a 1 rad/s, 1 m/s2 turn-on bias changes nothing else
    sp2 = spectra(shifted)
    np.testing.assert_allclose(sp2["turn_on_bias"].values, x.mean(axis=0) + 1.0)
    np.testing.assert_allclose(sp2["psd"].values, sp["psd"].values, rtol=1e-6)
    np.testing.assert_allclose(sp2["adev"].values, sp["adev"].values, rtol=1e-6)


def test_spectra_equal_their_peers_and_say_where_each_bin_sits():
    """The stage's estimates against the libraries of the field, recomputed here: the overlapping Allan
    deviation is allantools' ``oadev`` of the bias-removed channel, the PSD is scipy.signal.welch's (one-sided
    density halved: two-sided) averaged in log bins, and each bin sits at the mean frequency of its
    ordinates, as its coordinate says."""
    import allantools
    import scipy.fft as sfft
    from scipy import signal

    rec = synthetic_recording("peer", 9, 0.2, 125.0, TRUTH)
    params = ImuSpectraParams()
    sp = spectra(rec, params)
    assert sp["frequency"].attrs["long_name"] == "mean frequency of the PSD ordinates averaged in the bin"
    for j in range(sp.sizes["channel"]):
        y = rec["signal"].values[:, j] - rec["signal"].values[:, j].mean()
        tau, adev, _err, _n = allantools.oadev(y, rate=125.0, data_type="freq", taus=sp["tau"].values)
        np.testing.assert_allclose(sp["adev"].values[j], adev, rtol=1e-12)
        np.testing.assert_allclose(sp["tau"].values, tau)
        nper = sfft.prev_fast_len(y.size // params.segments, real=True)
        f, S1 = signal.welch(y, fs=125.0, window="hann", nperseg=nper, noverlap=nper // 2)
        S2 = S1.copy()
        S2[1 : -1 if nper % 2 == 0 else None] /= 2  # 0 Hz and Nyquist were not doubled
        edges = np.geomspace(f[1], f[-1], int(np.ceil(np.log10(f[-1] / f[1]) * params.bins_per_decade)) + 1)
        idx = np.clip(np.searchsorted(edges, f[1:], side="right") - 1, 0, edges.size - 2)
        members = [np.flatnonzero(idx == b) for b in range(edges.size - 1)]
        members = [m for m in members if m.size]
        np.testing.assert_allclose(sp["frequency"].values, [f[1:][m].mean() for m in members], rtol=1e-12)
        np.testing.assert_allclose(sp["psd"].values[j], [S2[1:][m].mean() for m in members], rtol=1e-9)


# --- the composite bound -------------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), tau=st.floats(0.5, 5e3))
def test_composite_lp_bounds_every_envelope_and_is_tight(seed, tau):
    """For any envelope: the LP solution lies on or above it everywhere, and touches it (no slack)."""
    r = np.random.default_rng(seed)
    dt = 0.008
    f = np.geomspace(1e-4, 62.5, 60)
    truth = SumModel(
        (WhiteNoise(10 ** r.uniform(-10, -4)), Flicker(10 ** r.uniform(-6, -2)), RandomWalk(10 ** r.uniform(-8, -3)))
    ).sampled_psd(f, dt)
    env = truth * r.lognormal(0, 0.5, f.size)
    x, obj = composite_lp(env, f, dt, tau)
    S = composite_columns(f, dt, tau) @ x
    assert np.all(S >= env) and obj >= 1
    assert np.min(S / env) < 1 + 1e-6  # a smaller multiple of it would break the bound


def test_fitted_composite_bounds_the_recordings_and_the_truth():
    """Five synthetic recordings: the bound is above every estimate (checked) and above the true PSD."""
    specs = [spectra(synthetic_recording(f"r{k}", 40 + k, 1.0, 125.0, TRUTH)) for k in range(5)]
    env = channel_envelope(specs)
    fits = fit_channels(env, np.geomspace(0.1, 1e5, 30))
    f, dt = env["frequency"].values, env.attrs["sample_interval_s"]
    for c, fit in fits.items():
        S = fit.model.sampled_psd(f, dt)
        for s in specs:
            check_bound(S, s["psd"].sel(channel=c).values, f)
        truth = truth_psd(TRUTH[c], f, dt)
        assert np.all(S >= truth), (c, np.min(S / truth))
        assert S[-1] / truth[-1] < 2  # and not far above it where the data are best (thousands of ordinates)
        assert fit.min_margin_db >= 0 and len(fit.feasible) == 30
        # every exported feasible point bounds the envelope too
        for row in fit.feasible:
            m = SumModel((WhiteNoise(row["level"]), FOGM(row["sigma_g"], row["tau_g_s"]), RandomWalk(row["K"])))
            assert np.all(m.sampled_psd(f, dt) >= env["envelope"].sel(channel=c).values)


def test_check_bound_fails_loudly_when_broken():
    f = np.geomspace(1e-3, 50, 40)
    env = WhiteNoise(1e-6).psd(f) + RandomWalk(1e-4).sampled_psd(f, 0.01)
    fit = fit_composite(env, f, 0.01, np.geomspace(1, 100, 5))
    with pytest.raises(BoundViolation, match="below the envelope"):
        check_bound(fit.model.sampled_psd(f, 0.01) * 0.999, env, f)


def test_discrete_state_space_reproduces_the_sampled_psd():
    from tropobound.noise.bound import CompositeFit

    dt = 0.008
    fit = CompositeFit(2e-9, 3e-5, 40.0, 1e-7, 1.0, 0.0, 0.0, np.zeros(0))
    d = fit.discrete(dt)
    f = np.geomspace(1e-4, 1 / (2 * dt), 50)
    z = np.exp(-2j * np.pi * f * dt)
    (phi, _), (_, one) = d["Phi"]
    assert one == 1.0
    walk = 4 * np.sin(np.pi * f * dt) ** 2  # |1 - z|**2 without the cancellation
    S = dt * (d["Q"][0][0] / np.abs(1 - phi * z) ** 2 + d["Q"][1][1] / walk + d["R"])
    np.testing.assert_allclose(S, fit.model.sampled_psd(f, dt), rtol=1e-9)


# --- readers -------------------------------------------------------------------------------------------------


def test_netcdf_and_csv_recordings_read_to_si(tmp_path):
    rec = synthetic_recording("r", 1, 0.05, 100.0, TRUTH)
    deg = rec.copy(deep=True)
    deg["signal"] = rec["signal"] / xr.DataArray([DEG, G0], dims="channel")
    out = deg.rename({"signal": "imu"}).assign_coords(units=("channel", ["deg/s", "g"]))
    out.to_netcdf(tmp_path / "rec.nc")
    back = read_imu(tmp_path / "rec.nc")
    np.testing.assert_allclose(back["signal"].values, rec["signal"].values, rtol=1e-12)
    assert list(back["units"].values) == ["rad/s", "m/s2"] and list(back["source_units"].values) == ["deg/s", "g"]
    t = np.arange(rec.sizes["time"]) / 100.0
    pd.DataFrame(
        {"time [s]": t, "gyro_x [deg/s]": deg["signal"].values[:, 0], "accel_x (mg)": deg["signal"].values[:, 1] * 1e3}
    ).to_csv(tmp_path / "rec.csv", index=False)
    c = read_imu(tmp_path / "rec.csv")
    np.testing.assert_allclose(c["signal"].values, rec["signal"].values, rtol=1e-9)
    assert list(c["source_units"].values) == ["deg/s", "mg"]


@pytest.mark.parametrize(
    "problem,match",
    [
        ("no_units", "channel 'gyro_x' has no units"),
        ("bad_units", "unknown units 'furlong'"),
        ("duplicate", "duplicate time stamps"),
        ("irregular", "irregular time steps"),
        ("short", "only 100 samples"),
        ("nan", "non-finite samples in channel"),
    ],
)
def test_bad_recordings_are_named_and_explained(tmp_path, problem, match):
    n = 100 if problem == "short" else 5000
    t = np.arange(n) * 0.01
    x = np.random.default_rng(0).standard_normal(n)
    head = "gyro_x" if problem == "no_units" else ("gyro_x [furlong]" if problem == "bad_units" else "gyro_x [deg/s]")
    if problem == "duplicate":
        t[10] = t[9]
    if problem == "irregular":
        t[2000:] += 0.005
    if problem == "nan":
        x[7] = np.nan
    p = tmp_path / f"{problem}.csv"
    pd.DataFrame({"time": t, head: x}).to_csv(p, index=False)
    with pytest.raises(InputError, match=match) as e:
        read_imu(p)
    assert str(p) in str(e.value)


def test_unreadable_and_unknown_files(tmp_path):
    (tmp_path / "x.nc").write_bytes(b"junk" * 10)
    with pytest.raises(InputError, match="cannot be read as netCDF"):
        read_imu(tmp_path / "x.nc")
    (tmp_path / "x.dat").write_text("1")
    with pytest.raises(InputError, match="unknown recording format"):
        read_imu(tmp_path / "x.dat")


@requires_dataset("adis16405-calgary")
def test_rda_recording_units_and_rate():
    rec = read_imu(ADIS / "adis_16405_imu2.rda")
    assert rec.sizes == {"time": 1_000_000, "channel": 6}
    step = np.diff(rec["time"].values[:2])[0].astype("timedelta64[ns]").astype(int)
    assert step == 10_000_000  # 100 Hz
    assert list(rec["kind"].values) == ["gyro"] * 3 + ["accel"] * 3
    assert list(rec["source_units"].values) == ["deg/s"] * 3 + ["g"] * 3
    # accel Z reads about -1 g, now in m/s2
    assert rec["signal"].sel(channel="Accel. Z").mean() == pytest.approx(-1.016 * G0, rel=0.01)


def test_model_json_records_the_bound_and_the_datasheet(tmp_path):
    specs = [spectra(synthetic_recording(f"r{k}", k, 0.5, 125.0, TRUTH)) for k in range(3)]
    env = channel_envelope(specs)
    fits = fit_channels(env, np.geomspace(0.1, 1e4, 10))
    m = imu_model_record(fits, env, specs, "STIM300 (10 g accel)", {"test": True})
    json.dumps(m)
    e = m["channels"]["gyro_x"]
    assert e["N0"] == pytest.approx(2 * e["white_level"]) and e["discrete"]["R"] == pytest.approx(
        e["white_level"] * 125.0
    )
    assert len(e["turn_on_bias"]) == 3 and e["bias_repeatability"] > 0
    assert e["datasheet_units"]["arw_deg_per_sqrt_h"] == pytest.approx(np.sqrt(e["white_level"]) / DEG * 60)
    assert 0 <= e["datasheet_below_envelope_fraction"] <= 1


def test_imu_tables_give_each_channel_its_own_units_and_no_empty_cells():
    from tropobound.report.tables import imu_tables

    specs = [spectra(synthetic_recording(f"r{k}", k, 0.5, 125.0, TRUTH)) for k in range(3)]
    env = channel_envelope(specs)
    m = imu_model_record(fit_channels(env, np.geomspace(0.1, 1e4, 10)), env, specs, "STIM300 (10 g accel)", {})
    m["warnings"] = ["first <b>", "second"]
    tables = dict(imu_tables(m))
    head = tables["The IMU model"].set_index("quantity")["value"]
    assert head["warning 1"] == "first <b>" and head["warning 2"] == "second"  # one row each; escaped by the page
    per = tables["Bound per channel (SI units; N0 is Table 1's)"].set_index("channel")
    assert per.loc["gyro_x", "FOGM sigma_G"].endswith(" rad/s") and per.loc["accel_x", "FOGM sigma_G"].endswith(" m/s²")
    assert per.loc["accel_x", "random walk K"].endswith(" m/s²/√s")
    ds = tables["In datasheet units, against the datasheet"].set_index("channel")
    arw = m["channels"]["gyro_x"]["datasheet_units"]["arw_deg_per_sqrt_h"]
    assert ds.loc["gyro_x", "white noise (ARW / VRW)"] == f"{arw:.4g} deg/√h"
    assert ds.loc["accel_x", "white noise (ARW / VRW)"].endswith(" m/s/√h")
    assert ds.loc["accel_x", "FOGM sigma_G"].endswith(" mg") and ds.loc["gyro_x", "FOGM sigma_G"].endswith(" deg/h")
    for df in tables.values():
        cells = df.astype(str).to_numpy().ravel()
        assert not any(c in ("nan", "NaN", "None") for c in cells)
        assert not any("_per_" in str(c) for c in df.columns)


def test_ranked_tables_say_how_many_rows_they_show():
    from tropobound.report.tables import ranked_title, unranked_title

    assert ranked_title("Stations by bias", 100, 15) == (
        "Stations by bias (the first 15 of 100; every row in the HTML report and its csv)"
    )
    assert ranked_title("Stations by bias", 100) == "Stations by bias (all 100)"
    assert ranked_title("Stations by bias", 7, 15) == "Stations by bias (all 7)"
    for t in (ranked_title("Faults (excluded)", 100, 15), ranked_title("Faults (excluded)", 3)):
        assert unranked_title(t) == "Faults (excluded)"  # the anchor stays the same whatever the count


def _default_recording(hours=0.05):
    from tropobound.synthetic.imu import default_truth, synthetic_recording

    return synthetic_recording("unit0", 1, hours, 125.0, default_truth())


@pytest.mark.parametrize(
    ("scale", "guess"),
    [(np.pi / 180, "rad/s labelled deg/s"), (180 / np.pi, "deg/s labelled rad/s")],
)
def test_gyros_mislabelled_by_the_radian_are_refused_against_the_datasheet(scale, guess):
    """Issue 30: rad/s under a deg/s header gave a white-noise bound 57 times too small (unsafe), and the reverse."""
    from tropobound.stages.imu import check_noise_levels

    rec = _default_recording()
    gyro = rec["kind"].values == "gyro"
    rec["signal"].values[:, gyro] *= scale
    sp = spectra(rec, ImuSpectraParams(segments=4))
    with pytest.raises(InputError, match=rf"channel gyro_x: white noise .* STIM300 .*{guess}.*imu.channel_units"):
        check_noise_levels([sp], "STIM300 (10 g accel)")
    check_noise_levels([spectra(_default_recording(), ImuSpectraParams(segments=4))], "STIM300 (10 g accel)")
    check_noise_levels([sp], None)  # no datasheet named: nothing to check against


def test_accelerometers_in_the_wrong_unit_of_gravity_and_a_time_in_ms_are_refused():
    from tropobound.io.imu import ImuLimits, validate_recording

    rec = _default_recording()
    validate_recording(rec)  # at rest, level: accel z reads 1 g
    for scale, says in ((G0, r"reads 9.81 g.*m/s2 labelled g"), (1 / G0, r"reads 0.102 g.*g labelled m/s2")):
        bad = rec.copy(deep=True)
        bad["signal"].values[:, bad["kind"].values == "accel"] *= scale
        with pytest.raises(InputError, match=says):
            validate_recording(bad, limits=ImuLimits(max_accel_m_s2=1e4))
    slow = rec.assign_coords(time=rec["time"].values[0] + (rec["time"].values - rec["time"].values[0]) * 1000)
    with pytest.raises(
        InputError, match=r"sample interval 8 s is above imu.limits.max_interval_s = 1 s.*ms labelled s"
    ):
        validate_recording(slow)
