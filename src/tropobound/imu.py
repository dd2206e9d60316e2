"""Static IMU recordings to white + FOGM + random-walk bounds (paper, Section 5.2, Eq. 24-26, Table 1).

Inertial errors contain flicker (1/f) noise, an unstable process whose ACF
cannot be estimated, so the PSDs come from periodograms (:func:`spectra`)
and the bound is the sum of Eq. 26 fitted per channel over all recordings
(:func:`fit_channels`).

Recording contract (every reader returns it): an :class:`xarray.Dataset`
with a float variable ``signal(time, channel)`` in SI units (rad/s for
gyroscopes, m/s**2 for accelerometers), coordinates ``time`` (datetime64,
strictly increasing, one uniform step, no gaps), ``channel`` (names),
``kind(channel)`` ("gyro" or "accel"), ``units(channel)`` (the SI unit) and
``source_units(channel)`` (as found in the file); attribute ``recording``
(its name) and ``source``. Readers: netCDF (:func:`read_imu_netcdf`), CSV
with a time column (:func:`read_imu_csv`) and R ``.rda`` files of
``imu`` objects (:func:`read_imu_rda`, via ``rdata``).

Turn-on bias: the mean of a run is its bias (its spread over runs is the
bias repeatability, Eq. 25's ``b_r``); it is reported per recording and
channel and removed before the PSD and the Allan deviation.
"""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from .allan import DEG, G0, allan_deviation, octave_taus, spec_model
from .bound import CompositeFit, fit_composite
from .errors import InputError
from .ids import check_id
from .psd import PSD_CONVENTION, log_bins, periodogram_psd, welch_psd

__all__ = [
    "UNITS",
    "ImuLimits",
    "recording_name",
    "to_si",
    "read_imu",
    "read_imu_netcdf",
    "read_imu_csv",
    "read_imu_rda",
    "validate_recording",
    "synthetic_recording",
    "default_truth",
    "truth_psd",
    "SpectraParams",
    "spectra",
    "channel_envelope",
    "fit_channels",
    "model_json",
    "datasheet_specs",
    "spec_for",
    "composite_model",
    "feasible_table",
]

# unit string -> (kind, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "rad/s": ("gyro", 1.0),
    "rad s-1": ("gyro", 1.0),
    "deg/s": ("gyro", DEG),
    "degree/s": ("gyro", DEG),
    "deg s-1": ("gyro", DEG),
    "deg/h": ("gyro", DEG / 3600.0),
    "mrad/s": ("gyro", 1e-3),
    "m/s2": ("accel", 1.0),
    "m/s^2": ("accel", 1.0),
    "m s-2": ("accel", 1.0),
    "m/s**2": ("accel", 1.0),
    "g": ("accel", G0),
    "mg": ("accel", 1e-3 * G0),
    "ug": ("accel", 1e-6 * G0),
}
SI = {"gyro": "rad/s", "accel": "m/s2"}
STEP_TOLERANCE = 1e-3  # relative spread of the time steps accepted as one uniform step


@dataclass(frozen=True)
class ImuLimits:
    """Physical limits on a static recording, in SI, beyond which it is refused.

    Static: the gyros see the Earth's rate (7.3e-5 rad/s) plus noise and
    bias, the accelerometers gravity (9.81 m/s^2) plus noise and bias. The
    defaults are the largest full-scale ranges of tactical and MEMS IMUs
    (2000 deg/s = 35 rad/s, 20 g = 196 m/s^2): a sample beyond them is not
    a reading (wrong units, corrupt file). A channel whose samples are all
    equal is a dead or disconnected sensor and is refused as well.
    """

    max_gyro_rad_s: float = 35.0
    max_accel_m_s2: float = 200.0


_RECORDING_SUFFIX = re.compile(r"(\.csv)?(\.gz)?$|\.(nc4?|netcdf|rda|RData|rdata)$")


def recording_name(path: str | os.PathLike) -> str:
    """A recording's name: its file name without the format suffix, checked by :mod:`tropobound.ids`."""
    return check_id(_RECORDING_SUFFIX.sub("", Path(path).name, count=1), str(path), kind="recording")


def to_si(unit: str, where: str) -> tuple[str, float]:
    """``(kind, factor)`` of a unit string; an error naming ``where`` if it is not an IMU unit."""
    key = str(unit).strip()
    if key not in UNITS:
        raise InputError(where, f"unknown units {unit!r}; known: {', '.join(UNITS)}")
    return UNITS[key]


def _dataset(name: str, source: str, t: np.ndarray, x: np.ndarray, channels: list[str], units: list[str]) -> xr.Dataset:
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
        attrs={"recording": name, "source": source, "Conventions": "CF-1.8"},
    )
    return validate_recording(ds, limits=None)


def validate_recording(ds: xr.Dataset, min_samples: int = 1024, limits: ImuLimits | None = ImuLimits()) -> xr.Dataset:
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
    return ds


def _times(n: int, dt: float, start: str = "2000-01-01") -> np.ndarray:
    return np.datetime64(start, "ns") + (np.arange(n) * dt * 1e9).round().astype("timedelta64[ns]")


def read_imu_netcdf(path: str | os.PathLike, variable: str = "imu") -> xr.Dataset:
    """A netCDF recording: ``variable(time, channel)`` with a ``units`` attribute or a ``units(channel)`` coordinate."""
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
    return _dataset(Path(path).stem, str(path), t, v.values, channels, units)


_HEADER_UNIT = re.compile(r"^\s*(?P<name>.+?)\s*[\[(](?P<unit>[^\])]+)[\])]\s*$")


def read_imu_csv(path: str | os.PathLike, units: dict[str, str] | None = None, time_column: str = "time") -> xr.Dataset:
    """A CSV recording: a time column (seconds, or ISO dates) and one column per channel.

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
        t = np.datetime64("2000-01-01", "ns") + (df[tc].to_numpy(float) * 1e9).round().astype("timedelta64[ns]")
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
    return _dataset(
        Path(path).stem, str(path), t, df[[c for c in cols if c != tc]].to_numpy(float), channels, chan_units
    )


def read_imu_rda(path: str | os.PathLike, units: dict[str, str] | None = None) -> xr.Dataset:
    """An R ``.rda`` file holding one ``imu`` object (SMAC-Group ``imudata``): a matrix with ``freq`` (Hz).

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
    return _dataset(name, str(path), _times(arr.shape[0], dt), arr.values, channels, u)


def read_imu(
    path: str | os.PathLike,
    variable: str = "imu",
    units: dict[str, str] | None = None,
    limits: ImuLimits | None = ImuLimits(),
) -> xr.Dataset:
    """Read a recording by its suffix: ``.nc``, ``.csv`` (optionally ``.gz``), ``.rda``/``.RData``.

    The contract is checked (:func:`validate_recording`), with the physical ``limits``.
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
    raise InputError(p, "unknown recording format (expected .nc, .csv or .rda)")


def synthetic_recording(name: str, seed: int, hours: float, rate_hz: float, truth: dict) -> xr.Dataset:
    """A static recording with known PSD: white + flicker + random walk + a turn-on bias, per channel.

    ``truth`` maps channel -> ``{"kind", "N", "B", "K", "bias_sd"}`` in SI
    (N: two-sided white level ``N**2``; B: flicker ``B**2/(2 pi f)``; K:
    random walk ``(K/2 pi f)**2``; the bias is drawn from N(0, bias_sd)).
    Flicker noise is synthesised in the frequency domain on the record's DFT
    grid (circular, so its periodogram expectation is exactly the model at
    every DFT frequency above zero); the walk is a cumulative sum, the white
    noise independent samples.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    n = int(round(hours * 3600 * rate_hz))
    f = np.fft.rfftfreq(n, dt)
    cols = []
    for p in truth.values():
        S = np.zeros_like(f)
        S[1:] = p["B"] ** 2 / (2 * np.pi * f[1:])
        amp = np.sqrt(S * n / dt)
        spec = amp * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
        if n % 2 == 0:
            spec[-1] = amp[-1] * rng.standard_normal()
        x = np.fft.irfft(spec, n)
        x += p["N"] / np.sqrt(dt) * rng.standard_normal(n)
        x += np.cumsum(p["K"] * np.sqrt(dt) * rng.standard_normal(n))
        x += p["bias_sd"] * rng.standard_normal()
        cols.append(x)
    x = np.column_stack(cols)
    return _dataset(
        name, f"synthetic seed {seed}", _times(n, dt), x, list(truth), [SI[p["kind"]] for p in truth.values()]
    )


def default_truth() -> dict:
    """Generating parameters of the synthetic default: a STIM300-like IMU (its datasheet's white and flicker
    levels, per axis scaled by 0.9/1.0/1.1, with a small random walk and the datasheet's turn-on bias)."""
    from .allan import FLICKER_FLOOR

    truth = {}
    for k, axis in enumerate("xyz"):
        s = (0.9, 1.0, 1.1)[k]
        truth[f"gyro_{axis}"] = {
            "kind": "gyro",
            "N": s * 0.15 * DEG / 60,
            "B": s * 0.5 * DEG / 3600 / FLICKER_FLOOR,
            "K": s * 0.05 * DEG / 3600 / 60,
            "bias_sd": 5 * DEG / 3600,
        }
    for k, axis in enumerate("xyz"):
        s = (0.9, 1.0, 1.1)[k]
        truth[f"accel_{axis}"] = {
            "kind": "accel",
            "N": s * 0.06 / 60,
            "B": s * 0.05e-3 * G0 / FLICKER_FLOOR,
            "K": s * 2e-4 / 60,
            "bias_sd": 0.75e-3 * G0,
        }
    return truth


def truth_psd(p: dict, f: np.ndarray, dt: float) -> np.ndarray:
    """The two-sided PSD a :func:`synthetic_recording` channel is drawn from, on ``f`` > 0 (sampled form)."""
    from .models import Flicker, RandomWalk, SumModel, WhiteNoise

    return SumModel((WhiteNoise(p["N"] ** 2), Flicker(p["B"]), RandomWalk(p["K"]))).sampled_psd(f, dt)


@dataclass(frozen=True)
class SpectraParams:
    """How a recording's PSD is estimated (config ``imu.psd``)."""

    method: str = "welch"  # or "periodogram"
    segments: int = 4  # Welch: the record is cut into this many (half-overlapping: 2 segments - 1 averages)
    bins_per_decade: int = 10
    window: str = "hann"
    confidence: float = 0.95  # one-sided level of the per-bin upper confidence limit that is bounded (0: the estimate)

    def dof(self, n_ordinates: np.ndarray, n_samples: int) -> np.ndarray:
        """Equivalent degrees of freedom of a log-bin mean (conservative).

        An ordinate of a Hann-tapered Welch estimate over ``B`` half-overlapping
        blocks has ``36 B**2 / (19 B - 1)`` (Percival & Walden 1993, Eq. 292b),
        a single periodogram 2; adjacent Hann ordinates are correlated, so only
        every other ordinate of a bin is counted.
        """
        if self.method == "welch":
            nper = max(int(n_samples // self.segments), 8)
            blocks = max((n_samples - nper) // (nper // 2) + 1, 1)
            per = 36.0 * blocks**2 / (19.0 * blocks - 1.0) if blocks > 1 else 2.0
        else:
            per = 2.0
        return per * np.ceil(np.asarray(n_ordinates) / 2.0)

    def upper(self, S: np.ndarray, dof: np.ndarray) -> np.ndarray:
        """Upper confidence limit of a PSD estimate: ``S dof / chi2.ppf(1 - confidence, dof)``."""
        if not self.confidence:
            return np.array(S, dtype=float)
        from scipy.stats import chi2

        return S * dof / chi2.ppf(1.0 - self.confidence, dof)

    def estimate(self, x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        if self.method == "welch":
            return welch_psd(x, dt, self.segments, self.window)
        if self.method == "periodogram":
            return periodogram_psd(x, dt, self.window)
        raise ValueError(f"unknown PSD method {self.method!r}: 'welch' or 'periodogram'")


def spectra(
    rec: xr.Dataset, params: SpectraParams = SpectraParams(), min_clusters: int = 9, threads: int = 1
) -> xr.Dataset:
    """A recording's turn-on biases, log-binned two-sided PSDs and Allan deviations, per channel.

    The bias (the run's mean) is removed first. Channels run in parallel on
    ``threads`` Dask threads (the FFTs release the GIL).

    Returns
    -------
    xarray.Dataset
        ``turn_on_bias(channel)`` (SI), ``psd(channel, frequency)`` (two-sided,
        SI**2/Hz, log-bin means), ``psd_upper`` (its upper confidence limit,
        which the bound must clear), ``n_ordinates(frequency)``, ``dof``,
        ``adev(channel, tau)`` and ``adev_err``; attributes
        ``sample_interval_s``, ``duration_s``, ``psd_convention``,
        ``psd_method``.
    """
    import dask

    dt = float(np.median(np.diff(rec["time"].values)).astype("timedelta64[ns]").astype(np.int64)) / 1e9
    x = rec["signal"].values
    n = x.shape[0]
    bias = x.mean(axis=0)
    taus = octave_taus(n, 1.0 / dt, min_clusters)

    def one(j: int):
        y = x[:, j] - bias[j]
        f, S = params.estimate(y, dt)
        fb, Sb, nb = log_bins(f, S, params.bins_per_decade)
        t, adev, err, _ = allan_deviation(y, 1.0 / dt, taus)
        return fb, Sb, nb, t, adev, err

    out = dask.compute(
        *[dask.delayed(one)(j) for j in range(x.shape[1])], scheduler="threads", num_workers=max(int(threads), 1)
    )
    fb, nb, t = out[0][0], out[0][2], out[0][3]
    dof = params.dof(nb, n)
    psd = np.stack([o[1] for o in out])
    ch = rec["channel"]
    return xr.Dataset(
        {
            "turn_on_bias": (("channel",), bias, {"long_name": "turn-on bias (mean of the run), removed"}),
            "psd": (
                ("channel", "frequency"),
                psd,
                {"long_name": "two-sided PSD, log-bin mean", "comment": "units(channel)**2/Hz"},
            ),
            "psd_upper": (
                ("channel", "frequency"),
                params.upper(psd, dof),
                {
                    "long_name": f"upper {params.confidence:g} confidence limit of psd (what is bounded)",
                    "comment": "units(channel)**2/Hz; chi-square with dof(frequency)",
                },
            ),
            "n_ordinates": (("frequency",), nb, {"long_name": "PSD ordinates averaged per bin"}),
            "dof": (("frequency",), dof, {"long_name": "equivalent degrees of freedom of psd"}),
            "adev": (("channel", "tau"), np.stack([o[4] for o in out]), {"long_name": "overlapping Allan deviation"}),
            "adev_err": (("channel", "tau"), np.stack([o[5] for o in out]), {"long_name": "1-sigma error of adev"}),
        },
        coords={
            "channel": ch.values,
            "kind": ("channel", rec["kind"].values),
            "units": ("channel", rec["units"].values),
            "source_units": ("channel", rec["source_units"].values),
            "frequency": ("frequency", fb, {"units": "Hz"}),
            "tau": ("tau", t, {"units": "s"}),
        },
        attrs={
            "recording": rec.attrs["recording"],
            "source": rec.attrs["source"],
            "sample_interval_s": dt,
            "duration_s": n * dt,
            "psd_convention": PSD_CONVENTION,
            "psd_method": params.method,
            "psd_segments": params.segments,
            "bins_per_decade": params.bins_per_decade,
            "psd_confidence": params.confidence,
            "Conventions": "CF-1.8",
        },
    )


def channel_envelope(specs: list[xr.Dataset]) -> xr.Dataset:
    """Per channel, the maximum over recordings of the PSD's upper confidence limit, and which recording set it.

    Bounding the upper confidence limit rather than the estimate is what
    makes the bound cover the true PSD where a bin holds few ordinates (the
    lowest frequencies): at level 0.95, each recording's limit is below the
    truth with probability 0.05 per bin, and the envelope only if all are.

    All recordings must share the sample interval and PSD parameters; the
    grid is the bins every recording has (those of the shortest record).
    """
    dts = {round(s.attrs["sample_interval_s"], 12) for s in specs}
    if len(dts) != 1:
        raise InputError("imu.recordings", f"recordings have different sample intervals: {sorted(dts)} s")
    chans = [list(map(str, s["channel"].values)) for s in specs]
    if any(c != chans[0] for c in chans):
        raise InputError(
            "imu.recordings",
            "recordings have different channels: "
            + "; ".join(f"{s.attrs['recording']}: {', '.join(c)}" for s, c in zip(specs, chans)),
        )
    common = specs[0]["frequency"].values
    for s in specs[1:]:
        common = np.intersect1d(common, s["frequency"].values)  # same bins where the records overlap
    if common.size < 3:
        lens = ", ".join(f"{s.attrs['recording']} {s.attrs['duration_s']:.0f} s" for s in specs)
        raise InputError(
            "imu.recordings", f"recordings share fewer than 3 PSD bins ({lens}); use recordings of one length"
        )
    stack = np.stack([s["psd_upper"].sel(frequency=common).values for s in specs])  # recording, channel, frequency
    k = stack.argmax(axis=0)
    names = np.array([s.attrs["recording"] for s in specs])
    return xr.Dataset(
        {
            "envelope": (
                ("channel", "frequency"),
                stack.max(axis=0),
                {"long_name": "max over recordings of the PSD upper confidence limit"},
            ),
            "recording": (("channel", "frequency"), names[k], {"long_name": "recording setting the envelope"}),
        },
        coords={
            "channel": specs[0]["channel"].values,
            "kind": ("channel", specs[0]["kind"].values),
            "units": ("channel", specs[0]["units"].values),
            "frequency": ("frequency", common, {"units": "Hz"}),
        },
        attrs={"sample_interval_s": specs[0].attrs["sample_interval_s"], "psd_convention": PSD_CONVENTION},
    )


def fit_channels(env: xr.Dataset, tau_grid: np.ndarray) -> dict[str, CompositeFit]:
    """:func:`tropobound.bound.fit_composite` for every channel of the envelope."""
    dt = env.attrs["sample_interval_s"]
    f = env["frequency"].values
    return {
        str(c): fit_composite(env["envelope"].sel(channel=c).values, f, dt, tau_grid) for c in env["channel"].values
    }


def datasheet_specs() -> pd.DataFrame:
    """The manufacturer noise figures shipped with the package (STIM300, ADIS16405, ADIS16488)."""
    from importlib.resources import files

    return pd.read_csv(files("tropobound") / "data" / "imu_datasheet_specs.csv")


def spec_for(name: str, kind: str):
    """The datasheet PSD (white + flicker, :func:`tropobound.allan.spec_model`) of IMU ``name`` for a sensor kind."""
    df = datasheet_specs()
    row = df[df["imu"] == name]
    if row.empty:
        raise InputError("imu.datasheet", f"no datasheet for IMU {name!r}; known: {', '.join(df['imu'])}")
    r = row.iloc[0]
    if kind == "gyro":
        return spec_model("gyro", float(r["gyro_arw_deg_per_sqrt_h"]), float(r["gyro_bias_instability_deg_per_h"]))
    return spec_model("accel", float(r["accel_vrw_m_per_s_per_sqrt_h"]), float(r["accel_bias_instability_mg"]))


def model_json(
    fits: dict[str, CompositeFit], env: xr.Dataset, specs: list[xr.Dataset], spec_name: str | None, provenance: dict
) -> dict:
    """``results/imu/model.json``: per channel the bound (Table 1 parameters, SI and datasheet units), its
    discrete-time state-space form, its margin, the turn-on biases and how it compares with the datasheet."""
    dt = env.attrs["sample_interval_s"]
    f = env["frequency"].values
    out = {
        "model": "white+fogm+random_walk (Eq. 26)",
        "psd_convention": PSD_CONVENTION,
        "sample_interval_s": dt,
        "psd_method": f"{specs[0].attrs['psd_method']} ({specs[0].attrs['psd_segments']} segments), "
        f"{specs[0].attrs['bins_per_decade']} log bins per decade, bounded at the upper "
        f"{specs[0].attrs['psd_confidence']:g} confidence limit",
        "n_recordings": len(specs),
        "recordings": [s.attrs["recording"] for s in specs],
        "frequency_band_hz": [float(f[0]), float(f[-1])],
        "objective": "mean ratio of bound to envelope over the log-spaced grid (linear program per tau_G)",
        "datasheet": spec_name,
        "channels": {},
        "provenance": provenance,
    }
    for c, fit in fits.items():
        kind = str(env["kind"].sel(channel=c).values)
        unit = SI[kind]
        biases = np.array([float(s["turn_on_bias"].sel(channel=c)) for s in specs])
        N = float(np.sqrt(fit.level))
        entry = {
            "kind": kind,
            "units": unit,
            "white_level": fit.level,
            "N0": 2 * fit.level,
            "N": N,
            "sigma_G": fit.sigma_g,
            "tau_G_s": fit.tau_g,
            "K": fit.K,
            "objective_mean_ratio": fit.objective,
            "min_margin_db": fit.min_margin_db,
            "min_margin_frequency_hz": fit.margin_frequency,
            "discrete": fit.discrete(dt),
            "turn_on_bias": biases.tolist(),
            "bias_repeatability": float(biases.std(ddof=1)) if biases.size > 1 else None,
            "datasheet_units": _datasheet_units(kind, N, fit),
        }
        if spec_name:
            spec = spec_for(spec_name, kind)
            ratio = fit.model.sampled_psd(f, dt) / spec.sampled_psd(f, dt)
            entry["bound_over_datasheet"] = {
                "min": float(ratio.min()),
                "max": float(ratio.max()),
                "at_max_hz": float(f[int(np.argmax(ratio))]),
            }
            entry["datasheet_below_envelope_fraction"] = float(
                np.mean(spec.sampled_psd(f, dt) < env["envelope"].sel(channel=c).values)
            )
        out["channels"][c] = entry
    return out


def _datasheet_units(kind: str, N: float, fit: CompositeFit) -> dict:
    """The bound in the units datasheets use: random walk per sqrt(h), FOGM sigma in deg/h or mg."""
    if kind == "gyro":
        return {
            "arw_deg_per_sqrt_h": N / DEG * 60,
            "sigma_G_deg_per_h": fit.sigma_g / DEG * 3600,
            "rrw_deg_per_h_per_sqrt_h": fit.K / DEG * 3600 * 60,
        }
    return {
        "vrw_m_per_s_per_sqrt_h": N * 60,
        "sigma_G_mg": fit.sigma_g / G0 * 1e3,
        "rrw_m_per_s2_per_sqrt_h": fit.K * 60,
    }


def composite_model(entry: dict):
    """The bound of one channel of ``model.json`` as a :class:`tropobound.models.SumModel`."""
    from .models import FOGM, RandomWalk, SumModel, WhiteNoise

    return SumModel(
        (WhiteNoise(entry["white_level"]), FOGM(entry["sigma_G"], entry["tau_G_s"]), RandomWalk(entry["K"]))
    )


def feasible_table(fits: dict[str, CompositeFit]) -> pd.DataFrame:
    """``results/imu/feasible.csv``: every (channel, tau_G) bound of the scan; ``chosen`` marks the fit."""
    rows = []
    for c, fit in fits.items():
        for r in fit.feasible:
            rows.append(
                {
                    "channel": c,
                    "tau_g_s": float(r["tau_g_s"]),
                    "white_level": float(r["level"]),
                    "N0": 2 * float(r["level"]),
                    "sigma_g": float(r["sigma_g"]),
                    "K": float(r["K"]),
                    "objective": float(r["objective"]),
                    "chosen": bool(r["tau_g_s"] == fit.tau_g),
                }
            )
    return pd.DataFrame(rows)
