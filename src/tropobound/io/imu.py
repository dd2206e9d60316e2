"""Static IMU recordings: readers, the recording contract and its physical limits (Section 5.2).

Recording contract (every reader returns it): an :class:`xarray.Dataset`
with a float variable ``signal(time, channel)`` in SI units (rad/s for
gyroscopes, m/s**2 for accelerometers), coordinates ``time`` (datetime64,
strictly increasing, one uniform step, no gaps), ``channel`` (names),
``kind(channel)`` ("gyro" or "accel"), ``units(channel)`` (the SI unit) and
``source_units(channel)`` (as found in the file); attribute ``recording``
(its name), ``source`` and, where the file names its sensor, ``datasheet``. Readers: netCDF
(:func:`read_imu_netcdf`), CSV with a time column (:func:`read_imu_csv`), R ``.rda`` files of
``imu`` objects (:func:`read_imu_rda`, via ``rdata``) and MATLAB ``.mat`` files (:func:`read_imu_mat`, via
:func:`scipy.io.loadmat`: v5 to v7; v7.3, HDF5, is refused with how to save it).
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.config_types import ImuLimitsSection, ImuMatSection
from tropobound.errors import InputError
from tropobound.ids import check_id
from tropobound.units import G0, SI, to_si

__all__ = [
    "STEP_TOLERANCE",
    "ImuLimits",
    "recording_name",
    "recording_dataset",
    "validate_recording",
    "uniform_times",
    "read_imu_netcdf",
    "read_imu_csv",
    "read_imu_rda",
    "read_imu_mat",
    "read_imu",
    "quantisation",
    "QUANTISED_LEVELS",
]

STEP_TOLERANCE = 1e-3  # relative spread of the time steps accepted as one uniform step


#: The physical limits of a static recording: the ``imu.limits`` section, typed
#: (:class:`tropobound.config_types.ImuLimitsSection`, with their reasons).
ImuLimits = ImuLimitsSection


_RECORDING_SUFFIX = re.compile(r"(\.csv)?(\.gz)?$|\.(nc4?|netcdf|rda|RData|rdata|mat)$")


def recording_name(path: str | os.PathLike) -> str:
    """Return a recording's name: its file name without the format suffix, checked by :mod:`tropobound.ids`."""
    return check_id(_RECORDING_SUFFIX.sub("", Path(path).name, count=1), str(path), kind="recording")


def recording_dataset(
    name: str,
    source: str,
    t: np.ndarray,
    x: np.ndarray,
    channels: list[str],
    units: list[str],
    datasheet: str | None = None,
) -> xr.Dataset:
    """Build a checked recording dataset: the channels in SI units, with their kinds and source units.

    ``datasheet``: the row of the package's datasheet table the file names as its sensor (kept as an attribute).
    """
    kinds, factors = zip(*(to_si(u, f"{source}: recording {name}, channel {c}") for c, u in zip(channels, units)))
    x = np.asarray(x, dtype=float) * np.asarray(factors)[None, :]
    ds = xr.Dataset(
        {
            "signal": (
                ("time", "channel"),
                x,
                {"long_name": "inertial sensor output", "comment": "SI units per channel: coordinate units(channel)"},
            )
        },
        coords={
            "time": t,
            "channel": list(channels),
            "kind": ("channel", list(kinds)),
            "units": ("channel", [SI[k] for k in kinds]),
            "source_units": ("channel", list(units)),
        },
        attrs={"recording": name, "source": source, "Conventions": "CF-1.8"}
        | ({"datasheet": str(datasheet)} if datasheet else {}),
    )
    return validate_recording(ds, limits=None)


def validate_recording(
    ds: xr.Dataset, min_samples: int = 1024, limits: ImuLimits | None = ImuLimitsSection()
) -> xr.Dataset:
    """Check the recording contract (and ``limits``); an :class:`InputError` naming the recording and the problem."""
    src, rec = ds.attrs.get("source", "?"), ds.attrs.get("recording", "?")
    if "signal" not in ds:
        raise InputError(src, f"recording {rec}: no 'signal' variable")
    t = ds["time"].values
    if not np.issubdtype(t.dtype, np.datetime64):
        raise InputError(src, f"recording {rec}: time is not datetime64")
    if t.size < min_samples:
        raise InputError(src, f"recording {rec}: only {t.size} samples; at least {min_samples} are needed")
    d = np.diff(t).astype("timedelta64[ns]").astype(np.int64)
    if np.any(d == 0):
        raise InputError(src, f"recording {rec}: duplicate time stamps (first at {t[1:][d == 0][0]})")
    if np.any(d < 0):
        raise InputError(src, f"recording {rec}: time decreases (first at {t[1:][d < 0][0]})")
    step = float(np.median(d))
    bad = np.abs(d - step) > STEP_TOLERANCE * step
    if bad.any():
        raise InputError(
            src,
            f"recording {rec}: irregular time steps: {int(bad.sum())} of {d.size} differ from "
            f"the median step {step / 1e9:g} s by more than {STEP_TOLERANCE:g} of it "
            f"(first at {t[1:][bad][0]}); "
            "IMU recordings must be gap-free and uniform",
        )
    x = ds["signal"].values
    if not np.all(np.isfinite(x)):
        ch = [str(c) for c, ok in zip(ds["channel"].values, np.isfinite(x).all(axis=0)) if not ok]
        raise InputError(src, f"recording {rec}: missing or non-finite samples in channel(s) {', '.join(ch)}")
    if limits is not None:
        for j, (c, kind) in enumerate(zip(ds["channel"].values, ds["kind"].values)):
            top = limits.max_gyro_rad_s if kind == "gyro" else limits.max_accel_m_s2
            peak = float(np.max(np.abs(x[:, j])))
            if peak > top:
                key = "max_gyro_rad_s" if kind == "gyro" else "max_accel_m_s2"
                raise InputError(
                    src,
                    f"recording {rec}: channel {c}: |sample| {peak:.4g} {SI[kind]} exceeds "
                    f"imu.limits.{key} = {top:g} (source units "
                    f"{str(ds['source_units'].values[j])!r}): are the units right?",
                )
            if np.ptp(x[:, j]) == 0:
                raise InputError(
                    src,
                    f"recording {rec}: channel {c} is constant ({x[0, j]:g} {SI[kind]}): a dead or disconnected sensor",
                )
        _check_rate_and_gravity(ds, step / 1e9, limits, src, rec)
    return ds


def _check_rate_and_gravity(ds: xr.Dataset, dt: float, limits: ImuLimits, src, rec) -> None:
    """Check the interval against the rates IMUs run at, and a static accelerometer triad's mean norm against g."""
    if dt > limits.max_interval_s:
        raise InputError(
            src,
            f"recording {rec}: sample interval {dt:g} s is above imu.limits.max_interval_s = "
            f"{limits.max_interval_s:g} s; IMUs run at 1 Hz or faster: is the time column in ms labelled s? "
            "(raise the key if the recording is right)",
        )
    accel = ds["kind"].values == "accel"
    if accel.sum() == 3:
        g = float(np.linalg.norm(ds["signal"].values[:, accel].mean(axis=0))) / G0
        lo, hi = limits.gravity_range
        if not lo <= g <= hi:
            units = sorted({str(u) for u in ds["source_units"].values[accel]})
            raise InputError(
                src,
                f"recording {rec}: the static accelerometers' mean reads {g:.3g} g, not 1 g (units "
                f"{', '.join(units)}): are they in m/s2 labelled g, or g labelled m/s2? Fix imu.channel_units "
                "(or the file's units)",
            )


def seconds_times(seconds: np.ndarray, start: str = "2000-01-01") -> np.ndarray:
    """Return the epochs ``seconds`` after ``start`` (datetime64[ns], rounded to the nanosecond)."""
    return np.datetime64(start, "ns") + (np.asarray(seconds, float) * 1e9).round().astype("timedelta64[ns]")


def uniform_times(n: int, dt: float, start: str = "2000-01-01") -> np.ndarray:
    """Return ``n`` epochs ``dt`` seconds apart from ``start`` (datetime64[ns])."""
    return seconds_times(np.arange(n) * dt, start)


def read_imu_netcdf(path: str | os.PathLike, variable: str = "imu") -> xr.Dataset:
    """Read a netCDF recording: ``variable(time, channel)``, a ``units`` attribute or ``units(channel)``."""
    try:
        src = xr.load_dataset(path)
    except Exception as exc:  # noqa: BLE001 - any reader failure is the file's
        raise InputError(path, f"cannot be read as netCDF ({exc})") from exc
    if variable not in src:
        raise InputError(path, f"no variable {variable!r} (has: {', '.join(map(str, src.data_vars))})")
    v = src[variable]
    if set(v.dims) != {"time", "channel"}:
        raise InputError(path, f"{variable} has dims {v.dims}, expected (time, channel)")
    v = v.transpose("time", "channel")
    channels = [str(c) for c in v["channel"].values]
    if "units" in v.coords:
        units = [str(u) for u in v["units"].values]
    elif "units" in v.attrs:
        units = [str(v.attrs["units"])] * len(channels)
    else:
        raise InputError(path, f"{variable} has no units (attribute, or a units(channel) coordinate)")
    t = v["time"].values
    if not np.issubdtype(t.dtype, np.datetime64):
        raise InputError(path, "time is not a CF time coordinate")
    sheet = v.attrs.get("datasheet", src.attrs.get("datasheet"))
    return recording_dataset(Path(path).stem, str(path), t, v.values, channels, units, sheet)


_HEADER_UNIT = re.compile(r"^\s*(?P<name>.+?)\s*[\[(](?P<unit>[^\])]+)[\])]\s*$")


def read_imu_csv(path: str | os.PathLike, units: dict[str, str] | None = None, time_column: str = "time") -> xr.Dataset:
    """Return a CSV recording: a time column (seconds, or ISO dates) and one column per channel.

    Units come from the header (``gyro_x [deg/s]`` or ``gyro_x (deg/s)``) or
    from ``units`` (channel name -> unit); a channel with neither is an error.
    """
    try:
        df = pd.read_csv(path)
    except Exception as exc:  # noqa: BLE001
        raise InputError(path, f"cannot be read as CSV ({exc})") from exc
    cols = {}
    for c in df.columns:
        m = _HEADER_UNIT.match(str(c))
        cols[c] = (m["name"], m["unit"].strip()) if m else (str(c).strip(), None)
    tcol = [c for c, (n, _) in cols.items() if n == time_column]
    if not tcol:
        raise InputError(path, f"no {time_column!r} column (has: {', '.join(map(str, df.columns))})")
    tc = tcol[0]
    tu = cols[tc][1] or "s"
    if pd.api.types.is_numeric_dtype(df[tc]):
        if tu != "s":
            raise InputError(path, f"time column units {tu!r}; seconds ('s') expected")
        t = seconds_times(df[tc].to_numpy(float))
    else:
        t = pd.to_datetime(df[tc]).to_numpy("datetime64[ns]")
    channels, chan_units = [], []
    for c, (n, u) in cols.items():
        if c == tc:
            continue
        u = u or (units or {}).get(n)
        if u is None:
            raise InputError(
                path,
                f"channel {n!r} has no units (write them in the header, e.g. '{n} [deg/s]', or give imu.channel_units)",
            )
        channels.append(n)
        chan_units.append(u)
    return recording_dataset(
        Path(path).stem, str(path), t, df[[c for c in cols if c != tc]].to_numpy(float), channels, chan_units
    )


def read_imu_rda(path: str | os.PathLike, units: dict[str, str] | None = None) -> xr.Dataset:
    """Return an R ``.rda`` file holding one ``imu`` object (SMAC-Group ``imudata``): a matrix with ``freq`` (Hz).

    The files carry no units; by default gyroscope columns are deg/s and
    accelerometer columns g (the ADIS16405 quantisation shows it: 0.05 deg/s
    and 3.33 mg steps); ``units`` (kind or column name -> unit) overrides.
    """
    import rdata
    import rdata.conversion

    found = {}

    def imu(obj, attrs):
        found.update({k: v for k, v in attrs.items() if k != "dimnames"})
        return obj

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "unknown class imu": handled by the constructor above
            objs = rdata.read_rda(path, constructor_dict={**rdata.conversion.DEFAULT_CLASS_MAP, "imu": imu})
    except Exception as exc:  # noqa: BLE001
        raise InputError(path, f"cannot be read as an R data file ({exc})") from exc
    if len(objs) != 1:
        raise InputError(path, f"expected one object, found {len(objs)}: {', '.join(objs)}")
    name, obj = next(iter(objs.items()))
    if "freq" not in found:
        raise InputError(path, f"object {name!r} is not an imu object with a sampling frequency 'freq'")
    arr = xr.DataArray(obj)
    channels = [str(c) for c in arr[arr.dims[1]].values]
    sensor = [
        str(s)
        for s in found.get("sensor", ["Gyroscope" if c.startswith("Gyro") else "Accelerometer" for c in channels])
    ]
    defaults = {"Gyroscope": "deg/s", "Accelerometer": "g"}
    units = units or {}
    u = [
        units.get(c, units.get("gyro" if s == "Gyroscope" else "accel", defaults.get(s)))
        for c, s in zip(channels, sensor)
    ]
    dt = 1.0 / float(np.asarray(found["freq"]).ravel()[0])
    return recording_dataset(name, str(path), uniform_times(arr.shape[0], dt), arr.values, channels, u)


#: Distinct values at or below which a channel is quantised: warned about with its step (8 bits).
QUANTISED_LEVELS = 256


def quantisation(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return each column's number of distinct values and its step (the least difference between them; SI).

    A column of at most :data:`QUANTISED_LEVELS` values is quantised: its rounding is a white noise of variance
    ``step**2 / 12`` per sample (for a step small against the signal's spread).
    """
    levels, steps = [], []
    for col in np.asarray(x, float).T:
        u = np.unique(col)
        levels.append(u.size)
        steps.append(float(np.diff(u).min()) if u.size > 1 else 0.0)
    return np.array(levels), np.array(steps)


#: Variables a MATLAB recording's rate (Hz) or time vector (s) is read from when ``imu.mat.rate_hz`` is null.
MAT_RATE_NAMES = ("fs", "Fs", "freq", "rate", "sample_rate", "sampleRate")
MAT_TIME_NAMES = ("time", "t", "timestamp")


def _mat_variables(data: dict, path, variables: Mapping[str, str], units: Mapping[str, str]) -> dict[str, str]:
    """Return the variables to read and their units: ``variables``, else the ``acc*``/``gyr*`` rule."""
    found = {k: v for k, v in data.items() if not k.startswith("__")}
    shapes = ", ".join(f"{k} {np.shape(v)}" for k, v in found.items())
    if variables:
        missing = [k for k in variables if k not in found]
        if missing:
            raise InputError(path, f"no variable {', '.join(missing)} (imu.mat.variables); the file has: {shapes}")
        return dict(variables)
    kinds = {
        k: "accel" if k.lower().startswith("acc") else "gyro" for k in found if k.lower().startswith(("acc", "gyr"))
    }
    rule = {k: units.get(kind) for k, kind in kinds.items()}
    if not rule or any(u is None for u in rule.values()):
        raise InputError(
            path,
            "name the variables and their units (imu.mat.variables, e.g. {accReading: g, gyroReading: deg/s}), or "
            f"give imu.channel_units for accel and gyro; the file has: {shapes}",
        )
    return rule


def _mat_columns(name: str, value, unit: str, path) -> tuple[np.ndarray, list[str], list[str]]:
    """Return a variable's samples ``(n, k)``, its channel names and units (a triad: ``kind_x, _y, _z``)."""
    a = np.asarray(value)
    if a.dtype.kind not in "fiu" or a.ndim not in (1, 2) or a.size < 2:
        raise InputError(path, f"variable {name}: {a.dtype} {a.shape}, not a numeric N-vector or N x 3 triad")
    a = a.reshape(-1, 1) if a.ndim == 1 or 1 in a.shape else a
    a = a.T if a.shape[0] == 3 and a.shape[1] != 3 else a
    kind = to_si(unit, f"{path}: variable {name}")[0]
    if a.shape[1] == 3:
        return a.astype(float), [f"{kind}_{axis}" for axis in "xyz"], [unit] * 3
    if a.shape[1] == 1:
        return a.astype(float), [name], [unit]
    raise InputError(path, f"variable {name}: shape {np.shape(value)}, neither an N-vector nor an N x 3 triad")


def _mat_times(data: dict, path, rate_hz: float | None, n: int) -> np.ndarray:
    """Return the samples' epochs: at ``rate_hz``, else at a rate variable's, else a time vector's own (s).

    A time vector's epochs are taken as they are, so that the recording contract's check of a uniform, gap-free
    step judges them (:func:`validate_recording`).
    """
    if rate_hz:
        return uniform_times(n, 1.0 / rate_hz)
    for k in MAT_RATE_NAMES:
        if k in data and np.size(data[k]) == 1:
            return uniform_times(n, 1.0 / float(np.asarray(data[k]).ravel()[0]))
    for k in MAT_TIME_NAMES:
        if k in data and np.size(data[k]) == n:
            s = np.asarray(data[k], float).ravel()
            return seconds_times(s - s[0])
    raise InputError(
        path,
        f"no sample rate: give imu.mat.rate_hz, or a scalar variable {'/'.join(MAT_RATE_NAMES)} (Hz) or a time "
        f"vector {'/'.join(MAT_TIME_NAMES)} (s) of {n} samples in the file",
    )


def read_imu_mat(
    path: str | os.PathLike,
    variables: Mapping[str, str] | None = None,
    rate_hz: float | None = None,
    units: Mapping[str, str] | None = None,
) -> xr.Dataset:
    """Return a MATLAB recording (``.mat``, v5 to v7): the named variables in their units (``imu.mat``).

    ``variables`` maps each variable to its unit (a triad gives ``kind_x, kind_y, kind_z``; an N-vector a channel
    named by the variable); empty, the ``acc*``/``gyr*`` variables with ``units``' ``accel``/``gyro`` entries.
    The rate is ``rate_hz``, else read from the file (:func:`_mat_times`).
    """
    from scipy.io import loadmat

    try:
        data = loadmat(path, squeeze_me=False)
    except NotImplementedError as exc:  # scipy: "Please use HDF reader for matlab v7.3 files"
        raise InputError(
            path, "a MATLAB v7.3 (HDF5) file, which is not read: save it as v7, save(name, ..., '-v7')"
        ) from exc
    except Exception as exc:  # noqa: BLE001
        raise InputError(path, f"cannot be read as a MATLAB file ({exc})") from exc
    chosen = _mat_variables(data, path, variables or {}, units or {})
    parts = [_mat_columns(k, data[k], u, path) for k, u in chosen.items()]
    lengths = {k: p[0].shape[0] for k, p in zip(chosen, parts)}
    if len(set(lengths.values())) > 1:
        raise InputError(path, f"the variables differ in length: {lengths}")
    names = [c for p in parts for c in p[1]]
    if len(set(names)) < len(names):
        raise InputError(path, f"two variables give channels of one name ({', '.join(names)}): name them apart")
    times = _mat_times(data, path, rate_hz, next(iter(lengths.values())))
    x = np.column_stack([p[0] for p in parts])
    return recording_dataset(recording_name(path), str(path), times, x, names, [u for p in parts for u in p[2]])


def read_imu(
    path: str | os.PathLike,
    variable: str = "imu",
    units: dict[str, str] | None = None,
    limits: ImuLimits | None = ImuLimitsSection(),
    mat: ImuMatSection | None = None,
) -> xr.Dataset:
    """Read a recording by its suffix: ``.nc``, ``.csv`` (optionally ``.gz``), ``.rda``/``.RData``, ``.mat``.

    The contract is checked (:func:`validate_recording`), with the physical ``limits``; ``mat``: ``imu.mat``.
    """
    p = str(path)
    if not Path(p).exists():
        raise InputError(p, "no such file")
    low = p.lower()
    if low.endswith((".nc", ".nc4", ".netcdf")):
        return validate_recording(read_imu_netcdf(p, variable), limits=limits)
    if low.endswith((".csv", ".csv.gz")):
        return validate_recording(read_imu_csv(p, units), limits=limits)
    if low.endswith((".rda", ".rdata")):
        return validate_recording(read_imu_rda(p, units), limits=limits)
    if low.endswith(".mat"):
        mat = mat or ImuMatSection()
        return validate_recording(read_imu_mat(p, mat.variables, mat.rate_hz, units), limits=limits)
    raise InputError(p, "unknown recording format (expected .nc, .csv, .rda or .mat)")
