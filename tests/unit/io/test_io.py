import numpy as np
import pytest
import xarray as xr

from tropobound.errors import InputError
from tropobound.io.files import write_netcdf
from tropobound.io.residuals import gap_summary, open_residuals, station_ids
from tropobound.synthetic.fleet import generate_fleet


@pytest.fixture
def fleet():
    ds, _ = generate_fleet(seed=1, n_stations=3, days=10, storm_station=None)
    return ds


def save(ds, tmp_path, name="r.nc"):
    p = tmp_path / name
    ds.to_netcdf(p)
    return p


def test_round_trip_and_unit_conversion(fleet, tmp_path):
    mm = fleet.copy()
    mm["residual"] = fleet["residual"] * 1000
    mm["residual"].attrs = {"units": "mm"}
    out = open_residuals(save(mm, tmp_path))
    np.testing.assert_allclose(out["residual"].values, fleet["residual"].values, rtol=1e-12)
    assert out["residual"].attrs["units"] == "m" and out["residual"].attrs["source_units"] == "mm"
    assert out.attrs["sample_interval_s"] == 300.0
    assert station_ids(save(mm, tmp_path, "b.nc")) == ["S000", "S001", "S002"]
    cm = fleet.copy()
    cm["residual"] = fleet["residual"] * 100
    cm["residual"].attrs = {"units": "cm"}
    np.testing.assert_allclose(
        open_residuals(save(cm, tmp_path, "c.nc"))["residual"].values, fleet["residual"].values, rtol=1e-12
    )


def check_error(path, match, station=None, **kw):
    with pytest.raises(InputError, match=match) as info:
        open_residuals(path, **kw)
    assert str(path) in str(info.value)
    if station is not None:
        assert f"station {station}" in str(info.value)


def test_missing_variable(fleet, tmp_path):
    check_error(save(fleet.rename(residual="ztd"), tmp_path), "missing variable 'residual'")


def test_missing_and_unknown_units(fleet, tmp_path):
    a = fleet.copy()
    a["residual"].attrs = {}
    check_error(save(a, tmp_path, "a.nc"), "no 'units'")
    b = fleet.copy()
    b["residual"].attrs = {"units": "feet"}
    check_error(save(b, tmp_path, "b.nc"), "unknown units 'feet'")


@pytest.mark.parametrize(
    "kind,match",
    [("duplicate", "duplicate timestamps"), ("decreasing", "decreasing"), ("irregular", "irregular time step")],
)
def test_bad_times(fleet, tmp_path, kind, match):
    t = fleet["time"].values.copy()
    if kind == "duplicate":
        t[5] = t[4]
    elif kind == "decreasing":
        t[5], t[6] = t[6], t[5]
    else:
        t[5:] = t[5:] + np.timedelta64(7, "s")
    check_error(save(fleet.assign_coords(time=t), tmp_path), match)


def test_too_few_valid_samples_names_station(fleet, tmp_path):
    ds = fleet.copy(deep=True)
    ds["residual"][1, :100] = 0.01
    ds["residual"][1, 100:] = np.nan
    check_error(save(ds, tmp_path), "only 100 valid samples", station="S001", min_valid=500)
    check_error(save(ds, tmp_path, "b.nc"), "only 100 valid samples", station="S001", min_valid=lambda dt: 500)


def test_missing_coordinates_and_bad_values(fleet, tmp_path):
    check_error(save(fleet.drop_vars("height"), tmp_path, "a.nc"), "missing per-station coordinate 'height'")
    bad = fleet.copy(deep=True)
    bad["lat"].values[2] = 95.0
    check_error(save(bad, tmp_path, "b.nc"), "'lat' = 95 is outside", station="S002")
    inf = fleet.copy(deep=True)
    inf["residual"][0, 3] = np.inf
    check_error(save(inf, tmp_path, "c.nc"), "infinite value", station="S000")
    check_error(save(fleet.rename(station="site"), tmp_path, "d.nc"), "missing dimension 'station'")
    dup = fleet.assign_coords(station=["A", "A", "B"])
    check_error(save(dup, tmp_path, "e.nc"), "duplicate station ids: A")


def test_corrupt_and_absent_files(tmp_path):
    p = tmp_path / "bad.nc"
    p.write_bytes(b"this is not netCDF" * 10)
    check_error(p, "cannot be read as netCDF")
    check_error(tmp_path / "nope.nc", "does not exist")
    with pytest.raises(InputError, match="cannot be read"):
        station_ids(p)


def test_gap_summary_counts(fleet):
    ds = fleet.copy(deep=True)
    ds["residual"][0, :] = 1.0
    ds["residual"][0, 10:20] = np.nan
    ds["residual"][0, 30] = np.nan
    ds.attrs["sample_interval_s"] = 300.0
    g = gap_summary(ds).sel(station="S000")
    assert int(g["n_missing"]) == 11 and int(g["n_gaps"]) == 2 and float(g["longest_gap_s"]) == 3000.0


def test_write_netcdf_is_cf_and_atomic(fleet, tmp_path):
    p = tmp_path / "sub" / "o.nc"
    write_netcdf(fleet, p)
    back = xr.open_dataset(p)
    assert back.attrs["Conventions"] == "CF-1.8"
    assert list(tmp_path.joinpath("sub").iterdir()) == [p]


# inputs at scale: validation one chunk of stations at a time, from one file, a zarr store or a set of files


def _same_as_in_memory(src, out, fleet_cm):
    from tropobound.io.residuals import open_validated, validate_source

    gaps, warnings = validate_source(src, out, chunk_stations=2)
    mem = open_residuals(fleet_cm)
    back = xr.open_dataset(out)
    np.testing.assert_array_equal(back["residual"].values, mem["residual"].values)
    assert list(back["station"].values) == list(mem["station"].values)
    np.testing.assert_array_equal(back["time"].values, mem["time"].values)
    for v in ("n_valid", "n_missing", "n_gaps", "longest_gap_s"):
        np.testing.assert_array_equal(gaps[v].values, gap_summary(mem)[v].values)
    assert back["residual"].encoding["chunksizes"] == (1, mem.sizes["time"])  # a batch reads only its stations
    assert back.attrs["featureType"] == "timeSeries"
    # without a copy: the same checks and gaps, nothing written, and the stages read the source itself
    from tropobound.stages.parallel import fan_out

    gaps2, warnings2 = validate_source(src, chunk_stations=3)
    xr.testing.assert_identical(gaps2, gaps)
    assert warnings2 == warnings
    threaded = validate_source(src, chunk_stations=1, map_chunks=lambda f, xs: fan_out(f, xs, 2, "threads"))
    xr.testing.assert_identical(threaded[0], gaps)
    with open_validated(src) as view:
        some = [str(s) for s in mem["station"].values[::2]]
        xr.testing.assert_allclose(view.sel(station=some).load(), mem.sel(station=some)[["residual"]], rtol=1e-15)
        assert view["residual"].attrs["units"] == "m"
        assert view.attrs["sample_interval_s"] == mem.attrs["sample_interval_s"]
    return back


@pytest.fixture
def fleet_cm(fleet, tmp_path):
    ds = fleet.copy()
    ds["residual"] = ds["residual"] * 100
    ds["residual"].attrs["units"] = "cm"
    path = tmp_path / "fleet_cm.nc"
    ds.to_netcdf(path)
    return path


def test_streamed_validation_equals_the_in_memory_one(fleet_cm, tmp_path):
    _same_as_in_memory(fleet_cm, tmp_path / "out.nc", fleet_cm)


def test_a_set_of_files_by_station_and_by_year_is_one_fleet(fleet_cm, tmp_path):
    """One file per station and per half of the record (a glob's worth), combined by coordinates."""
    ds = xr.open_dataset(fleet_cm)
    half = ds.sizes["time"] // 2
    files = []
    for s in ds["station"].values:
        for k, part in enumerate((slice(0, half), slice(half, None))):
            p = tmp_path / f"part_{s}_{k}.nc"
            ds.sel(station=[s]).isel(time=part).to_netcdf(p)
            files.append(p)
    _same_as_in_memory(sorted(files), tmp_path / "out.nc", fleet_cm)


def test_a_zarr_store(fleet_cm, tmp_path):
    pytest.importorskip("zarr")
    store = tmp_path / "fleet.zarr"
    xr.open_dataset(fleet_cm).chunk({"station": 1}).to_zarr(store)
    _same_as_in_memory(store, tmp_path / "out.nc", fleet_cm)


def test_a_bad_station_in_the_last_chunk_leaves_no_copy(fleet_cm, tmp_path):
    from tropobound.io.residuals import validate_source

    ds = xr.load_dataset(fleet_cm)
    last = str(ds["station"].values[-1])
    ds["residual"].values[-1, 5] = np.inf
    bad = tmp_path / "bad.nc"
    ds.to_netcdf(bad)
    out = tmp_path / "out.nc"
    with pytest.raises(InputError, match=f"station {last}.*infinite"):
        validate_source(bad, out, chunk_stations=2)
    assert not out.exists() and not list(tmp_path.glob(".out.nc.*"))


def test_station_chunk_says_what_one_station_read_touches(fleet_cm, tmp_path):
    """Validation copies a source only when reading a batch's stations would read much more (station_chunk)."""
    from tropobound.io.residuals import residual_encoding, station_chunk

    ds = xr.load_dataset(fleet_cm)
    n, nt = ds.sizes["station"], ds.sizes["time"]
    cases = {
        "contiguous_station_time.nc": ({}, ds, 1),
        "contiguous_time_station.nc": ({}, ds.transpose("time", "station"), n),
        "chunked_by_station.nc": ({"residual": residual_encoding(nt)}, ds, 1),
        "chunked_time_station.nc": ({"residual": {"chunksizes": (nt, 2)}}, ds.transpose("time", "station"), 2),
        "chunked_by_day.nc": ({"residual": {"chunksizes": (n, 288)}}, ds, n),
    }
    for name, (encoding, data, expected) in cases.items():
        data.to_netcdf(tmp_path / name, encoding=encoding)
        assert station_chunk(tmp_path / name) == expected, name
    files = []
    for s in ds["station"].values:
        files.append(tmp_path / f"one_{s}.nc")
        ds.sel(station=[s]).to_netcdf(files[-1])
    assert station_chunk(files) == n
    assert station_chunk(files[:1]) == 1


def test_lag_pairs_of_a_gappy_station_are_checked_by_transform(tmp_path):
    """Few gaps prove a valid pair at every lag without a transform; a regular pattern is still refused."""
    from tropobound.io.residuals import check_lag_pairs

    valid = np.ones((2, 400), bool)
    valid[0, 5:9] = False  # (400 - 24) - 2 * 4 pairs at least at every lag: passes unchecked
    check_lag_pairs(valid, 24, 300.0, ["AAAA", "BBBB"], "f.nc")
    valid[1, 1::2] = False  # every other epoch missing: no pair at any odd lag
    with pytest.raises(InputError, match="station BBBB.*lag 1 "):
        check_lag_pairs(valid, 24, 300.0, ["AAAA", "BBBB"], "f.nc")


def test_a_packed_source_is_read_in_place_as_validation_reads_it(fleet, tmp_path):
    """int16 with its own scale_factor, in cm: open_validated gives open_residuals' metres (decoded, then scaled)."""
    from tropobound.io.residuals import open_validated

    ds = fleet.copy()
    ds["residual"] = ds["residual"] * 100
    ds["residual"].attrs["units"] = "cm"
    path = tmp_path / "packed.nc"
    ds.to_netcdf(path, encoding={"residual": {"dtype": "int16", "scale_factor": 0.001, "_FillValue": -32768}})
    with open_validated(path) as view:
        np.testing.assert_array_equal(view["residual"].values, open_residuals(path)["residual"].values)
