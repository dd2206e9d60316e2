"""The library's one-call API (tropobound.fit_bound, tropobound.imu.fit) and its docs page, executed."""

import re

import numpy as np
import pytest
import yaml

import tropobound
from conftest import ROOT
from tropobound.errors import ConfigError, InputError
from tropobound.synthetic.fleet import storm_station_series

DT = 300.0
WINDOW = {"window": {"T1_s": 21600, "T2_s": 43200}}


def test_settings_are_the_workflows_defaults():
    """tropobound.settings() fills in exactly what config/config.yaml sets: one set of defaults."""
    assert tropobound.settings() == yaml.safe_load((ROOT / "config/config.yaml").read_text())
    with pytest.raises(ConfigError, match="bound.model"):
        tropobound.settings({"bound": {"model": "spline"}})
    with pytest.raises(ConfigError, match="T2"):
        tropobound.settings({"window": {"T1_s": 100, "T2_s": 50}})


@pytest.fixture(scope="module")
def fleet():
    rng = np.random.default_rng(5)
    return np.stack([storm_station_series(rng, 8064, DT, s, 3 * 3600.0) for s in (0.02, 0.03)])


@pytest.mark.parametrize("container", ["numpy", "xarray", "dask"])
def test_fit_bound_is_the_same_for_every_container(fleet, container):
    import pandas as pd
    import xarray as xr

    ref = tropobound.fit_bound(fleet, dt=DT, config=WINDOW)
    if container == "numpy":
        given = fleet
    else:
        t = pd.date_range("2018-01-01", periods=fleet.shape[1], freq=f"{DT:g}s")
        given = xr.DataArray(1000 * fleet, dims=("station", "time"), coords={"station": ["A", "B"], "time": t})
        given.attrs["units"] = "mm"
        if container == "dask":
            given = given.chunk({"station": 1})
    b = tropobound.fit_bound(given, dt=None if container != "numpy" else DT, config=WINDOW)
    assert b.fit.sigma == pytest.approx(ref.fit.sigma, rel=1e-12) and b.fit.tau == pytest.approx(ref.fit.tau)
    np.testing.assert_allclose(b.envelope["envelope"].values, ref.envelope["envelope"].values, rtol=1e-12)
    # the guarantee the bound is for: on or above the envelope at every frequency
    assert np.all(b.envelope["bound"].values >= b.envelope["envelope"].values)
    assert b.fit.min_margin_db >= 0 and len(b.segments) >= 2


def test_fit_bound_refuses_bad_input_naming_the_station(fleet):
    bad = fleet.copy()
    bad[1, 10] = np.inf
    with pytest.raises(InputError, match="station S001: infinite value"):
        tropobound.fit_bound(bad, dt=DT, config=WINDOW)
    with pytest.raises(InputError, match="give the sample interval dt"):
        tropobound.fit_bound(fleet, config=WINDOW)
    with pytest.raises(InputError, match="valid samples"):
        tropobound.fit_bound(fleet[:, :500], dt=DT, config=WINDOW)


def _blocks(path):
    return re.findall(r"^```python\n(.*?)^```", path.read_text(), flags=re.S | re.M)


@pytest.mark.slow
def test_the_library_docs_page_runs_as_written(capsys):
    """docs/library.md: every python block, in order, in one namespace (its asserts are the checks)."""
    blocks = _blocks(ROOT / "docs/library.md")
    assert len(blocks) >= 6
    namespace: dict = {}
    for code in blocks:
        exec(compile(code, "docs/library.md", "exec"), namespace)
    out = capsys.readouterr().out
    assert "fogm" in out and "station S001: infinite value" in out and "gyro_x" in out


def test_an_integrity_level_a_small_fleet_cannot_support_is_refused_naming_the_units_it_needs():
    from tropobound.errors import ConfigError
    from tropobound.synthetic.fleet import generate_fleet

    ds, _ = generate_fleet(seed=4, n_stations=8, days=20, storm_station=None)
    window = {"T1_s": 3 * 3600.0, "T2_s": 6 * 3600.0}
    with pytest.raises(ConfigError, match=r"bound.coverage.*8 units.*needs at least 60.*integrity level is refused"):
        tropobound.fit_bound(ds, config={"window": window, "bound": {"coverage": 0.9999}})
