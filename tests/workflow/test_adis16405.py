"""The four real ADIS16405 recordings (.rda, deg/s and g) through `snakemake imu`, run once: the record, the
exports, and the bound's tightness and line tolerance, checked on what the run wrote."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from conftest import assert_imu_exports, assert_records_valid, requires_dataset, snakemake_command
from tropobound.config_types import section
from tropobound.noise.allan import avar_white, model_avar
from tropobound.stages.imu import find_lines, fit_imu

pytestmark = [pytest.mark.xdist_group("adis16405"), requires_dataset("adis16405-calgary")]  # one worker runs it


@pytest.fixture(scope="module")
def adis_run(tmp_path_factory) -> Path:
    """`snakemake imu` on the data set's four recordings against the ADIS16405 datasheet (the imu defaults)."""
    d = tmp_path_factory.mktemp("adis")
    config = "imu: {recordings: ['dataset:adis16405-calgary/*.rda'], datasheet: ADIS16405}\n"
    (d / "adis.yaml").write_text(config)
    res = subprocess.run(
        snakemake_command(d, "imu", "--configfile", str(d / "adis.yaml")), capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return d


def _spectra(run: Path) -> list[xr.Dataset]:
    """The run's per-recording spectra (rule imu_spectra), as rule imu_model reads them."""
    return [xr.load_dataset(p, engine="netcdf4") for p in sorted((run / "results/imu/spectra").glob("*.nc"))]


def test_adis16405_recordings_end_to_end(adis_run):
    """The record of the four recordings; the datasheet does not bound the data; the exports bound and hold."""
    assert_records_valid(adis_run)
    model = json.loads((adis_run / "results/imu/model.json").read_text())
    assert model["n_recordings"] == 4 and model["sample_interval_s"] == pytest.approx(0.01)
    assert len(model["channels"]) == 6
    for c, e in model["channels"].items():
        assert e["min_margin_db"] >= 0
        assert e["datasheet_below_envelope_fraction"] > 0, c  # the datasheet is an average model, not a bound
    gx = model["channels"]["Gyro. X"]["datasheet_units"]["arw_deg_per_sqrt_h"]
    assert 2.0 < gx < 4.0  # the recordings' ARW is 2.3 to 2.8 deg/sqrt(h) (SOURCE.md); the bound is above
    assert_imu_exports(adis_run)


def test_the_adis16405_bound_is_tight_at_1_s_and_above_every_measurement(adis_run):
    """Issue 29 on the four real recordings, with fixed lines (``line_tolerance: 0``, the library's fit of the run's
    spectra): Gyro Z's white level within 1.3x the measured angle random walk, each accelerometer's bound at 1 s
    within 1.5x the measured Allan deviation, and every bound on or above every recording's Allan deviation and
    Welch upper limit (lines and the spread-shaped lift). The default tolerance's price: the next test."""
    specs = _spectra(adis_run)
    res = fit_imu(specs, section("imu", {"datasheet": "ADIS16405", "bound": {"line_tolerance": 0.0}}), {})
    T = specs[0]["tau"].values
    at_1s = lambda y: float(np.exp(np.interp(0.0, np.log(T), np.log(y))))  # noqa: E731
    dt = res.envelope.attrs["sample_interval_s"]
    for c, fit in res.fits.items():
        measured = np.max([s["adev"].sel(channel=c).values for s in specs], axis=0)
        bound = np.sqrt(model_avar(fit.model, T))
        assert np.all(bound >= measured), c
        for s in specs:
            f = s["frequency"].values
            assert np.all(fit.model.sampled_psd(f, dt) >= s["psd_upper"].sel(channel=c).values * (1 - 1e-9)), c
        if c == "Gyro. Z":
            assert np.sqrt(avar_white(fit.level, 1.0)) <= 1.3 * at_1s(measured)
        if c.startswith("Accel"):
            assert at_1s(bound) <= 1.5 * at_1s(measured), (c, at_1s(bound) / at_1s(measured))


def test_the_adis16405_bound_covers_each_recordings_line_moved_by_its_tolerance(adis_run):
    """The run's bound (the defaults: ``imu.bound.line_tolerance`` 0.25): for every recording and channel with a line
    term, the line's bin moved to each neighbouring bin inside the tolerance band, at the level its power has there
    (power over bin width), lies under the bound; the record states the tolerance and its price against fixed
    lines."""
    model = json.loads((adis_run / "results/imu/model.json").read_text())
    env = xr.load_dataset(adis_run / "results/imu/envelope.nc")
    specs = _spectra(adis_run)
    f = env["frequency"].values
    mid = np.sqrt(f[1:] * f[:-1])
    width = np.r_[mid, f[-1] ** 2 / mid[-1]] - np.r_[f[0] ** 2 / mid[0], mid]
    moved = 0
    for c, entry in model["channels"].items():
        cov = entry["coverage"]
        if not entry["lines"]:
            continue
        assert cov["line_tolerance"] >= 0.25 and cov["line_tolerance_price"]["variance_ratio"] > 0
        bound = env["bound"].sel(channel=c).values
        for s in specs:
            up = s["psd_upper"].sel(channel=c, frequency=f).values
            for f0, _ in find_lines(env["envelope"].sel(channel=c).values, f)[:3]:
                k = int(np.argmin(np.abs(f - f0)))
                for j in (k - 1, k + 1):
                    if abs(f[j] / f[k] - 1) <= 0.25 + (width[k] + width[j]) / (2 * f[k]):
                        assert bound[j] >= up[k] * width[k] / width[j] * (1 - 1e-9), (c, s.attrs["recording"], f[j])
                        moved += 1
    assert moved >= 12  # lines on gyro z and the three accelerometers, four recordings, both neighbours
