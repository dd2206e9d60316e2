"""Readers of measured zenith total delays (ZTD), and the gridding of per-station tables.

SuomiNet ``.plt`` files, network products (:func:`product_rows`, :mod:`tropobound.io.sinex`,
:mod:`tropobound.io.networks`), and :func:`grid_fleet` (the stage that runs it over a network is
:mod:`tropobound.stages.gridding`).

The grid is one uniform time axis for the fleet. Every epoch that is not kept is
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
from collections.abc import Mapping
from pathlib import Path

import bottleneck as bn
import numpy as np
import pandas as pd
import xarray as xr

from tropobound.errors import InputError
from tropobound.io.networks import is_bernese, is_ngl, read_bernese_trp, read_ngl
from tropobound.io.rtklib import is_rtklib_stat, read_rtklib_stat
from tropobound.io.sinex import ecef_to_geodetic, is_sinex, read_sinex_tro

__all__ = [
    "MINUTE",
    "PLT_NAME",
    "UNKNOWN_FILE",
    "read_plt",
    "is_plt",
    "robust_outliers",
    "grid_fleet",
    "product_rows",
    "read_sinex_tro",
    "ecef_to_geodetic",
]

#: A SuomiNet file's name: ``{SITE}dy_{YEAR}.plt`` or ``{SITE}hr_{YEAR}.plt``, optionally gzipped.
PLT_NAME = re.compile(r"^(?P<site>[A-Za-z0-9]{4})(?P<kind>dy|hr)_(?P<year>\d{4})\.plt(\.gz)?$")
#: What a file of none of the read kinds is told.
UNKNOWN_FILE = (
    "not a measured-delay file: SuomiNet .plt, troposphere SINEX (.TRO), NGL (SITE.YYYY.trop.zip), Bernese (.TRP) "
    "or RTKLIB solution status (SITE.pos.stat)"
)


MINUTE = np.timedelta64(60, "s")
_MET = ("pressure_hpa", "temp_c", "rh_pct")
#: Column of the tables -> variable of the gridded dataset and its attributes.
_VARIABLES = {
    "ztd_mm": ("ztd", {"units": "mm", "long_name": "zenith total delay"}),
    "pressure_hpa": ("pressure", {"units": "hPa", "long_name": "surface pressure"}),
    "temp_c": ("temperature", {"units": "degC", "long_name": "surface temperature"}),
    "rh_pct": ("relative_humidity", {"units": "%", "long_name": "surface relative humidity"}),
}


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
    m = PLT_NAME.match(path.name)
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
    median over the whole series (NaN ignored). The running median is centred
    as pandas centres a rolling window (``rolling(window, center=True,
    min_periods=max(window // 4, 1)).median()``, equal to it), computed by
    :func:`bottleneck.move_median`.
    """
    half = (window - 1) // 2
    med = bn.move_median(np.r_[x, np.full(half, np.nan)], window, min_count=max(window // 4, 1))[half:]
    dev = x - med
    mad = np.nanmedian(np.abs(dev - np.nanmedian(dev)))
    if not mad > 0:
        return np.zeros(x.size, bool)
    return np.abs(dev) > k * 1.4826 * mad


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
    span: tuple[np.datetime64, np.datetime64] | None = None,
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
    span : (numpy.datetime64, numpy.datetime64), optional
        The grid's first year start and the end (exclusive; the grid starts
        ``offset_s`` after the first): by default 1 January of the first
        epoch's year to 1 January after the last one's. A batch of a scattered
        read is given the fleet's (:mod:`tropobound.stages.gridding`).

    The meteorology (``pressure``, ``temperature``, ``relative_humidity``) is
    on the grid when a table has any of it (SuomiNet); products without
    meteorology give ``ztd`` alone. Other parameters are those of
    :func:`tropobound.stages.gridding.suominet_fleet`.
    """
    step = np.timedelta64(int(sample_interval_s * 1e9), "ns")
    y0, y1 = _grid_span(by_site, span)
    start = y0 + np.timedelta64(int(offset_s * 1e9), "ns")
    grid = np.arange(start, y1, step)
    sites = sorted(by_site)
    has_met = any(c in d for d in by_site.values() for c in _MET)
    cols = ("ztd_mm", *(_MET if has_met else ()))
    vals = {k: np.full((len(sites), grid.size), np.nan) for k in cols}
    rejected = []
    for i, site in enumerate(sites):
        if site not in coords.index:
            raise InputError(source, "no coordinates for this station", station=site)
        count: Counter = Counter()
        df = _on_grid(by_site[site], cols, start, step, count)
        for c in cols:
            vals[c][i, df["k"].to_numpy()] = df[c].to_numpy()
        window = max(int(outlier_window_s / sample_interval_s), 3)
        _screen_delay(vals["ztd_mm"][i], ztd_range_m, window, outlier_k, count, source=source, site=site)
        if has_met:
            met_bad = _met_faults(
                grid,
                vals["pressure_hpa"][i],
                (pressure_range_hpa or {}).get(site),
                (barometer_faults or {}).get(site, []),
                count,
            )
            for c in cols[1:]:
                vals[c][i, met_bad] = np.nan
        rejected += [{"station": site, "reason": r, "count": n} for r, n in sorted(count.items())]
    ds = _grid_dataset(vals, sites, grid, coords, source)
    return ds, pd.DataFrame(rejected, columns=["station", "reason", "count"])


def _grid_span(by_site: Mapping[str, pd.DataFrame], span) -> tuple[np.datetime64, np.datetime64]:
    """Return the grid's first year start and its end: ``span``, or the whole years of the epochs."""
    if span is None:
        t_all = pd.concat([d["time"] for d in by_site.values()])
        span = (
            np.datetime64(f"{pd.Timestamp(t_all.min()).year}-01-01T00:00:00", "ns"),
            np.datetime64(f"{pd.Timestamp(t_all.max()).year + 1}-01-01T00:00:00", "ns"),
        )
    return tuple(np.datetime64(t, "ns") for t in span)


def _on_grid(table: pd.DataFrame, cols: tuple, start, step, count: Counter) -> pd.DataFrame:
    """Return a site's epochs with their grid index ``k``: missing, off-grid and duplicate epochs counted and dropped.

    An epoch more than 2 min (or a tenth of the step) off the grid is rejected; duplicates that agree
    collapse to one (``duplicate``), duplicates that disagree are all rejected (``duplicate_conflict``).
    """
    df = table.copy()
    for c in cols:
        if c not in df:
            df[c] = np.nan
    count["missing"] += int(df["ztd_mm"].isna().sum())
    t = df["time"].to_numpy()
    k = np.round((t - start) / step).astype(np.int64)
    off_grid = np.abs(t - (start + k * step)) > min(2 * MINUTE, step / 10)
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
    return df


def _screen_delay(z: np.ndarray, ztd_range_m, window: int, k: float, count: Counter, *, source, site) -> None:
    """Set implausible delays (outside ``ztd_range_m``) and then robust outliers to NaN in place, counted.

    A station whose every delay is implausible (wrong units, say) or that is left with none is an error.
    """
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
    out = robust_outliers(z, window, k)
    count["outlier"] += int(out.sum())
    z[out] = np.nan


def _met_faults(grid: np.ndarray, p: np.ndarray, p_range, faults, count: Counter) -> np.ndarray:
    """Mask of epochs whose meteorology is rejected: pressure outside ``p_range`` (hPa) or in a barometer fault."""
    bad = np.zeros(grid.size, bool)
    if p_range:
        lo, hi = p_range
        out = np.isfinite(p) & ((p < lo) | (p > hi))
        count["pressure_range"] += int(out.sum())
        bad |= out
    for a, b in faults:
        win = (grid >= np.datetime64(a)) & (grid < np.datetime64(b)) & np.isfinite(p)
        count["barometer_fault"] += int(win.sum())
        bad |= win
    return bad


def _grid_dataset(vals: dict, sites: list[str], grid: np.ndarray, coords: pd.DataFrame, source: str) -> xr.Dataset:
    """Return the gridded fleet with its CF attributes and station coordinates."""
    at = coords.loc[sites]
    return xr.Dataset(
        {name: (("station", "time"), vals[col], attrs) for col, (name, attrs) in _VARIABLES.items() if col in vals},
        coords={
            "station": ("station", np.array(sites, dtype=object)),
            "time": ("time", grid),
            "lat": ("station", at["lat_deg"].to_numpy(float), {"units": "degrees_north"}),
            "lon": ("station", at["lon_deg"].to_numpy(float), {"units": "degrees_east"}),
            "height": ("station", at["height_m"].to_numpy(float), {"units": "m", "long_name": "ellipsoidal height"}),
        },
        attrs={"Conventions": "CF-1.8", "source": source},
    )


def is_plt(path: str | os.PathLike) -> bool:
    """Whether the path is a SuomiNet file by its suffix, ``.plt`` or ``.plt.gz`` (:func:`read_plt` checks the rest)."""
    return Path(path).name.lower().endswith((".plt", ".plt.gz"))


def product_rows(path: str | os.PathLike) -> tuple[pd.DataFrame, pd.DataFrame, float | None]:
    """One network product file (SINEX_TRO, NGL, Bernese) or a processor's own (RTKLIB's solution status).

    Its epochs (``station``, ``time``, ``ztd_mm``, ..., and each row's file centre, ``centre``), the coordinates it
    gives (indexed by station), its stated sampling interval (s, None when it states none).
    """
    path = Path(path)
    if is_ngl(path):
        site, sol, coords = read_ngl(path)
        return sol, coords, 300.0
    if is_rtklib_stat(path):
        sol, coords = read_rtklib_stat(path)
        t = sol["time"].to_numpy()
        return sol.assign(centre=t.min() + (t.max() - t.min()) / 2), coords, None
    if is_bernese(path):
        sol = read_bernese_trp(path)
        t = sol["time"].to_numpy()
        return sol.assign(centre=t.min() + (t.max() - t.min()) / 2), pd.DataFrame(), None
    if not is_sinex(path):
        raise InputError(path, UNKNOWN_FILE)
    f = read_sinex_tro(path)
    a, b = f.interval
    centre = a + (b - a) / 2 if a is not None else np.datetime64("NaT", "ns")
    return f.solution.assign(centre=centre), f.coords, f.sampling_s
