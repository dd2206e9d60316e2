import numpy as np

from tropobound.spectral.psd import frequency_grid
from tropobound.synthetic.fleet import generate_fleet, true_max_psd


def test_deterministic_and_contract():
    a, ta = generate_fleet(seed=5, n_stations=12, days=40)
    b, tb = generate_fleet(seed=5, n_stations=12, days=40)
    np.testing.assert_array_equal(a["residual"].values, b["residual"].values)
    assert ta == tb
    assert a["residual"].dims == ("station", "time") and a["residual"].attrs["units"] == "m"
    for c in ("lat", "lon", "height"):
        assert a[c].dims == ("station",)


def test_generating_parameters_are_in_range_and_honoured():
    ds, truth = generate_fleet(seed=2018, n_stations=30)
    x = ds["residual"].values
    for s, t in enumerate(truth):
        assert 0.02 <= t.sigma_m <= 0.06 and 3 * 3600 <= t.tau_s <= 24 * 3600
        assert 0.002 <= t.white_sigma_m <= 0.005
        missing = np.isnan(x[s]).mean()
        assert missing >= t.gap_fraction * 0.8
        if t.storm is None and t.seasonal_amplitude == 0:
            # a stationary station's std is its sigma (FOGM + white) within sampling error
            sd = np.nanstd(x[s])
            want = np.hypot(t.sigma_m, t.white_sigma_m)
            assert abs(sd / want - 1) < 4 * np.sqrt(t.tau_s / (365 * 86400))
    assert any(t.seasonal_amplitude > 0 for t in truth)
    storm = [t for t in truth if t.storm]
    assert len(storm) == 1 and storm[0].station == "S007" and storm[0].storm["step_m"] == 0.10
    f = frequency_grid(432, 300.0)
    assert np.all(true_max_psd(truth[0], f, 300.0) > 0)


def test_fleet_written_chunk_by_chunk_is_the_fleet_in_memory(tmp_path):
    """write_fleet (the workflow's generator, memory of one chunk) draws exactly generate_fleet's numbers."""
    import xarray as xr

    from tropobound.synthetic.fleet import generate_fleet, write_fleet

    ds, truth = generate_fleet(seed=5, n_stations=12, days=20)
    written = write_fleet(tmp_path / "fleet.nc", chunk_stations=5, seed=5, n_stations=12, days=20)
    back = xr.open_dataset(tmp_path / "fleet.nc")
    assert written == truth and list(back["station"].values) == list(ds["station"].values)
    for v in ("residual", "time", "lat", "lon", "height"):
        np.testing.assert_array_equal(back[v].values, ds[v].values)
    assert back["residual"].encoding["chunksizes"] == (1, ds.sizes["time"])
    assert back.attrs["featureType"] == "timeSeries" and back["station"].attrs["cf_role"] == "timeseries_id"


def test_the_generated_fleet_is_the_same_bytes_every_time(tmp_path):
    """The workflow's generated fleet is a function of its arguments: written twice, a second apart, its bytes
    and so the model's input SHA-256 are the same (its CF history carries no time), on a cluster as locally."""
    import time

    from tropobound.stages.provenance import file_sha256
    from tropobound.synthetic.fleet import write_fleet

    write_fleet(tmp_path / "a.nc", seed=5, n_stations=6, days=10)
    time.sleep(1.1)
    write_fleet(tmp_path / "b.nc", seed=5, n_stations=6, days=10)
    assert file_sha256(tmp_path / "a.nc") == file_sha256(tmp_path / "b.nc")
    write_fleet(tmp_path / "c.nc", seed=6, n_stations=6, days=10)
    assert file_sha256(tmp_path / "c.nc") != file_sha256(tmp_path / "a.nc")
