"""The CF-1.8 encoding every netCDF output gets (tropobound.io.cf), on exact values."""

import numpy as np
import pytest
import xarray as xr

from conftest import cf_errors
from tropobound.io.cf import cf_encoding, conform
from tropobound.io.files import write_netcdf
from tropobound.units import decibel_attrs


def _dataset() -> xr.Dataset:
    f = np.linspace(0.0, 1.0, 5)
    return xr.Dataset(
        {
            "psd": ("frequency", np.array([1.0, np.nan, 2.0, 3.0, 4.0]), {"units": "m2 Hz-1", "long_name": "psd"}),
            "count": ("frequency", np.arange(5, dtype=np.int64), {"long_name": "count"}),
            "huge": ("frequency", np.full(5, 2**40, dtype=np.int64), {"long_name": "huge"}),
            "margin": ("frequency", np.zeros(5), decibel_attrs("bound over envelope")),
            "name": ("frequency", np.array(list("abcde"), dtype=object), {"long_name": "name"}),
        },
        coords={"frequency": ("frequency", f, {"units": "Hz", "long_name": "frequency"})},
        attrs={"title": "test", "history": "2020-01-01T00:00:00Z made by hand"},
    )


def test_encoding_rules():
    enc = cf_encoding(_dataset())
    assert enc["frequency"] == {"_FillValue": None}
    assert enc["count"]["dtype"] == "int32" and enc["huge"]["dtype"] == "float64"
    assert enc["psd"]["zlib"] and enc["psd"]["complevel"] == 4 and enc["psd"]["shuffle"]
    assert "zlib" not in enc["name"]
    # a writer's own choice wins
    assert "complevel" not in cf_encoding(_dataset(), {"psd": {"zlib": False}})["psd"]


def test_history_is_appended_not_replaced():
    ds, _ = conform(_dataset())
    first, second = ds.attrs["history"].split("\n")
    assert first == "2020-01-01T00:00:00Z made by hand" and second.split()[1] == "tropobound"
    assert ds.attrs["Conventions"] == "CF-1.8"


def test_written_file_round_trips_and_passes_the_checker(tmp_path):
    ds = _dataset()
    write_netcdf(ds, tmp_path / "a.nc")
    back = xr.load_dataset(tmp_path / "a.nc")
    np.testing.assert_array_equal(back["count"].values, ds["count"].values)
    np.testing.assert_array_equal(back["psd"].values, ds["psd"].values)
    assert back["huge"].values[0] == 2**40
    pytest.importorskip("compliance_checker")
    assert cf_errors(tmp_path / "a.nc") == []
