"""Input contract for residual files, validation on read, and CF-1.8 output writing.

The contract (also in the README):

* a netCDF file with dimensions ``station`` and ``time``;
* a float variable (default ``residual``) on ``(station, time)`` with a
  ``units`` attribute of ``m``, ``cm`` or ``mm`` (converted to m on read);
* coordinate ``station``: unique string ids;
* coordinate ``time``: datetime64, strictly increasing, one uniform step;
  missing epochs are NaN;
* per-station ``lat``, ``lon`` (degrees) and ``height`` (m).

Anything else raises :class:`InputError`, whose message names the file, the
station where it applies, and the problem.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import xarray as xr

__all__ = [
    "InputError",
    "UNIT_SCALE",
    "sample_interval_s",
    "station_ids",
    "open_residuals",
    "validate_residuals",
    "gap_summary",
    "write_netcdf",
]

#: Accepted length units and their factor to metres.
UNIT_SCALE: Mapping[str, float] = {
    "m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
    "cm": 1e-2, "centimeter": 1e-2, "centimeters": 1e-2, "centimetre": 1e-2, "centimetres": 1e-2,
    "mm": 1e-3, "millimeter": 1e-3, "millimeters": 1e-3, "millimetre": 1e-3, "millimetres": 1e-3,
}


class InputError(ValueError):
    """Bad input: the message names the file, the station (if any) and the problem."""

    def __init__(self, path: str | os.PathLike, problem: str, station: str | None = None):
        self.path = str(path)
        self.station = station
        self.problem = problem
        where = f"{self.path}: station {station}: " if station is not None else f"{self.path}: "
        super().__init__(where + problem)


def sample_interval_s(times: np.ndarray) -> float:
    """Uniform sample interval, s, of a datetime64 (or seconds) coordinate."""
    t = np.asarray(times)
    if t.size < 2:
        raise ValueError("need at least two epochs")
    d = np.diff(t)
    if np.issubdtype(d.dtype, np.timedelta64):
        return float(d[0] / np.timedelta64(1, "s"))
    return float(d[0])


def _open(path: str | os.PathLike) -> xr.Dataset:
    p = Path(path)
    if not p.exists():
        raise InputError(path, "file does not exist")
    try:
        return xr.open_dataset(p, engine="netcdf4")
    except Exception as exc:  # netCDF4/HDF5 raise many types for corrupt files
        raise InputError(path, f"cannot be read as netCDF ({type(exc).__name__}: {exc})") from exc


def station_ids(path: str | os.PathLike) -> list[str]:
    """Station ids of a residual file (reads only the coordinate), for building the DAG."""
    with _open(path) as ds:
        if "station" not in ds.coords and "station" not in ds.variables:
            raise InputError(path, "no 'station' coordinate")
        ids = [str(s) for s in ds["station"].values]
    if len(set(ids)) != len(ids):
        dup = sorted({s for s in ids if ids.count(s) > 1})
        raise InputError(path, f"duplicate station ids: {', '.join(dup)}")
    return ids


def _check_time(path, t: xr.DataArray) -> float:
    if not np.issubdtype(t.dtype, np.datetime64):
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


def validate_residuals(
    ds: xr.Dataset,
    path: str | os.PathLike,
    variable: str = "residual",
    min_valid: int | Callable[[float], int] = 2,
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

    Returns
    -------
    xarray.Dataset
        ``residual`` in m (float64) on ``(station, time)`` with ``lat``,
        ``lon``, ``height`` coordinates on ``station``.

    Raises
    ------
    InputError
    """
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
    key = str(units).strip().lower()
    if key not in UNIT_SCALE:
        raise InputError(path, f"variable '{variable}' has unknown units '{units}' (expected m, cm or mm)")
    dt = _check_time(path, ds["time"])
    ids = [str(s) for s in ds["station"].values]
    if len(set(ids)) != len(ids):
        dup = sorted({s for s in ids if ids.count(s) > 1})
        raise InputError(path, f"duplicate station ids: {', '.join(dup)}")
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
    x = da.transpose("station", "time").values.astype(float) * UNIT_SCALE[key]
    inf = np.isinf(x)
    if inf.any():
        s, k = np.argwhere(inf)[0]
        raise InputError(path, f"infinite value at {ds['time'].values[k]}", station=ids[s])
    n_valid = np.isfinite(x).sum(axis=1)
    if callable(min_valid):
        min_valid = int(min_valid(dt))
    for s in np.flatnonzero(n_valid < min_valid):
        raise InputError(
            path,
            f"only {int(n_valid[s])} valid samples; the configured window needs at least {min_valid}",
            station=ids[s],
        )
    out = xr.Dataset(
        {
            "residual": (
                ("station", "time"),
                x,
                {"units": "m", "long_name": da.attrs.get("long_name", "tropospheric residual"),
                 "source_units": str(units)},
            )
        },
        coords={
            "station": ("station", np.array(ids, dtype=object), {"long_name": "station id"}),
            "time": ("time", ds["time"].values.astype("datetime64[ns]"), {"long_name": "time", "standard_name": "time"}),
            "lat": ("station", lat, {"units": "degrees_north", "standard_name": "latitude"}),
            "lon": ("station", lon, {"units": "degrees_east", "standard_name": "longitude"}),
            "height": ("station", hgt, {"units": "m", "long_name": "station height"}),
        },
        attrs={"Conventions": "CF-1.8", "source": str(path), "sample_interval_s": dt},
    )
    return out


def open_residuals(
    path: str | os.PathLike, variable: str = "residual", min_valid: int | Callable[[float], int] = 2
) -> xr.Dataset:
    """Open, validate and normalise a residual file (see :func:`validate_residuals`)."""
    with _open(path) as ds:
        try:
            ds.load()
        except Exception as exc:
            raise InputError(path, f"data cannot be read ({type(exc).__name__}: {exc})") from exc
        return validate_residuals(ds, path, variable, min_valid)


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


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike) -> None:
    """Write a CF-1.8 netCDF atomically (temporary file, then rename): no partial output."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds = ds.copy()
    ds.attrs.setdefault("Conventions", "CF-1.8")
    fd, tmp = tempfile.mkstemp(suffix=".nc.tmp", dir=path.parent)
    os.close(fd)
    try:
        ds.to_netcdf(tmp, engine="netcdf4")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
