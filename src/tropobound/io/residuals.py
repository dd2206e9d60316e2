"""Input contract for residual files and validation on read (the writers are in :mod:`tropobound.io.files`).

The contract (also in the README):

* a netCDF file with dimensions ``station`` and ``time``;
* a float variable (default ``residual``) on ``(station, time)`` with a
  ``units`` attribute of ``m``, ``cm`` or ``mm`` (converted to m on read);
* coordinate ``station``: unique string ids following :mod:`tropobound.ids`;
* coordinate ``time``: datetime64, strictly increasing, one uniform step;
  missing epochs are NaN;
* per-station ``lat``, ``lon`` (degrees) and ``height`` (m);
* magnitudes within :class:`Plausibility`.

Anything else raises :class:`~tropobound.errors.InputError`, whose message names
the file, the station where it applies, and the problem.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from tropobound.config_types import ValidationSection
from tropobound.errors import InputError
from tropobound.ids import check_ids
from tropobound.io.cf import COORDINATE_ATTRS, conform
from tropobound.spectral.acf import lagged_products, sample_interval_s
from tropobound.units import UNIT_SCALE

__all__ = [
    "Plausibility",
    "sample_interval_s",
    "fleet_index",
    "station_ids",
    "validate_residuals",
    "check_plausible",
    "check_lag_pairs",
    "check_bias_windows",
    "open_residuals",
    "validate_source",
    "open_validated",
    "station_chunk",
    "validated_dataset",
    "POSITION_ATTRS",
    "open_source",
    "is_zarr",
    "source_label",
    "check_values",
    "gap_summary",
]

log = logging.getLogger("tropobound")


#: The ``validation`` section's defaults.
_VALIDATION = ValidationSection()


@dataclass(frozen=True)
class Plausibility:
    """Physical limits on tropospheric residuals (m), beyond which the input is refused.

    A residual is a zenith delay minus a model of it; the whole zenith delay is
    about 2.3 m at sea level (2.0 to 2.7 m anywhere on Earth), and residuals of
    a working model are centimetres. So a sample beyond ``max_abs_m`` or a
    station whose robust standard deviation (1.4826 times the median absolute
    deviation) exceeds ``max_robust_sd_m`` is not a residual (wrong units, a
    ZTD given as a residual, corrupt data) and is an error; so is a robust
    standard deviation below ``min_robust_sd_m`` (3 mm: zenith-delay residuals
    scatter by more, a delay estimate's own noise being a few mm), which is what
    residuals in metres labelled cm or mm look like (100 or 1000 times too small:
    a bound fitted to them would be unsafe by as much).
    """

    max_abs_m: float = _VALIDATION.max_abs_m
    max_robust_sd_m: float = _VALIDATION.max_robust_sd_m
    min_robust_sd_m: float = _VALIDATION.min_robust_sd_m

    @classmethod
    def from_config(cls, validation: ValidationSection) -> Plausibility:
        """From the ``validation`` section of the configuration."""
        return cls(validation.max_abs_m, validation.max_robust_sd_m, validation.min_robust_sd_m)


def is_zarr(path: str | os.PathLike) -> bool:
    """Whether the path is a zarr store: a directory with zarr metadata (v2 ``.zgroup``, v3 ``zarr.json``)."""
    p = Path(path)
    return p.is_dir() and ((p / ".zgroup").exists() or (p / "zarr.json").exists())


def open_source(path: str | os.PathLike | list) -> xr.Dataset:
    """Open a residual source lazily: one netCDF file, a zarr store, or a list of netCDF files.

    Nothing but the coordinates is read here. A list (one file per station,
    or per year, or both) is combined by its coordinates
    (:func:`xarray.open_mfdataset`); per-station positions are taken from
    the first file that has them.
    """
    if isinstance(path, (list, tuple)):
        if len(path) == 1:
            return open_source(path[0])
        for p in path:
            if not Path(p).exists():
                raise InputError(p, "file does not exist")
        try:
            return xr.open_mfdataset(
                [str(p) for p in path],
                engine="netcdf4",
                combine="by_coords",
                data_vars="minimal",
                coords="minimal",
                compat="override",
                join="outer",
                chunks={},
            )
        except Exception as exc:
            raise InputError(
                source_label(path),
                f"the files do not combine into one fleet by their station and time coordinates "
                f"({type(exc).__name__}: {exc})",
            ) from exc
    p = Path(path)
    if not p.exists():
        raise InputError(path, "file does not exist")
    try:
        if is_zarr(p):
            return xr.open_zarr(p, consolidated=None)
        return xr.open_dataset(p, engine="netcdf4")
    except Exception as exc:  # netCDF4/HDF5/zarr raise many types for corrupt stores
        raise InputError(path, f"cannot be read as netCDF or zarr ({type(exc).__name__}: {exc})") from exc


def source_label(path: str | os.PathLike | list) -> str:
    """How errors name a residual source: the file, or the first of a set and how many."""
    if isinstance(path, (list, tuple)):
        return str(path[0]) if len(path) == 1 else f"{path[0]} (and {len(path) - 1} more files)"
    return str(path)


def fleet_index(path: str | os.PathLike) -> tuple[list[str], float]:
    """Station ids and sample interval (s) of a residual file, reading only its coordinates.

    For building the DAG: the ids are checked against :mod:`tropobound.ids`
    (they become file names) and the time coordinate against the contract.
    """
    label = source_label(path)
    with open_source(path) as ds:
        if "station" not in ds.coords and "station" not in ds.variables:
            raise InputError(label, "no 'station' coordinate")
        ids = check_ids(ds["station"].values, label)
        if "time" not in ds.variables:
            raise InputError(label, "no 'time' coordinate")
        dt = _check_time(label, ds["time"])
    return ids, dt


def station_ids(path: str | os.PathLike) -> list[str]:
    """Station ids of a residual file (see :func:`fleet_index`)."""
    return fleet_index(path)[0]


def _check_time(path, t: xr.DataArray) -> float:
    if not np.issubdtype(t.dtype, np.datetime64):
        units = t.attrs.get("units") or t.encoding.get("units")
        calendar = t.attrs.get("calendar") or t.encoding.get("calendar")
        if units and calendar and str(calendar).lower() not in ("standard", "gregorian", "proleptic_gregorian"):
            raise InputError(
                path,
                f"'time' has units {units!r} in the {calendar!r} calendar, whose dates are not real epochs: "
                "GNSS residuals need the standard (Gregorian) calendar; convert the time axis",
            )
        if units:
            raise InputError(path, f"'time' has units {units!r}, which do not decode to dates (dtype {t.dtype})")
        raise InputError(path, f"'time' is not datetime64 (dtype {t.dtype}); give CF units such as 'seconds since ...'")
    v = t.values.astype("datetime64[ns]")
    if v.size < 2:
        raise InputError(path, "fewer than two epochs")
    if np.isnat(v).any():
        raise InputError(path, f"'time' has missing values (first at index {int(np.flatnonzero(np.isnat(v))[0])})")
    d = np.diff(v).astype(np.int64)
    if (d == 0).any():
        i = int(np.flatnonzero(d == 0)[0])
        raise InputError(path, f"duplicate timestamps: {v[i + 1]} at index {i + 1} repeats index {i}")
    if (d < 0).any():
        i = int(np.flatnonzero(d < 0)[0])
        raise InputError(path, f"decreasing timestamps: {v[i + 1]} at index {i + 1} is before {v[i]}")
    if (d != d[0]).any():
        i = int(np.flatnonzero(d != d[0])[0])
        raise InputError(
            path,
            f"irregular time step: {d[i] / 1e9:g} s between index {i} and {i + 1}, expected {d[0] / 1e9:g} s "
            "(put missing epochs on the grid as NaN)",
        )
    return d[0] / 1e9


def _check_header(ds: xr.Dataset, path: str | os.PathLike, variable: str):
    """Return the contract's checks that need no residual values: dimensions, variable, units, time, ids, positions."""
    for dim in ("station", "time"):
        if dim not in ds.dims:
            raise InputError(path, f"missing dimension '{dim}' (dimensions are {list(ds.dims)})")
    if variable not in ds.variables:
        raise InputError(path, f"missing variable '{variable}' (variables are {sorted(map(str, ds.data_vars))})")
    da = ds[variable]
    if set(da.dims) != {"station", "time"}:
        raise InputError(path, f"variable '{variable}' has dimensions {da.dims}, expected ('station', 'time')")
    if not np.issubdtype(da.dtype, np.floating):
        raise InputError(path, f"variable '{variable}' is {da.dtype}, expected a float type")
    units = da.attrs.get("units")
    if units is None:
        raise InputError(path, f"variable '{variable}' has no 'units' attribute (expected m, cm or mm)")
    if str(units).strip().lower() not in UNIT_SCALE:
        raise InputError(path, f"variable '{variable}' has unknown units '{units}' (expected m, cm or mm)")
    dt = _check_time(path, ds["time"])
    ids = check_ids(ds["station"].values, path)
    lat, lon, hgt = _check_positions(ds, path, ids)
    return da, units, dt, ids, (lat, lon, hgt)


def _check_positions(ds: xr.Dataset, path: str | os.PathLike, ids: list[str]) -> tuple[np.ndarray, ...]:
    """Each station's ``lat``, ``lon`` (degrees) and ``height`` (m), present, one per station and on the Earth."""
    for c in ("lat", "lon", "height"):
        if c not in ds.variables:
            raise InputError(path, f"missing per-station coordinate '{c}'")
        if ds[c].dims != ("station",):
            raise InputError(path, f"'{c}' has dimensions {ds[c].dims}, expected ('station',)")
    lat, lon, hgt = (ds[c].values.astype(float) for c in ("lat", "lon", "height"))
    for name, vals, lo, hi in (("lat", lat, -90, 90), ("lon", lon, -180, 360), ("height", hgt, -1000, 10000)):
        bad = ~np.isfinite(vals) | (vals < lo) | (vals > hi)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(path, f"'{name}' = {float(vals[i]):g} is outside [{lo}, {hi}]", station=ids[i])
    return lat, lon, hgt


def check_values(
    x: np.ndarray,
    ids: list[str],
    times: np.ndarray,
    dt: float,
    path: str | os.PathLike,
    units: str,
    min_valid: int | Callable[[float], int] = 2,
    max_lag: int | Callable[[float], int] | None = None,
    plausibility: Plausibility | None = Plausibility(),
    bias_window: int | Callable[[float], int] | None = None,
) -> tuple[np.ndarray, list[str]]:
    """Return the contract's checks of the values of some stations (``x`` on station x time, file units).

    Returns the values in m and the plausibility warnings; raises
    :class:`InputError` naming the file and the station. Station by
    station, so a fleet is checked one chunk of stations at a time.
    """
    x = x * UNIT_SCALE[str(units).strip().lower()]
    inf = np.isinf(x)
    if inf.any():
        s, k = np.argwhere(inf)[0]
        raise InputError(path, f"infinite value at {times[k]}", station=ids[s])
    valid = np.isfinite(x)
    n_valid = valid.sum(axis=1)
    if callable(min_valid):
        min_valid = int(min_valid(dt))
    for s in np.flatnonzero(n_valid < min_valid):
        raise InputError(
            path,
            f"only {int(n_valid[s])} valid samples; the configured window needs at least {min_valid}",
            station=ids[s],
        )
    warnings = check_plausible(x, ids, path, units, plausibility) if plausibility is not None else []
    if max_lag is not None:
        K = int(max_lag(dt)) if callable(max_lag) else int(max_lag)
        check_lag_pairs(valid, min(K, x.shape[1] - 1), dt, ids, path)
    if bias_window is not None:
        check_bias_windows(valid, int(bias_window(dt)) if callable(bias_window) else int(bias_window), dt, ids, path)
    return x, warnings


def residual_encoding(n_times: int) -> dict:
    """Return the netCDF4 encoding of ``residual`` in a store written here (the validated copy, the synthetic fleet).

    float64, lossless, one chunk per station's whole record of ``n_times``
    epochs (a batch reads only its stations), not deflated: lossless
    compression does not pay on noise-like float64 (on the default fleet
    zlib level 1 saves 14 % of the size at 25 times the write time, 35 ms a
    station-year; zstd level 1 saves 5 %).
    """
    return {"zlib": False, "chunksizes": (1, int(n_times)), "_FillValue": np.nan}


#: CF attributes of the per-station position coordinates (the contract's ``lat``, ``lon``, ``height``).
POSITION_ATTRS = {c: COORDINATE_ATTRS[c] for c in ("lat", "lon", "height")}


def validated_dataset(
    x, attrs: Mapping, units: str, ids: list[str], times: np.ndarray, positions: tuple, source: str, dt: float
) -> xr.Dataset:
    """Return the validated residuals as the workflow stores them: ``residual`` in m on ``(station, time)``.

    ``x`` (numpy or dask, or a lazily read :class:`xarray.Variable` on
    ``(station, time)``, already in m), the source variable's ``attrs`` and
    ``units``; CF time series (``featureType``, ``cf_role`` on the ids).
    """
    var = x if isinstance(x, xr.Variable) else xr.Variable(("station", "time"), x)
    var = var.copy(deep=False)
    var.attrs = {
        "units": "m",
        "long_name": attrs.get("long_name", "tropospheric residual"),
        "source_units": str(units),
    }
    return xr.Dataset(
        {"residual": var},
        coords={
            "station": (
                "station",
                np.array(ids, dtype=object),
                {"long_name": "station id", "cf_role": "timeseries_id"},
            ),
            "time": ("time", times.astype("datetime64[ns]"), {"long_name": "time", "standard_name": "time"}),
            **{c: ("station", v, POSITION_ATTRS[c]) for c, v in zip(("lat", "lon", "height"), positions)},
        },
        attrs={"Conventions": "CF-1.8", "featureType": "timeSeries", "source": str(source), "sample_interval_s": dt},
    )


def validate_residuals(
    ds: xr.Dataset,
    path: str | os.PathLike,
    variable: str = "residual",
    min_valid: int | Callable[[float], int] = 2,
    max_lag: int | Callable[[float], int] | None = None,
    plausibility: Plausibility | None = Plausibility(),
    bias_window: int | Callable[[float], int] | None = None,
) -> xr.Dataset:
    """Check a residual dataset against the contract and normalise it.

    Parameters
    ----------
    ds : xarray.Dataset
        As opened from ``path``.
    path : path-like
        For error messages.
    variable : str
        Name of the residual variable.
    min_valid : int or callable
        Fewest valid (finite) samples a station may have, or a function of
        the sample interval (s) that returns it.
    max_lag : int or callable, optional
        The lag range of the window, samples (or a function of the sample
        interval that returns it): every station must have at least one pair
        of valid samples at every lag up to it, or Eq. 13 has no estimate.
    plausibility : Plausibility or None
        Physical limits on the values (None: no check). Warnings (a spread
        too small) are logged and kept in the attribute
        ``plausibility_warnings``.
    bias_window : int or callable, optional
        The bias check's window (T1), samples (or a function of the sample
        interval): every station must have a window of it with half its
        samples valid (:func:`check_bias_windows`).

    Returns
    -------
    xarray.Dataset
        ``residual`` in m (float64) on ``(station, time)`` with ``lat``,
        ``lon``, ``height`` coordinates on ``station``.

    Raises
    ------
    InputError
    """
    da, units, dt, ids, (lat, lon, hgt) = _check_header(ds, path, variable)
    x = da.transpose("station", "time").values.astype(float)
    x, warnings = check_values(
        x, ids, ds["time"].values, dt, path, str(units), min_valid, max_lag, plausibility, bias_window=bias_window
    )
    out = validated_dataset(x, da.attrs, units, ids, ds["time"].values, (lat, lon, hgt), path, dt)
    if warnings:
        out.attrs["plausibility_warnings"] = "; ".join(warnings)
    return out


def check_plausible(
    x: np.ndarray, ids: list[str], path: str | os.PathLike, units: str, limits: Plausibility
) -> list[str]:
    """Refuse values outside ``limits`` (:class:`Plausibility`); return the warnings.

    ``x`` is in m on (station, time), NaN for missing; ``units`` are those the
    file gave, named in the messages.
    """
    absx = np.abs(x)  # finite or NaN (infinities are refused before), each station with valid samples
    for s in np.flatnonzero(np.nanmax(absx, axis=1) > limits.max_abs_m):
        k = int(np.nanargmax(absx[s]))
        raise InputError(
            path,
            f"residual {x[s, k]:.6g} m (file units {units!r}) at sample {k} is beyond "
            f"validation.max_abs_m = {limits.max_abs_m:g} m: larger than a whole zenith delay; "
            "are the units right?",
            station=ids[s],
        )
    med = np.nanmedian(x, axis=1, keepdims=True)
    rsd = 1.4826 * np.nanmedian(np.abs(x - med), axis=1)
    for s in np.flatnonzero(rsd > limits.max_robust_sd_m):
        raise InputError(
            path,
            f"robust standard deviation {rsd[s]:.4g} m (file units {units!r}) exceeds "
            f"validation.max_robust_sd_m = {limits.max_robust_sd_m:g} m: not a tropospheric "
            "residual; are the units right?",
            station=ids[s],
        )
    for s in np.flatnonzero(rsd < limits.min_robust_sd_m):
        raise InputError(
            path,
            f"robust standard deviation {1e3 * rsd[s]:.3g} mm (file units {units!r}) is below "
            f"validation.min_robust_sd_m = {1e3 * limits.min_robust_sd_m:g} mm, less than any zenith-delay "
            "residual scatters (the delay estimate's own noise is a few mm): are the units right (metres "
            "labelled cm or mm)? Set validation.min_robust_sd_m lower (0 to accept) if the data are right",
            station=ids[s],
        )
    return []


def check_bias_windows(valid: np.ndarray, window: int, dt: float, ids: list[str], path: str | os.PathLike) -> None:
    """Refuse a station with no window of ``window`` samples (T1) half valid.

    The bias bound (the largest mean over such a window, :func:`tropobound.noise.bias.window_mean_max`) cannot be formed
    for it.
    """
    w = max(1, min(int(window), valid.shape[1]))
    c = np.concatenate([np.zeros((valid.shape[0], 1), np.int64), np.cumsum(valid, axis=1)], axis=1)
    best = (c[:, w:] - c[:, :-w]).max(axis=1)
    for s in np.flatnonzero(best < max(1, w // 2)):
        raise InputError(
            path,
            f"no window of T1 ({w} samples of {dt:g} s) has half its samples valid (at most {int(best[s])}; "
            f"{100 * (1 - valid[s].mean()):.0f} % of the epochs are missing): the bias over T1 cannot be bounded; "
            "drop the station or fill its record",
            station=ids[s],
        )


def check_lag_pairs(valid: np.ndarray, max_lag: int, dt: float, ids: list[str], path: str | os.PathLike) -> None:
    """Refuse a station without a pair of valid samples at some lag ``0..max_lag`` (Eq. 13 needs each)."""
    # lag k has at least (N - k) - 2 (missing samples) valid pairs: stations with few gaps need no transform
    n_miss = valid.shape[1] - valid.sum(axis=1)
    doubt = np.flatnonzero(valid.shape[1] - max_lag - 2 * n_miss < 1)
    if not doubt.size:
        return
    valid, ids = valid[doubt], [ids[s] for s in doubt]
    pairs = np.rint(lagged_products(valid.astype(float), max_lag=max_lag))
    for s in np.flatnonzero((pairs < 0.5).any(axis=1)):
        k = int(np.flatnonzero(pairs[s] < 0.5)[0])
        raise InputError(
            path,
            f"no pair of valid samples at lag {k} ({k * dt:g} s); the window needs valid pairs "
            f"at every lag up to T2 ({max_lag} samples): the gaps fall on a regular pattern",
            station=ids[s],
        )


def open_residuals(
    path: str | os.PathLike,
    variable: str = "residual",
    min_valid: int | Callable[[float], int] = 2,
    max_lag: int | Callable[[float], int] | None = None,
    plausibility: Plausibility | None = Plausibility(),
) -> xr.Dataset:
    """Open, validate and normalise a residual file (see :func:`validate_residuals`)."""
    with open_source(path) as ds:
        try:
            ds.load()
        except Exception as exc:
            raise InputError(path, f"data cannot be read ({type(exc).__name__}: {exc})") from exc
        return validate_residuals(ds, path, variable, min_valid, max_lag, plausibility)


def validate_source(
    path: str | os.PathLike | list,
    copy_to: str | os.PathLike | None = None,
    variable: str = "residual",
    min_valid: int | Callable[[float], int] = 2,
    max_lag: int | Callable[[float], int] | None = None,
    plausibility: Plausibility | None = Plausibility(),
    chunk_stations: int = 64,
    bias_window: int | Callable[[float], int] | None = None,
    check_interval: Callable[[float], None] | None = None,
    map_chunks: Callable[[Callable, list], list] | None = None,
) -> tuple[xr.Dataset, list[str]]:
    """Validate a residual source one chunk of stations at a time, and write its validated copy if asked.

    The contract of :func:`validate_residuals`, for sources larger than
    memory: the coordinates are checked first, then ``chunk_stations``
    stations at a time are read and checked; memory holds one chunk. With
    ``copy_to`` each checked chunk is also written (in m, float64, chunked
    one station by the whole record: :func:`residual_encoding`) to a
    temporary file renamed at the end. A station that breaks the contract
    raises :class:`InputError` naming it, and leaves no copy. Without a copy
    the chunks may be checked side by side (``map_chunks``).

    Parameters
    ----------
    path : path-like or list of path-like
        A netCDF file, a zarr store, or a list of netCDF files that together
        make the fleet (:func:`open_source`).
    copy_to : path-like, optional
        The validated copy (netCDF4); without it nothing is written (the
        stages read the source through :func:`open_validated`).
    chunk_stations : int
        Stations read and checked at once.
    check_interval : callable, optional
        Called with the sample interval (s) once the coordinates are checked,
        before any value is read (e.g. the window's check); raises to refuse.
    map_chunks : callable, optional
        ``map_chunks(f, starts)`` calls ``f`` on every chunk's first station,
        e.g. :func:`tropobound.stages.parallel.fan_out` with threads (the reads
        are serialised by xarray's file lock, the checks run side by side;
        memory holds a chunk per thread). Default: in order, in this thread. A
        copy is always written in order, by one thread.

    Returns
    -------
    gaps : xarray.Dataset
        :func:`gap_summary` of every station, with the ``sample_interval_s``.
    warnings : list of str
        Plausibility warnings (also in the copy's ``plausibility_warnings``).
    """
    label = source_label(path)
    with open_source(path) as src:
        da, units, dt, ids, (lat, lon, hgt) = _check_header(src, label, variable)
        if check_interval is not None:
            check_interval(dt)
        da = da.transpose("station", "time")
        times = src["time"].values.astype("datetime64[ns]")
        n = len(ids)
        step = max(1, min(int(chunk_stations), n))
        check = _ChunkCheck(da, ids, times, dt, label, str(units), (min_valid, max_lag, plausibility, bias_window))
        if copy_to is None:
            (map_chunks or (lambda f, xs: list(map(f, xs))))(
                lambda a: check(a, min(a + step, n)) is None, list(range(0, n, step))
            )
        else:
            header = (da.attrs, units, ids, times, (lat, lon, hgt), label, dt)
            _write_validated_copy(check, header, step, copy_to, check.warned)
    gaps = xr.concat([check.gaps[a] for a in sorted(check.gaps)], dim="station")
    return gaps.assign_attrs(sample_interval_s=dt), check.warnings()


class _ChunkCheck:
    """:func:`check_values` of stations ``a:b`` of a source, called once per chunk, perhaps side by side.

    The warnings and gap summaries are kept by first station, so the result is in station order however the chunks ran.
    """

    def __init__(self, da: xr.DataArray, ids, times, dt: float, label: str, units: str, limits: tuple) -> None:
        self.da, self.ids, self.times, self.dt, self.label, self.units = da, ids, times, dt, label, units
        self.min_valid, self.max_lag, self.plausibility, self.bias_window = limits
        self.warned: dict[int, list[str]] = {}
        self.gaps: dict[int, xr.Dataset] = {}

    def __call__(self, a: int, b: int) -> np.ndarray:
        """Return the checked values (m) of stations ``a:b``."""
        ids = self.ids
        try:
            raw = np.asarray(self.da.isel(station=slice(a, b)).values, dtype=float)
        except Exception as exc:
            raise InputError(self.label, f"data cannot be read ({type(exc).__name__}: {exc})", station=ids[a]) from exc
        x, self.warned[a] = check_values(
            raw,
            ids[a:b],
            self.times,
            self.dt,
            self.label,
            self.units,
            self.min_valid,
            self.max_lag,
            self.plausibility,
            bias_window=self.bias_window,
        )
        part = xr.Dataset(
            {"residual": (("station", "time"), x)},
            coords={"station": ids[a:b], "time": self.times},
            attrs={"sample_interval_s": self.dt},
        )
        self.gaps[a] = gap_summary(part)
        return x

    def warnings(self) -> list[str]:
        """Every chunk's plausibility warnings, in station order."""
        return [w for a in sorted(self.warned) for w in self.warned[a]]


def _write_validated_copy(
    block: Callable[[int, int], np.ndarray], header: tuple, step: int, copy_to: str | os.PathLike, warned: dict
) -> None:
    """Write the checked chunks as the validated copy, by one thread in order, one chunk in memory.

    ``block(a, b)`` checks stations ``a:b``; the plausibility ``warned`` go into the copy's ``plausibility_warnings``.
    """
    import dask.array as dsa

    from tropobound.io.files import atomic_output

    attrs, units, ids, times, coords, label, dt = header
    n, nt = len(ids), times.size
    chunks = (tuple(min(step, n - a) for a in range(0, n, step)), (nt,))
    data = dsa.map_blocks(
        lambda block_info=None: block(*block_info[None]["array-location"][0]),
        dtype=float,
        chunks=chunks,
        meta=np.empty((0, 0)),
    )
    ds = validated_dataset(data, attrs, units, ids, times, coords, label, dt)
    ds, encoding = conform(ds, {"residual": residual_encoding(nt)})
    with atomic_output(copy_to, ".nc.tmp") as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding, compute=False).compute(scheduler="synchronous")
        warnings = [w for a in sorted(warned) for w in warned[a]]
        if warnings:
            import netCDF4

            with netCDF4.Dataset(tmp, "a") as nc:
                nc.setncattr("plausibility_warnings", "; ".join(warnings))


def station_chunk(path: str | os.PathLike | list, variable: str = "residual") -> int:
    """Stations per storage chunk of ``variable`` in a source: how many a read of one station touches.

    A set of files, or a layout with stations inside the fast-varying
    dimension of a contiguous array, count as the whole fleet.
    """
    if isinstance(path, (list, tuple)) and len(path) > 1:
        return len(fleet_index(path)[0])
    p = path[0] if isinstance(path, (list, tuple)) else path
    with open_source(p) as ds:
        if variable not in ds.variables or "station" not in ds[variable].dims:
            return 1  # refused with its reason by validation
        da = ds[variable]
        n = int(ds.sizes["station"])
        enc = da.encoding
        chunks = enc.get("preferred_chunks") or {}
        if "station" in chunks:
            return int(chunks["station"])
        if enc.get("chunksizes"):
            return int(enc["chunksizes"][da.dims.index("station")])
        # contiguous: a station's record is one run of bytes only when station is the slow dimension
        return 1 if da.dims[0] == "station" else n


def open_validated(path: str | os.PathLike | list, variable: str = "residual") -> xr.Dataset:
    """Return a validated source as the stages read it: ``residual`` in m on ``(station, time)``, lazily.

    For a source that :func:`validate_source` has passed (or its copy, with
    ``variable`` ``"residual"``): only the coordinates are checked again.
    The conversion to metres is a CF ``scale_factor`` decoded by
    :func:`xarray.decode_cf`, which stays lazy, so selecting stations reads
    only those stations (and builds no task graph over the fleet). Close it
    (or use ``with``) to close the source.
    """
    label = source_label(path)
    src = open_source(path)
    try:
        da, units, dt, ids, positions = _check_header(src, label, variable)
        da = da.transpose("station", "time")
        scale = np.float64(UNIT_SCALE[str(units).strip().lower()])
        raw = da.variable.copy(deep=False)  # still lazy: nothing read
        raw.attrs, raw.encoding = {"scale_factor": scale}, {}  # (a packed source's own scale is decoded already)
        x = xr.decode_cf(xr.Dataset({"x": raw}), decode_times=False, decode_timedelta=False, decode_coords=False)[
            "x"
        ].variable
        times = src["time"].values.astype("datetime64[ns]")
        out = validated_dataset(x, da.attrs, units, ids, times, positions, label, dt)
    except BaseException:
        src.close()
        raise
    out.set_close(src.close)
    return out


def gap_summary(ds: xr.Dataset) -> xr.Dataset:
    """Per-station record of missing data: valid and missing counts, outages.

    Returns ``n_valid``, ``n_missing``, ``n_gaps`` (runs of missing epochs)
    and ``longest_gap_s`` on ``station``.
    """
    x = ds["residual"].values
    dt = float(ds.attrs.get("sample_interval_s", sample_interval_s(ds["time"].values)))
    miss = ~np.isfinite(x)
    pad = np.zeros((x.shape[0], 1), bool)
    edges = np.diff(np.concatenate([pad, miss, pad], axis=1).astype(np.int8), axis=1)
    n_gaps = (edges == 1).sum(axis=1)
    longest = np.zeros(x.shape[0])
    for s in range(x.shape[0]):
        starts = np.flatnonzero(edges[s] == 1)
        ends = np.flatnonzero(edges[s] == -1)
        if starts.size:
            longest[s] = (ends - starts).max() * dt
    return xr.Dataset(
        {
            "n_valid": ("station", (~miss).sum(axis=1), {"units": "1", "long_name": "valid samples"}),
            "n_missing": ("station", miss.sum(axis=1), {"units": "1", "long_name": "missing samples"}),
            "n_gaps": ("station", n_gaps, {"units": "1", "long_name": "runs of missing samples"}),
            "longest_gap_s": ("station", longest, {"units": "s", "long_name": "longest run of missing samples"}),
        },
        coords={"station": ds["station"]},
    )
