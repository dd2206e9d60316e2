"""Readers of measured zenith total delays (ZTD): SuomiNet ``.plt`` files.

Every epoch that is not kept is counted per station with its reason
(``missing``, ``off_grid``, ``duplicate_conflict``, ``duplicate``,
``outlier``, and for the meteorology ``pressure_range`` and
``barometer_fault``): nothing is dropped silently.
"""

from __future__ import annotations

import gzip
import os
import re
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from .io import InputError

__all__ = ["read_plt", "suominet_fleet", "robust_outliers"]

_NAME = re.compile(r"^(?P<site>[A-Za-z0-9]{4})(?P<kind>dy|hr)_(?P<year>\d{4})\.plt(\.gz)?$")
MINUTE = np.timedelta64(60, "s")


def read_plt(path: str | os.PathLike) -> pd.DataFrame:
    """One SuomiNet ``.plt`` file (optionally gzipped) as a table with epochs.

    Columns of the file: decimal day of year (1.0 = 1 January 00:00 UTC),
    PWV (mm), PWV error (mm), ZTD (mm), surface pressure (hPa), temperature
    (deg C), relative humidity (%), then three unnamed columns. Missing-value
    codes (-9.9, -99.9 and any non-positive ZTD or pressure) become NaN.

    Returns
    -------
    pandas.DataFrame
        ``time`` (datetime64), ``ztd_mm``, ``pressure_hpa``, ``temp_c``, ``rh_pct``;
        attribute ``site``.
    """
    path = Path(path)
    m = _NAME.match(path.name)
    if not m:
        raise InputError(path, "not a SuomiNet file name ({SITE}dy_{YEAR}.plt or {SITE}hr_{YEAR}.plt, optionally .gz)")
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt") as fh:
            a = np.loadtxt(fh, ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(path, f"cannot be read as a SuomiNet .plt table ({exc})", station=m["site"]) from exc
    if a.shape[1] < 7:
        raise InputError(path, f"expected at least 7 columns, found {a.shape[1]}", station=m["site"])
    start = np.datetime64(f"{m['year']}-01-01T00:00:00", "ns")
    t = start + np.round((a[:, 0] - 1.0) * 86400e9).astype("timedelta64[ns]")
    ztd, p, temp, rh = a[:, 3].copy(), a[:, 4].copy(), a[:, 5].copy(), a[:, 6].copy()
    ztd[ztd <= 0] = np.nan
    p[p <= 0] = np.nan
    for v in (temp, rh):
        v[np.isclose(v, -99.9) | np.isclose(v, -9.9)] = np.nan
    df = pd.DataFrame({"time": t, "ztd_mm": ztd, "pressure_hpa": p, "temp_c": temp, "rh_pct": rh})
    df.attrs["site"] = m["site"].upper()
    return df


def robust_outliers(x: np.ndarray, window: int, k: float) -> np.ndarray:
    """Mask of values farther than ``k`` robust sd from a running median of ``window`` samples.

    The robust sd is ``1.4826 MAD`` of the deviations from the running
    median over the whole series (NaN ignored).
    """
    s = pd.Series(x)
    med = s.rolling(window, center=True, min_periods=max(window // 4, 1)).median()
    dev = s - med
    mad = np.nanmedian(np.abs(dev - np.nanmedian(dev)))
    if not mad > 0:
        return np.zeros(x.size, bool)
    return (np.abs(dev) > k * 1.4826 * mad).to_numpy()


def suominet_fleet(
    paths: Iterable[str | os.PathLike],
    stations_csv: str | os.PathLike,
    *,
    sample_interval_s: float = 1800.0,
    offset_s: float = 900.0,
    pressure_range_hpa: Mapping[str, tuple[float, float]] | None = None,
    barometer_faults: Mapping[str, list[tuple[str, str]]] | None = None,
    outlier_window_s: float = 86400.0,
    outlier_k: float = 6.0,
) -> tuple[xr.Dataset, pd.DataFrame]:
    """SuomiNet files of several stations and years as one fleet dataset on a uniform grid.

    Parameters
    ----------
    paths : iterable of path-like
        ``.plt`` files; several years per station are concatenated.
    stations_csv : path-like
        ``station, lat_deg, lon_deg, height_m`` (ellipsoidal) per station.
    sample_interval_s, offset_s : float
        The grid: SuomiNet epochs are at hh:15 and hh:45, i.e. 30 min steps
        offset by 15 min. An epoch more than 2 min off the grid is rejected.
    pressure_range_hpa : mapping, optional
        Per station, the plausible surface pressure range; readings outside
        are barometer errors (meteorology set to NaN, ZTD kept).
    barometer_faults : mapping, optional
        Per station, ``[(start, end), ...]`` intervals of a known faulty
        barometer (meteorology set to NaN).
    outlier_window_s, outlier_k : float
        ZTD outliers: farther than ``outlier_k`` robust sd from a running
        median over ``outlier_window_s``.

    Returns
    -------
    dataset : xarray.Dataset
        ``ztd`` (mm) and ``pressure``, ``temperature``, ``relative_humidity``
        on ``(station, time)``; ``lat``, ``lon``, ``height`` per station.
    rejections : pandas.DataFrame
        One row per station and reason with the count of epochs (or met
        readings) removed.
    """
    coords = pd.read_csv(stations_csv).set_index("station")
    by_site: dict[str, list[pd.DataFrame]] = {}
    for p in sorted(map(Path, paths)):
        df = read_plt(p)
        by_site.setdefault(df.attrs["site"], []).append(df)
    if not by_site:
        raise InputError(str(stations_csv), "no SuomiNet file given")
    step = np.timedelta64(int(sample_interval_s * 1e9), "ns")
    off = np.timedelta64(int(offset_s * 1e9), "ns")
    t_all = pd.concat([d["time"] for dfs in by_site.values() for d in dfs])
    y0 = np.datetime64(f"{pd.Timestamp(t_all.min()).year}-01-01T00:00:00", "ns")
    y1 = np.datetime64(f"{pd.Timestamp(t_all.max()).year + 1}-01-01T00:00:00", "ns")
    grid = np.arange(y0 + off, y1, step)
    sites = sorted(by_site)
    vals = {k: np.full((len(sites), grid.size), np.nan) for k in ("ztd_mm", "pressure_hpa", "temp_c", "rh_pct")}
    rejected = []
    for i, site in enumerate(sites):
        if site not in coords.index:
            raise InputError(str(stations_csv), "no coordinates for this station", station=site)
        df = pd.concat(by_site[site], ignore_index=True)
        count: Counter = Counter()
        count["missing"] += int(df["ztd_mm"].isna().sum())
        k = np.round(((df["time"].to_numpy() - (y0 + off)) / step)).astype(np.int64)
        off_grid = np.abs(df["time"].to_numpy() - (y0 + off + k * step)) > 2 * MINUTE
        count["off_grid"] += int(off_grid.sum())
        df = df.assign(k=k)[~off_grid]
        dup = df.duplicated("k", keep=False)
        if dup.any():
            cols = ["ztd_mm", "pressure_hpa", "temp_c", "rh_pct"]
            groups = df[dup].groupby("k")[cols].nunique(dropna=False)
            conflict = groups.index[(groups > 1).any(axis=1)]
            count["duplicate_conflict"] += int(df["k"].isin(conflict).sum())
            df = df[~df["k"].isin(conflict)]
            n0 = len(df)
            df = df.drop_duplicates("k")
            count["duplicate"] += n0 - len(df)
        for c in vals:
            vals[c][i, df["k"].to_numpy()] = df[c].to_numpy()
        z = vals["ztd_mm"][i]
        out = robust_outliers(z, max(int(outlier_window_s / sample_interval_s), 3), outlier_k)
        count["outlier"] += int(out.sum())
        z[out] = np.nan
        met_bad = np.zeros(grid.size, bool)
        if pressure_range_hpa and site in pressure_range_hpa:
            lo, hi = pressure_range_hpa[site]
            p = vals["pressure_hpa"][i]
            bad = np.isfinite(p) & ((p < lo) | (p > hi))
            count["pressure_range"] += int(bad.sum())
            met_bad |= bad
        for a, b in (barometer_faults or {}).get(site, []):
            win = (grid >= np.datetime64(a)) & (grid < np.datetime64(b)) & np.isfinite(vals["pressure_hpa"][i])
            count["barometer_fault"] += int(win.sum())
            met_bad |= win
        for c in ("pressure_hpa", "temp_c", "rh_pct"):
            vals[c][i, met_bad] = np.nan
        rejected += [{"station": site, "reason": r, "count": n} for r, n in sorted(count.items())]
    ds = xr.Dataset(
        {
            "ztd": (("station", "time"), vals["ztd_mm"], {"units": "mm", "long_name": "zenith total delay"}),
            "pressure": (("station", "time"), vals["pressure_hpa"], {"units": "hPa", "long_name": "surface pressure"}),
            "temperature": (("station", "time"), vals["temp_c"], {"units": "degC", "long_name": "surface temperature"}),
            "relative_humidity": (("station", "time"), vals["rh_pct"], {"units": "%", "long_name": "surface relative humidity"}),
        },
        coords={
            "station": ("station", np.array(sites, dtype=object)),
            "time": ("time", grid),
            "lat": ("station", coords.loc[sites, "lat_deg"].to_numpy(float), {"units": "degrees_north"}),
            "lon": ("station", coords.loc[sites, "lon_deg"].to_numpy(float), {"units": "degrees_east"}),
            "height": ("station", coords.loc[sites, "height_m"].to_numpy(float), {"units": "m", "long_name": "ellipsoidal height"}),
        },
        attrs={"Conventions": "CF-1.8", "source": "SuomiNet (UCAR) .plt files"},
    )
    return ds, pd.DataFrame(rejected, columns=["station", "reason", "count"])
