"""Readers of measured zenith total delays (ZTD): SuomiNet ``.plt`` and troposphere SINEX files
(:mod:`tropobound.io.sinex`).

Both put every station on one uniform grid. Every epoch that is not kept is
counted per station with its reason (``missing``, ``off_grid``, ``duplicate_conflict``,
``duplicate``, ``duplicate_file`` (the same epoch in another file), ``outlier``, ``implausible`` (a ZTD
outside the physical range, by default 1.0 to 3.0 m), and for the meteorology
``pressure_range`` and ``barometer_fault``): nothing is dropped silently.
"""

from __future__ import annotations

import calendar
import gzip
import os
import re
import warnings
import zlib
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.errors import InputError
from tropobound.ids import check_ids
from tropobound.io.networks import is_bernese, is_ngl, ngl_station, read_bernese_trp, read_ngl, read_station_coordinates
from tropobound.io.sinex import ecef_to_geodetic, read_sinex_tro, resolve_duplicates

__all__ = [
    "MINUTE",
    "read_plt",
    "robust_outliers",
    "grid_fleet",
    "suominet_fleet",
    "ecef_to_geodetic",
    "read_sinex_tro",
    "sinex_fleet",
    "network_fleet",
    "is_sinex",
    "ztd_station_ids",
    "read_ztd_files",
]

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
        with opener(path, "rt") as fh, warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # numpy's "input contained no data"
            a = np.loadtxt(fh, ndmin=2)
    except (OSError, ValueError, EOFError, zlib.error, UnicodeDecodeError) as exc:
        if isinstance(exc, (EOFError, zlib.error, gzip.BadGzipFile)):
            raise InputError(path, f"truncated or corrupt gzip file ({type(exc).__name__})", station=m["site"]) from exc
        at = re.search(r"row (\d+), column (\d+)", str(exc))  # the file's own text is not quoted back
        where = f": row {int(at[1]) + 1}, column {at[2]} is not a number" if at else f" ({type(exc).__name__})"
        raise InputError(path, f"cannot be read as a SuomiNet .plt table{where}", station=m["site"]) from exc
    if a.size == 0:
        raise InputError(path, "the file holds no epochs (empty)", station=m["site"])
    if a.shape[1] < 7:
        raise InputError(path, f"expected at least 7 columns, found {a.shape[1]}", station=m["site"])
    days = 366 if calendar.isleap(int(m["year"])) else 365
    bad = ~((a[:, 0] >= 1.0) & (a[:, 0] < days + 1.0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(
            path,
            f"epoch row {i + 1}: day of year {a[i, 0]:g} is outside [1, {days + 1}) for {m['year']}",
            station=m["site"],
        )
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


def grid_fleet(
    by_site: Mapping[str, pd.DataFrame],
    coords: pd.DataFrame,
    *,
    sample_interval_s: float,
    offset_s: float = 0.0,
    pressure_range_hpa: Mapping[str, tuple[float, float]] | None = None,
    barometer_faults: Mapping[str, list[tuple[str, str]]] | None = None,
    outlier_window_s: float = 86400.0,
    outlier_k: float = 6.0,
    ztd_range_m: tuple[float, float] = (1.0, 3.0),
    source: str = "",
) -> tuple[xr.Dataset, pd.DataFrame]:
    """Per-site tables of epochs onto one uniform grid, counting every rejection.

    Parameters
    ----------
    by_site : mapping of site to pandas.DataFrame
        ``time``, ``ztd_mm`` and optionally ``pressure_hpa``, ``temp_c``, ``rh_pct``.
    coords : pandas.DataFrame
        Indexed by station: ``lat_deg``, ``lon_deg``, ``height_m`` (ellipsoidal).
    sample_interval_s, offset_s : float
        Grid step and its offset from 00:00 of 1 January of the first year.
        An epoch more than 2 min (or a tenth of the step) off the grid is rejected.
    ztd_range_m : (float, float)
        Plausible zenith total delays, m: the whole delay is about 2.3 m at
        sea level and 1.2 m on the highest GNSS sites, so an epoch outside is
        rejected (``implausible``) before the outlier screen. A station left
        without any epoch is an error (wrong units, say).

    Other parameters are those of :func:`suominet_fleet`.
    """
    step = np.timedelta64(int(sample_interval_s * 1e9), "ns")
    off = np.timedelta64(int(offset_s * 1e9), "ns")
    tol = min(2 * MINUTE, step / 10)
    t_all = pd.concat([d["time"] for d in by_site.values()])
    y0 = np.datetime64(f"{pd.Timestamp(t_all.min()).year}-01-01T00:00:00", "ns")
    y1 = np.datetime64(f"{pd.Timestamp(t_all.max()).year + 1}-01-01T00:00:00", "ns")
    grid = np.arange(y0 + off, y1, step)
    sites = sorted(by_site)
    cols = ("ztd_mm", "pressure_hpa", "temp_c", "rh_pct")
    vals = {k: np.full((len(sites), grid.size), np.nan) for k in cols}
    rejected = []
    for i, site in enumerate(sites):
        if site not in coords.index:
            raise InputError(source, "no coordinates for this station", station=site)
        df = by_site[site].copy()
        for c in cols:
            if c not in df:
                df[c] = np.nan
        count: Counter = Counter()
        count["missing"] += int(df["ztd_mm"].isna().sum())
        k = np.round((df["time"].to_numpy() - (y0 + off)) / step).astype(np.int64)
        off_grid = np.abs(df["time"].to_numpy() - (y0 + off + k * step)) > tol
        count["off_grid"] += int(off_grid.sum())
        df = df.assign(k=k)[~off_grid]
        dup = df.duplicated("k", keep=False)
        if dup.any():
            groups = df[dup].groupby("k")[list(cols)].nunique(dropna=False)
            conflict = groups.index[(groups > 1).any(axis=1)]
            count["duplicate_conflict"] += int(df["k"].isin(conflict).sum())
            df = df[~df["k"].isin(conflict)]
            n0 = len(df)
            df = df.drop_duplicates("k")
            count["duplicate"] += n0 - len(df)
        for c in cols:
            vals[c][i, df["k"].to_numpy()] = df[c].to_numpy()
        z = vals["ztd_mm"][i]
        lo, hi = ztd_range_m
        bad = np.isfinite(z) & ~((z >= 1e3 * lo) & (z <= 1e3 * hi))
        count["implausible"] += int(bad.sum())
        if bad.any() and not (np.isfinite(z) & ~bad).any():
            raise InputError(
                source,
                f"every zenith delay is outside the plausible {lo:g}-{hi:g} m (ztd.plausible_m; "
                f"e.g. {z[np.flatnonzero(bad)[0]] / 1e3:.6g} m): are the units right?",
                station=site,
            )
        z[bad] = np.nan
        if not np.isfinite(z).any():
            raise InputError(source, "no valid zenith delay on the grid", station=site)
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
            "relative_humidity": (
                ("station", "time"),
                vals["rh_pct"],
                {"units": "%", "long_name": "surface relative humidity"},
            ),
        },
        coords={
            "station": ("station", np.array(sites, dtype=object)),
            "time": ("time", grid),
            "lat": ("station", coords.loc[sites, "lat_deg"].to_numpy(float), {"units": "degrees_north"}),
            "lon": ("station", coords.loc[sites, "lon_deg"].to_numpy(float), {"units": "degrees_east"}),
            "height": (
                "station",
                coords.loc[sites, "height_m"].to_numpy(float),
                {"units": "m", "long_name": "ellipsoidal height"},
            ),
        },
        attrs={"Conventions": "CF-1.8", "source": source},
    )
    return ds, pd.DataFrame(rejected, columns=["station", "reason", "count"])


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
    ztd_range_m: tuple[float, float] = (1.0, 3.0),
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
    coords = read_station_coordinates(stations_csv)
    by_site: dict[str, list[pd.DataFrame]] = {}
    for p in sorted(map(Path, paths)):
        df = read_plt(p)
        by_site.setdefault(df.attrs["site"], []).append(df)
    if not by_site:
        raise InputError(str(stations_csv), "no SuomiNet file given")
    return grid_fleet(
        {k: pd.concat(v, ignore_index=True) for k, v in by_site.items()},
        coords,
        sample_interval_s=sample_interval_s,
        offset_s=offset_s,
        pressure_range_hpa=pressure_range_hpa,
        barometer_faults=barometer_faults,
        outlier_window_s=outlier_window_s,
        outlier_k=outlier_k,
        ztd_range_m=ztd_range_m,
        source="SuomiNet (UCAR) .plt files",
    )


def _product(path: Path) -> tuple[pd.DataFrame, pd.DataFrame, float | None]:
    """One network product file: its epochs (with each row's file centre, ``centre``), coordinates, sampling."""
    if is_ngl(path):
        site, sol, coords = read_ngl(path)
        return sol, coords, 300.0
    if is_bernese(path):
        sol = read_bernese_trp(path)
        t = sol["time"].to_numpy()
        return sol.assign(centre=t.min() + (t.max() - t.min()) / 2), pd.DataFrame(), None
    f = read_sinex_tro(path)
    a, b = f.interval
    centre = a + (b - a) / 2 if a is not None else np.datetime64("NaT", "ns")
    return f.solution.assign(centre=centre), f.coords, f.sampling_s


def _step(tables: list[pd.DataFrame], stated: set, where: str) -> float:
    """The grid step: the one sampling interval the files state, else the median epoch spacing."""
    if len(stated) > 1:
        raise InputError(where, f"the files state sampling intervals {sorted(stated)} s: one run takes one")
    if stated:
        return float(stated.pop())
    dts = [np.diff(np.unique(g["time"].to_numpy())) for t in tables for _, g in t.groupby("station")]
    dts = np.concatenate([d for d in dts if d.size]) if dts else np.zeros(0)
    if not dts.size:
        raise InputError(where, "no sampling interval stated and too few epochs to tell it")
    return float(np.median(dts) / np.timedelta64(1, "s"))


def network_fleet(
    paths: Iterable[str | os.PathLike],
    stations_csv: str | os.PathLike | None = None,
    *,
    sample_interval_s: float | None = None,
    outlier_k: float = 6.0,
    ztd_range_m: tuple[float, float] = (1.0, 3.0),
) -> tuple[xr.Dataset, pd.DataFrame]:
    """Network products as one fleet dataset: troposphere SINEX (1.00 and 2.00, daily and weekly, gzipped or
    not), NGL station-year archives and Bernese ``.TRP`` files, mixed in one run.

    Each file is read by its own description (:mod:`tropobound.io.sinex`, :mod:`tropobound.io.networks`).
    The same station and epoch in several files (day boundaries, overlapping weeks, several analysis
    centres) is resolved by one rule (:func:`~tropobound.io.sinex.resolve_duplicates`): the estimate of the
    file whose solution interval is centred nearest the epoch; the others are counted per station as
    ``duplicate_file`` in the rejections. Coordinates come from ``stations_csv`` when given (the project's
    csv or NGL's ``llh`` list, :func:`~tropobound.io.networks.read_station_coordinates`), else from the
    files (Bernese files carry none). The grid step is the files' sampling interval unless given (files
    that disagree are an error); epochs are whole multiples of it from 00:00.
    """
    read = [(Path(p), *_product(Path(p))) for p in sorted(map(Path, paths))]
    if not read:
        raise InputError("ztd.files", "no network product file given")
    where = str(read[0][0])
    tables = [r[1] for r in read]
    step = sample_interval_s or _step(tables, {r[3] for r in read if r[3]}, where)
    kept, dropped = resolve_duplicates(tables)
    if stations_csv:
        coords = read_station_coordinates(stations_csv)
    else:
        coords = pd.concat([r[2] for r in read if len(r[2])]) if any(len(r[2]) for r in read) else pd.DataFrame()
        if "site_code" in coords:  # a 1.00 file's 4-character code is the same site as a 2.00 file's long one
            long = coords["site_code"].fillna("").str.len() > 4
            codes = coords[long].groupby(level=0)["site_code"].unique()
            clash = codes[codes.map(len) > 1]
            if len(clash):
                raise InputError(
                    "ztd.files",
                    f"site codes {' and '.join(clash.iloc[0])} in different files give one id",
                    clash.index[0],
                )
            coords = pd.concat([coords[long], coords[~long]])  # the long code kept
        coords = coords[~coords.index.duplicated(keep="first")]
    missing = sorted(set(kept["station"]) - set(coords.index))
    if missing:
        raise InputError(
            stations_csv or where,
            "no coordinates for these stations (Bernese files carry none: give ztd.stations_csv)",
            station=", ".join(missing),
        )
    by_site = {s: g[["time", "ztd_mm"]].reset_index(drop=True) for s, g in kept.groupby("station")}
    ds, rejected = grid_fleet(
        by_site,
        coords,
        sample_interval_s=step,
        outlier_k=outlier_k,
        ztd_range_m=ztd_range_m,
        source="network troposphere products",
    )
    extra = pd.DataFrame({"station": dropped.index, "reason": "duplicate_file", "count": dropped.to_numpy()})
    rejected = pd.concat([rejected, extra[extra["count"] > 0]], ignore_index=True).sort_values(["station", "reason"])
    if "site_code" in coords:
        ds = ds.assign_coords(
            site_code=("station", coords.loc[ds["station"].values, "site_code"].fillna("").to_numpy(str))
        )
        ds["site_code"].attrs["long_name"] = "the product's site code"
    return ds, rejected.reset_index(drop=True)


#: The name the SINEX reader had before the other products joined it.
sinex_fleet = network_fleet


def is_sinex(path: str | os.PathLike) -> bool:
    """Troposphere SINEX by name: ``.TRO`` or ``.tro``, optionally gzipped."""
    name = Path(path).name.lower()
    return name.endswith(".tro") or name.endswith(".tro.gz")


def ztd_station_ids(paths: Iterable[str | os.PathLike]) -> list[str]:
    """Station ids of measured-delay files, for building the DAG (products are parsed)."""
    ids = set()
    for p in paths:
        if is_ngl(p):  # the station is the archive's name (its reader checks every member against it)
            ids.add(ngl_station(p))
        elif is_bernese(p):
            ids |= set(read_bernese_trp(p)["station"])
        elif is_sinex(p):
            ids |= set(read_sinex_tro(p).solution["station"])
        else:
            m = _NAME.match(Path(p).name)
            if not m:
                raise InputError(
                    p,
                    "not a measured-delay file: SuomiNet .plt, troposphere SINEX (.TRO), NGL (SITE.YYYY.trop.zip) "
                    "or Bernese (.TRP)",
                )
            ids.add(m["site"].upper())
    return check_ids(sorted(ids), "ztd.files")


def read_ztd_files(paths: list, stations_csv: str | None = None, **kw) -> tuple[xr.Dataset, pd.DataFrame]:
    """SuomiNet files, or network products (SINEX, NGL, Bernese; these mixed), to one fleet dataset."""
    products = {bool(is_sinex(p) or is_ngl(p) or is_bernese(p)) for p in paths}
    if len(products) != 1:
        raise InputError(str(paths[0]), "SuomiNet files and network products in one run: give one kind")
    if products == {True}:
        return network_fleet(paths, stations_csv, **{k: kw[k] for k in ("outlier_k", "ztd_range_m") if k in kw})
    if not stations_csv:
        raise InputError(str(paths[0]), "SuomiNet files need station coordinates (config ztd.stations_csv)")
    return suominet_fleet(paths, stations_csv, **kw)
