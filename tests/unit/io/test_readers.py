"""Readers of measured zenith delays and the ZTD -> residual stage."""

import gzip

import numpy as np
import pandas as pd
import pytest

from conftest import dataset_file, requires_dataset
from tropobound.errors import InputError
from tropobound.io.ztd import read_plt, robust_outliers
from tropobound.stages.gridding import suominet_fleet
from tropobound.troposphere import GPT2w, model_ztd, ztd_residuals

SUOMI = dataset_file("suominet-arizona", "")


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
    rows[10][3] = -9.9  # missing ZTD
    rows[20][4] = -99.9  # missing pressure
    rows[30][3] = 1500.0  # outlier
    rows.append(list(rows[50]))  # exact duplicate
    dup = list(rows[60])
    dup[3] += 5
    rows.append(dup)  # conflicting duplicate
    rows[70][0] += 10 / 1440  # 10 min off the grid
    write_plt(tmp_path / "ABCDdy_2016.plt.gz", rows)
    pd.DataFrame({"station": ["ABCD"], "lat_deg": [32.0], "lon_deg": [-111.0], "height_m": [900.0]}).to_csv(
        tmp_path / "st.csv", index=False
    )
    ds, rej = suominet_fleet(
        [tmp_path / "ABCDdy_2016.plt.gz"], tmp_path / "st.csv", pressure_range_hpa={"ABCD": (880, 890)}
    )
    counts = dict(zip(rej["reason"], rej["count"]))
    assert counts["missing"] == 1 and counts["off_grid"] == 1 and counts["outlier"] == 1
    assert counts["duplicate"] == 1 and counts["duplicate_conflict"] == 2
    assert counts["pressure_range"] > 0  # 900 hPa is outside [880, 890]: meteorology removed, ZTD kept
    assert ds["ztd"].attrs["units"] == "mm"
    assert (
        np.isnan(ds["pressure"].values).all() and np.isfinite(ds["ztd"].values).sum() == 200 - 4
    )  # missing, off-grid, outlier, conflict slot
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


@pytest.mark.parametrize("window", [3, 4, 47, 48, 288])
def test_the_running_median_is_pandas_centred_rolling_median(window):
    """The outlier screen's running median (bottleneck) equals pandas' centred rolling median exactly, gaps
    and record ends included: the mask is the one the documented definition gives."""
    rng = np.random.default_rng(window)
    x = np.cumsum(rng.standard_normal(5000))
    x[rng.random(x.size) < 0.1] = np.nan
    x[:30] = np.nan
    x[[700, 2500]] = [80.0, -90.0]
    med = pd.Series(x).rolling(window, center=True, min_periods=max(window // 4, 1)).median().to_numpy()
    dev = x - med
    mad = np.nanmedian(np.abs(dev - np.nanmedian(dev)))
    np.testing.assert_array_equal(robust_outliers(x, window, 4.0), np.abs(dev) > 4.0 * 1.4826 * mad)
    assert robust_outliers(x, window, 4.0)[[700, 2500]].all()


@requires_dataset("suominet-arizona")
@requires_dataset("gpt-grids")
def test_suominet_shared_files_and_residuals():
    paths = sorted(SUOMI.glob("*dy_2012.plt"))
    ds, rej = suominet_fleet(
        paths, SUOMI / "stations.csv", pressure_range_hpa={"AZAM": (880, 925), "P014": (870, 1000)}
    )
    assert list(ds["station"].values) == ["AZAM", "P014", "SA46", "SA48"]
    valid = np.isfinite(ds["ztd"].values).sum(axis=1)
    assert valid[0] > 5000 and valid[1] > 15000  # AZAM starts on DOY 220
    assert 2000 < np.nanmedian(ds["ztd"].values) < 2300  # mm, a ~1 km high semi-arid site
    # every removed epoch is counted
    assert set(rej["reason"]) >= {"missing", "outlier", "pressure_range"}
    grid = GPT2w(dataset_file("gpt-grids", "gpt2_5w.grd"))
    for model in ("mops", "gpt2w", "saastamoinen_met"):
        r = ztd_residuals(ds, model, grid)
        sd = np.nanstd(r["residual"].values, axis=1)
        assert r["residual"].attrs["units"] == "m" and np.all((0.01 < sd) & (sd < 0.1)), (model, sd)
    with pytest.raises(ValueError, match="needs a GPT2w grid"):
        model_ztd(ds, "gpt2w", None)


SINEX = """%=TRO 2.00 IGS 20:105:12345 IGS 20:100:00000 20:101:00000 P MIX
*-------------------------------------------------------------------------------
+TROP/DESCRIPTION
*_________KEYWORD_____________ __VALUE(S)_______________________________________
 ELEVATION CUTOFF ANGLE                 7
 SAMPLING INTERVAL                    300
 SAMPLING TROP                        300
 TROP MAPPING FUNCTION         VMF1
 SOLUTION_FIELDS_1             TROTOT STDEV  TGNTOT STDEV  TGETOT STDEV
-TROP/DESCRIPTION
+TROP/STA_COORDINATES
*SITE PT SOLN T __STA_X_____ __STA_Y_____ __STA_Z_____ SYSTEM REMRK
 WTZR  A    1 P  4075580.385   931853.958  4801568.231 IGS14  IGS
-TROP/STA_COORDINATES
+TROP/SOLUTION
*SITE ____EPOCH___ TROTOT STDEV  TGNTOT  STDEV  TGETOT  STDEV
{rows}-TROP/SOLUTION
%=ENDTRO
"""


def sinex_rows(n, start_sec=0):
    rng = np.random.default_rng(4)
    z = 2400 + 10 * np.sin(np.arange(n) / 30) + rng.standard_normal(n)
    return "".join(
        f" WTZR 20:101:{start_sec + 300 * i:05d} {z[i]:6.1f}   1.2  -0.612  0.056  0.393  0.051\n" for i in range(n)
    )


def test_sinex_tro_by_the_format(tmp_path):
    from tropobound.io.ztd import read_sinex_tro
    from tropobound.stages.gridding import network_fleet as sinex_fleet

    p = tmp_path / "IGS0OPSFIN_20201010000_01D_05M_TRO.TRO"
    p.write_text(SINEX.format(rows=sinex_rows(288)))
    tro = read_sinex_tro(p)
    coords, sol = tro.coords, tro.solution
    assert list(sol["station"].unique()) == ["WTZR"] and len(sol) == 288 and tro.version == "2.00"
    assert tro.sampling_s == 300 and tro.description["SAMPLING TROP"] == "300"
    assert sol["ztd_std_mm"].iloc[0] == 1.2  # the STDEV after TROTOT, not another parameter's
    # Wettzell: 49.144 N, 12.879 E, 666 m ellipsoidal
    assert coords.loc["WTZR", "lat_deg"] == pytest.approx(49.1442, abs=1e-3)
    assert coords.loc["WTZR", "lon_deg"] == pytest.approx(12.8789, abs=1e-3)
    assert coords.loc["WTZR", "height_m"] == pytest.approx(666.0, abs=2.0)
    assert sol["time"].iloc[0] == np.datetime64("2020-04-10T00:00:00")
    ds, rej = sinex_fleet([p])
    assert ds.sizes["time"] == 366 * 288 and ds["ztd"].attrs["units"] == "mm"
    assert int(np.isfinite(ds["ztd"].values).sum()) == 288 - int(rej.query("reason == 'outlier'")["count"].sum())


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda s: s.replace("%=TRO 2.00", "%=SNX 2.00"), "first line"),
        (lambda s: s.replace("-TROP/SOLUTION\n", ""), "not closed"),
        (lambda s: s.replace("TROTOT STDEV  TGNTOT", "TGNTOT STDEV  TGETOT"), "no TROTOT"),
        (lambda s: s.replace("20:101:00300", "20:400:00300"), "bad SINEX epoch"),
        (
            lambda s: s.replace(" WTZR 20:101:00600", " ABCD 20:101:00600"),
            "station ABCD: solution for a site without coordinates",
        ),
        (
            lambda s: s.replace("+TROP/STA_COORDINATES", "+TROP/STA_COORD").replace(
                "-TROP/STA_COORDINATES", "-TROP/STA_COORD"
            ),
            "without coordinates",
        ),
        (lambda s: s.replace("20:101:00300 ", "20:101:00300 x", 1), "line 18: a missing or non-numeric"),
        (
            lambda s: s.replace(" SOLUTION_FIELDS_1             TROTOT STDEV  TGNTOT STDEV  TGETOT STDEV\n", ""),
            "names no solution columns",
        ),
        (
            lambda s: s.replace(
                "-0.612  0.056  0.393  0.051\n WTZR 20:101:00900", "-0.612 0.056 0.393 0.051 7 8\n WTZR 20:101:00900"
            ),
            "line 19: more values than the 6 parameters",
        ),
        (lambda s: s.replace("4075580.385   931853.958  4801568.231", "0.0 0.0 0.0"), "not on the Earth"),
    ],
)
def test_sinex_tro_errors(tmp_path, mutate, match):
    from tropobound.io.ztd import read_sinex_tro

    p = tmp_path / "bad.TRO"
    p.write_text(mutate(SINEX.format(rows=sinex_rows(10))))
    with pytest.raises(InputError, match=match) as info:
        read_sinex_tro(p)
    assert "bad.TRO" in str(info.value)
