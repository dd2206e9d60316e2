"""Exports (tropobound.stages.export): the forms a filter reads bound the model at every frequency, load in the
tools' own keys, and pass the Kalman check; a missing or malformed model is a clear error."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
import yaml

from tropobound.config_types import section
from tropobound.errors import InputError
from tropobound.noise.models import FOGM, SpectralLine
from tropobound.noise.pairs import Pair, line_peak
from tropobound.stages.export import KALIBR_KEYS, VINS_KEYS, export_imu, troposphere_forms
from tropobound.stages.imu import composite_model
from tropobound.synthetic.imu import default_truth, synthetic_recording


def dense(f_low: float, dt: float) -> np.ndarray:
    """A grid far denser than the exports' and reaching 1,000 times below their lowest frequency."""
    return np.geomspace(f_low * 1e-3, 0.5 / dt, 300_000)


def assert_pairs_bound_the_channels(record: dict, env: xr.Dataset, exported: dict) -> None:
    """Every channel's bound (white + FOGM + walk + lines) lies on or under its kind's exported pair."""
    dt = record["sample_interval_s"]
    f_low = float(env["frequency"].values[env["frequency"].values > 0].min())
    for c, e in record["channels"].items():
        model = composite_model(e)
        peaks = [line_peak(x, dt) for x in getattr(model, "components", ()) if isinstance(x, SpectralLine)]
        f = np.concatenate([dense(f_low, dt), peaks])
        pair = exported["kinds"][e["kind"]]
        got = Pair(pair["noise_density"], pair["random_walk"]).model.sampled_psd(f, dt)
        assert np.all(got >= model.sampled_psd(f, dt)), c


@pytest.fixture(scope="module")
def synthetic_imu():
    """The synthetic default IMU, small: three recordings of 15 min at 125 Hz, fitted by the library."""
    import tropobound.imu

    recs = [synthetic_recording(f"synthetic_{k:02d}", 40 + k, 0.25, 125.0, default_truth()) for k in range(3)]
    b = tropobound.imu.fit(recs, config={"imu": {"bound": {"tau_grid": {"n": 12}}}})
    return b, {r.attrs["recording"]: r for r in recs}


def test_imu_exports_of_the_synthetic_default_bound_load_and_hold(synthetic_imu):
    b, recs = synthetic_imu
    res = export_imu(b.record, b.envelope, recs, section("export"))
    assert_pairs_bound_the_channels(b.record, b.envelope, res.record)
    kalibr = yaml.safe_load(res.kalibr)
    assert {k for pair in KALIBR_KEYS.values() for k in pair} | {"rostopic", "update_rate"} <= set(kalibr)
    assert kalibr["update_rate"] == pytest.approx(125.0)
    assert kalibr["gyroscope_noise_density"] == pytest.approx(res.record["kinds"]["gyro"]["noise_density"], rel=1e-6)
    vins = yaml.safe_load(res.vins)
    assert set(vins) == {k for pair in VINS_KEYS.values() for k in pair}
    assert vins["acc_w"] == pytest.approx(kalibr["accelerometer_random_walk"])
    # the strapdown check: every channel, the envelope and every recording, the export and the native model
    assert set(res.checks["source"]) == {"envelope", *recs} and set(res.checks["design"]) == {"native", "export"}
    assert res.record["holds"] and (res.checks["ratio"] <= 1 + 1e-9).all()
    assert res.record["kalman_check"]["native"]["holds"]
    # the discrete form kalibr uses: sd n / sqrt(dt) and K sqrt(dt)
    k = res.record["kinds"]["gyro"]
    assert k["discrete"]["white_sd"] == pytest.approx(k["noise_density"] * np.sqrt(125.0))
    assert set(res.frontier["kind"]) == {"gyro", "accel"} and (res.frontier["drift_sd"] > 0).all()


def test_noise_drawn_from_the_exported_pair_as_kalibr_would_has_the_stated_psd(synthetic_imu):
    """The exported gyro pair at the recordings' 125 Hz, drawn as kalibr discretises it (white sd n / sqrt(dt),
    walk steps of sd K sqrt(dt)): its Welch PSD (two-sided) is the level the file states, n^2 + K^2 g(f)."""
    from scipy.signal import welch

    from tropobound.noise.pairs import Pair

    b, recs = synthetic_imu
    k = export_imu(b.record, b.envelope, recs, section("export")).record["kinds"]["gyro"]
    dt = 1.0 / 125.0
    rng = np.random.default_rng(11)
    n = 2**20
    x = rng.normal(0, k["discrete"]["white_sd"], n) + np.cumsum(rng.normal(0, k["discrete"]["random_walk_sd"], n))
    f, one_sided = welch(x, fs=1 / dt, nperseg=4096, detrend="linear")
    keep = (f > 1.0) & (f < 0.45 / dt)
    ratio = one_sided[keep] / 2 / Pair(k["noise_density"], k["random_walk"]).model.sampled_psd(f[keep], dt)
    assert abs(np.median(ratio) - 1) < 0.03 and np.all(np.abs(ratio - 1) < 0.2)


def test_a_pair_below_the_bound_breaks_the_strapdown_check(synthetic_imu):
    """Not vacuous: halving the exported white density leaves the recordings' own noise unbounded somewhere."""
    from tropobound.noise.kalman import strapdown_example
    from tropobound.noise.pairs import Pair

    b, recs = synthetic_imu
    res = export_imu(b.record, b.envelope, recs, section("export"))
    c, e = next(iter(b.record["channels"].items()))
    k = res.record["kinds"][e["kind"]]
    dt = b.record["sample_interval_s"]
    low = Pair(k["noise_density"] / 4, k["random_walk"] / 4).model
    ex = strapdown_example(low, dt, fix_sd=np.sqrt(e["white_level"]))
    assert max(ex.actual_from_series(r["signal"].sel(channel=c).values) for r in recs.values()) > ex.predicted


def test_the_tropospheric_forms_bound_the_fogm_everywhere():
    """A FOGM of the SuomiNet 2015 size: the random walk and the white + random-walk pair lie on or above it."""
    dt = 300.0
    record = {"sample_interval_s": dt, "components": [{"kind": "fogm", "sigma": 0.092, "tau": 13.9 * 3600.0}]}
    f = np.linspace(0, 0.5 / dt, 2000)
    env = xr.Dataset({"envelope": ("frequency", 0.8 * FOGM(0.092, 13.9 * 3600.0).sampled_psd(f, dt))}, {"frequency": f})
    forms, frontier = troposphere_forms(record, env, section("bound.filter"))
    fogm = FOGM(0.092, 13.9 * 3600.0)
    for name, model in forms.models().items():
        g = dense(f[1], dt)
        assert np.all(model.sampled_psd(g, dt) >= fogm.sampled_psd(g, dt)), name
    assert (frontier["predicted_sd_m"] > 0).all() and "predicted_sd_m" in frontier


def test_a_missing_or_malformed_model_is_a_clear_error(tmp_path):
    import tropobound
    from tropobound.cli import main

    with pytest.raises(InputError, match="no model record"):
        tropobound.export(tmp_path)
    (tmp_path / "results/model").mkdir(parents=True)
    (tmp_path / "results/model/fit.json").write_text(json.dumps({"model": "fogm"}))
    with pytest.raises(InputError, match=r"fit.json: not a ModelRecord"):
        tropobound.export(tmp_path)
    (tmp_path / "results/model/fit.json").write_text("{not json")
    assert main(["export", "--format", "rtklib", str(tmp_path)]) == 1
    assert main(["export", "--format", "kalibr", str(tmp_path)]) == 1  # no IMU model


def test_the_tropospheric_check_a_chunk_of_stations_at_a_time_is_verify_fleets(monkeypatch):
    """Read one station at a time, each chunk once for all forms, the check is verify_fleet's on the whole fleet;
    a pair whose white part has no power is checked once, as the walk it is."""
    import tropobound
    from tropobound.api import fleet_spectra, residual_dataset
    from tropobound.noise.models import RandomWalk, SumModel, WhiteNoise
    from tropobound.stages import export as stage
    from tropobound.stages.verify import verify_fleet
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=3, n_stations=3, days=28, storm_station=None)
    config = {"window": {"T1_s": 21600, "T2_s": 43200}}
    b = tropobound.fit_bound(ds, config=config)
    residuals, _ = fleet_spectra(residual_dataset(ds), section("", tropobound.settings(config)))
    dt = float(residuals.attrs["sample_interval_s"])
    K = float(np.sqrt(2 * b.fit.sigma**2 / b.fit.tau)) * 1.05
    forms = {"random_walk": RandomWalk(K), "white_random_walk": SumModel((WhiteNoise(0.0), RandomWalk(K)))}
    monkeypatch.setattr(stage, "CHECK_STATIONS", 1)
    checks, table = stage.troposphere_check(residuals, b.segments, b.envelope, forms, dt)
    _, whole = verify_fleet(residuals, b.segments, b.envelope, RandomWalk(K), dt)
    for name in forms:
        assert checks[name] == {k: whole[k] for k in checks[name]}, name
    assert set(table["form"]) == set(forms)
