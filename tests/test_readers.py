"""Readers of measured zenith delays and the ZTD -> residual stage."""

import gzip

import numpy as np
import pandas as pd
import pytest

from conftest import SHARED, requires_shared
from tropobound.io import InputError
from tropobound.readers import read_plt, robust_outliers, suominet_fleet
from tropobound.troposphere import GPT2w, model_ztd, ztd_residuals

SUOMI = SHARED / "data" / "suominet_arizona"


def write_plt(path, rows):
    with gzip.open(path, "wt") as fh:
        for r in rows:
            fh.write(" ".join(f"{v:8.5f}" for v in r) + "\n")


def fake_rows(n, ztd=2100.0):
    rng = np.random.default_rng(1)
    doy = 1 + (15 + 30 * np.arange(n)) / 1440
    z = ztd + 20 * np.sin(np.arange(n) / 20) + 3 * rng.standard_normal(n)
    return [[d, 5.0, 0.5, zi, 900.0, 15.0, 40.0, 1.0, 100.0, 0.0] for d, zi in zip(doy, z)]


def test_plt_contract_on_a_small_file(tmp_path):
    rows = fake_rows(200)
    rows[10][3] = -9.9                      # missing ZTD
    rows[20][4] = -99.9                     # missing pressure
    rows[30][3] = 1500.0                    # outlier
    rows.append(list(rows[50]))             # exact duplicate
    dup = list(rows[60])
    dup[3] += 5
    rows.append(dup)                        # conflicting duplicate
    rows[70][0] += 10 / 1440                # 10 min off the grid
    write_plt(tmp_path / "ABCDdy_2016.plt.gz", rows)
    pd.DataFrame({"station": ["ABCD"], "lat_deg": [32.0], "lon_deg": [-111.0], "height_m": [900.0]}).to_csv(
        tmp_path / "st.csv", index=False)
    ds, rej = suominet_fleet([tmp_path / "ABCDdy_2016.plt.gz"], tmp_path / "st.csv",
                             pressure_range_hpa={"ABCD": (880, 890)})
    counts = dict(zip(rej["reason"], rej["count"]))
    assert counts["missing"] == 1 and counts["off_grid"] == 1 and counts["outlier"] == 1
    assert counts["duplicate"] == 1 and counts["duplicate_conflict"] == 2
    assert counts["pressure_range"] > 0  # 900 hPa is outside [880, 890]: meteorology removed, ZTD kept
    assert ds["ztd"].attrs["units"] == "mm"
    assert np.isnan(ds["pressure"].values).all() and np.isfinite(ds["ztd"].values).sum() == 200 - 4  # missing, off-grid, outlier, conflict slot
    t = ds["time"].values
    assert t[0] == np.datetime64("2016-01-01T00:15") and np.all(np.diff(t) == np.timedelta64(30, "m"))
    assert ds.sizes["time"] == 366 * 48


def test_plt_errors(tmp_path):
    bad = tmp_path / "notsuomi.txt"
    bad.write_text("1 2 3")
    with pytest.raises(InputError, match="file name"):
        read_plt(bad)
    short = tmp_path / "ABCDdy_2016.plt"
    short.write_text("1.0 2.0 3.0\n")
    with pytest.raises(InputError, match="at least 7 columns"):
        read_plt(short)


def test_robust_outliers():
    x = np.sin(np.arange(1000) / 150.0) + 0.05 * np.random.default_rng(2).standard_normal(1000)
    x[500] = 10
    m = robust_outliers(x, 48, 6)
    assert m[500] and m.sum() == 1


@requires_shared("data", "suominet_arizona", "P014dy_2012.plt.gz")
def test_suominet_shared_files_and_residuals():
    paths = sorted(SUOMI.glob("*dy_2012.plt.gz"))
    ds, rej = suominet_fleet(paths, SUOMI / "stations.csv",
                             pressure_range_hpa={"AZAM": (880, 925), "P014": (870, 1000)})
    assert list(ds["station"].values) == ["AZAM", "P014", "SA46", "SA48"]
    valid = np.isfinite(ds["ztd"].values).sum(axis=1)
    assert valid[0] > 5000 and valid[1] > 15000  # AZAM starts on DOY 220
    assert 2000 < np.nanmedian(ds["ztd"].values) < 2300  # mm, a ~1 km high semi-arid site
    # every removed epoch is counted
    assert set(rej["reason"]) >= {"missing", "outlier", "pressure_range"}
    grid = GPT2w(SHARED / "data" / "gpt_grids" / "gpt2_5w.grd")
    for model in ("mops", "gpt2w", "saastamoinen_met"):
        r = ztd_residuals(ds, model, grid)
        sd = np.nanstd(r["residual"].values, axis=1)
        assert r["residual"].attrs["units"] == "m" and np.all((0.01 < sd) & (sd < 0.1)), (model, sd)
    with pytest.raises(ValueError, match="needs a GPT2w grid"):
        model_ztd(ds, "gpt2w", None)
