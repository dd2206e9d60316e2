"""The embedded default data: a deterministic synthetic fleet of tropospheric residuals.

Each station is a FOGM process (its own sigma and tau, a few cm and a few
hours to a day) whose standard deviation is modulated with the seasons at
some stations (slowly varying nonstationarity, paper Section 5.1), plus
white noise of a few mm, random missing epochs and, at some stations,
multi-day outages. One station carries a storm-like mean step of about
10 cm lasting days (paper, Appendix A). The generating parameters are
returned so that tests can compare estimates with the truth.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.ids import station_names
from tropobound.io.cf import history_line
from tropobound.io.residuals import POSITION_ATTRS, residual_encoding
from tropobound.noise.models import FOGM, WhiteNoise

__all__ = [
    "DAY",
    "PARAMETER_KEYS",
    "StationTruth",
    "station_names",
    "sigma_profile",
    "generate_fleet",
    "write_fleet",
    "truth_to_json",
    "truth_from_json",
    "true_max_psd",
    "storm_profile",
    "storm_station_series",
]

DAY = 86400.0

#: The per-station generating parameters :func:`generate_fleet` accepts in place of its drawn ones.
PARAMETER_KEYS = ("sigma_m", "tau_s", "white_sigma_m", "seasonal_amplitude", "record_days")


@dataclass
class StationTruth:
    """Generating parameters of one synthetic station (SI units)."""

    station: str
    sigma_m: float
    tau_s: float
    white_sigma_m: float
    seasonal_amplitude: float
    seasonal_peak_doy: float
    gap_fraction: float
    outages: list = field(default_factory=list)  # [[start_iso, end_iso], ...]
    storm: dict | None = None  # {"start", "end", "step_m"}

    @property
    def sigma_max_m(self) -> float:
        """Largest instantaneous FOGM standard deviation over the year, m."""
        return self.sigma_m * (1.0 + self.seasonal_amplitude)


def sigma_profile(t_doy: np.ndarray, sigma: float, amplitude: float, peak_doy: float, year_days: float) -> np.ndarray:
    """Seasonal standard deviation ``sigma (1 + a cos(2 pi (doy - peak)/year))``, m."""
    if amplitude == 0:  # the same numbers without the cosine: most stations have no seasonal change
        return np.full(np.shape(t_doy), float(sigma))
    return sigma * (1.0 + amplitude * np.cos(2 * np.pi * (t_doy - peak_doy) / year_days))


def _stations(
    *,
    seed,
    n_stations,
    year,
    sample_interval_s,
    days,
    sigma_range_m,
    tau_range_s,
    white_range_m,
    seasonal_fraction,
    seasonal_amplitude_range,
    gap_fraction_range,
    outage_fraction,
    storm_station,
    storm_doy,
    storm_step_m,
    storm_sigma_m,
    storm_tau_s,
    parameters,
) -> Iterator:
    """Return the fleet in generation order: the time axis, then (series, truth) per station, then (lat, lon, height).

    One generator, so that :func:`generate_fleet` (in memory) and :func:`write_fleet`
    (chunk by chunk) draw the same numbers from one ``numpy.random.default_rng(seed)``;
    the arguments and their defaults are :func:`generate_fleet`'s (:func:`_arguments`).
    """
    from scipy import signal  # here, not at the top: the workflow imports this module to name stations

    rng = np.random.default_rng(seed)
    start = np.datetime64(f"{year}-01-01T00:00:00", "ns")
    year_days = 366.0 if pd.Timestamp(f"{year}-12-31").day_of_year == 366 else 365.0
    n_days = year_days if days is None else float(days)
    n = int(round(n_days * DAY / sample_interval_s))
    dt = sample_interval_s
    time = start + (np.arange(n) * dt * 1e9).astype("timedelta64[ns]")
    doy = 1.0 + np.arange(n) * dt / DAY
    names = station_names(n_stations)
    yield time
    for s, name in enumerate(names):
        sigma = float(rng.uniform(*sigma_range_m))
        tau = float(np.exp(rng.uniform(*np.log(tau_range_s))))
        white = float(rng.uniform(*white_range_m))
        seasonal = rng.random() < seasonal_fraction
        amp = float(rng.uniform(*seasonal_amplitude_range)) if seasonal else 0.0
        peak = float(rng.uniform(1, year_days))
        is_storm = storm_station is not None and s == storm_station and n_days >= storm_doy[1]
        if is_storm:  # drawn above all the same, so the other stations do not depend on it
            sigma, tau, amp = storm_sigma_m, storm_tau_s, 0.0
        if parameters is not None:  # drawn above all the same: the rest of the stream is the default fleet's
            sigma, tau, white, amp = (float(parameters[k][s]) for k in PARAMETER_KEYS[:4])
        sig_t = sigma_profile(doy, sigma, amp, peak, year_days)
        phi, _ = FOGM(1.0, tau).discrete(dt)
        drive = rng.standard_normal(n) * sig_t * np.sqrt(1 - phi**2)
        x0 = sig_t[0] * rng.standard_normal()
        series = signal.lfilter([1.0], [1.0, -phi], drive, zi=[phi * x0])[0]
        series += white * rng.standard_normal(n)
        p_gap = float(rng.uniform(*gap_fraction_range))
        series[rng.random(n) < p_gap] = np.nan
        if parameters is not None and "record_days" in parameters:
            series[doy - 1.0 >= float(parameters["record_days"][s])] = np.nan
        outages = []
        if rng.random() < outage_fraction:
            for _ in range(int(rng.integers(1, 4))):
                length = int(rng.uniform(1, 5) * DAY / dt)
                i0 = int(rng.integers(0, max(n - length, 1)))
                series[i0 : i0 + length] = np.nan
                outages.append([str(time[i0]), str(time[min(i0 + length, n) - 1])])
        storm = None
        if is_storm:
            sel = (doy >= storm_doy[0]) & (doy < storm_doy[1])
            series[sel] += storm_step_m
            idx = np.flatnonzero(sel)
            storm = {"start": str(time[idx[0]]), "end": str(time[idx[-1]]), "step_m": storm_step_m}
        yield series, StationTruth(name, sigma, tau, white, amp, peak, p_gap, outages, storm)
    yield rng.uniform(-70, 70, n_stations), rng.uniform(-180, 180, n_stations), rng.uniform(0, 2500, n_stations)


def generate_fleet(
    seed: int = 2018,
    n_stations: int = 100,
    year: int = 2018,
    sample_interval_s: float = 300.0,
    days: float | None = None,
    *,
    sigma_range_m: tuple[float, float] = (0.02, 0.06),
    tau_range_s: tuple[float, float] = (3 * 3600.0, 24 * 3600.0),
    white_range_m: tuple[float, float] = (0.002, 0.005),
    seasonal_fraction: float = 0.3,
    seasonal_amplitude_range: tuple[float, float] = (0.2, 0.4),
    gap_fraction_range: tuple[float, float] = (0.005, 0.03),
    outage_fraction: float = 0.1,
    storm_station: int | None = 7,
    storm_doy: tuple[float, float] = (234.0, 241.0),
    storm_step_m: float = 0.10,
    storm_sigma_m: float = 0.025,
    storm_tau_s: float = 8 * 3600.0,
    parameters: dict[str, np.ndarray] | None = None,
) -> tuple[xr.Dataset, list[StationTruth]]:
    """Generate the synthetic fleet.

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``; the output is a pure function
        of the arguments.
    n_stations : int
        Number of stations.
    year : int
        Calendar year of the epochs (starts 1 January 00:00 UTC).
    sample_interval_s : float
        Sample interval, s.
    days : float, optional
        Record length, days; default the whole year.
    storm_station : int or None
        Index of the station with the storm step (None: no storm, or when the
        record does not reach ``storm_doy``). Like KOKV in the paper's
        Figure 6, that station is quiet outside the storm (``storm_sigma_m``,
        ``storm_tau_s``, no seasonal change), so the step stands out as it
        does there.
    parameters : dict of str to numpy.ndarray, optional
        Per station (one value each), the generating parameters in place of the drawn ones (:data:`PARAMETER_KEYS`):
        ``sigma_m`` (m), ``tau_s`` (s), ``white_sigma_m`` (m), ``seasonal_amplitude`` and optionally
        ``record_days`` (the station's record ends after that many days: a short record). The ranges are drawn all
        the same, so gaps, outages and positions are the default fleet's. Used to draw a fleet of a population law
        (:mod:`tropobound.synthetic.laws`).

    Returns
    -------
    dataset : xarray.Dataset
        ``residual`` (m) on ``(station, time)`` following the input contract.
    truth : list of StationTruth
    """
    it = _stations(**_arguments(locals()))
    time = next(it)
    names = station_names(n_stations)
    x = np.empty((n_stations, time.size))
    truth: list[StationTruth] = []
    for s in range(n_stations):
        x[s], t = next(it)
        truth.append(t)
    lat, lon, height = next(it)
    ds = xr.Dataset(
        {"residual": (("station", "time"), x, {"units": "m", "long_name": "synthetic tropospheric residual"})},
        coords={
            "station": ("station", np.array(names, dtype=object)),
            "time": ("time", time),
            **{c: ("station", v, POSITION_ATTRS[c]) for c, v in zip(("lat", "lon", "height"), (lat, lon, height))},
        },
        attrs={
            "Conventions": "CF-1.8",
            "title": "tropobound synthetic fleet of tropospheric residuals",
            "source": f"tropobound.synthetic.generate_fleet(seed={seed}, n_stations={n_stations}, year={year})",
        },
    )
    return ds, truth


def _arguments(given: dict) -> dict:
    """Every argument of :func:`generate_fleet`: ``given``, the rest at their defaults."""
    bound = inspect.signature(generate_fleet).bind(**given)
    bound.apply_defaults()
    return dict(bound.arguments)


def write_fleet(path: str | os.PathLike, chunk_stations: int = 64, **kwargs) -> list[StationTruth]:
    """:func:`generate_fleet` written to a netCDF4 file station by station: memory holds one chunk.

    The same numbers as :func:`generate_fleet` with the same arguments (one
    generator draws them in the same order); ``residual`` is stored as the
    validated copy is (:func:`tropobound.io.residuals.residual_encoding`), so a 10,000-station year (8 GB
    of float64) is written on any machine. The file is written to a
    temporary name and renamed at the end.

    Returns
    -------
    list of StationTruth
    """
    import netCDF4

    from tropobound.io.files import atomic_output

    n_stations = int(kwargs.get("n_stations", 100))
    seed, year = kwargs.get("seed", 2018), kwargs.get("year", 2018)
    it = _stations(**_arguments(kwargs))
    time = next(it)
    names = station_names(n_stations)
    truth: list[StationTruth] = []
    t0 = time[0]
    with atomic_output(path, ".nc.tmp") as tmp, netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
        nc.setncatts(
            {
                "Conventions": "CF-1.8",
                "featureType": "timeSeries",
                "history": history_line(timed=False),  # the same arguments, the same bytes
                "title": "tropobound synthetic fleet of tropospheric residuals",
                "source": f"tropobound.synthetic.generate_fleet(seed={seed}, n_stations={n_stations}, year={year})",
            }
        )
        nc.createDimension("station", n_stations)
        nc.createDimension("time", time.size)
        st = nc.createVariable("station", str, ("station",))
        st.cf_role = "timeseries_id"
        st[:] = np.array(names, dtype=object)
        tv = nc.createVariable("time", "f8", ("time",))
        tv.units = f"seconds since {np.datetime_as_string(t0, unit='s').replace('T', ' ')}"
        tv.standard_name, tv.calendar = "time", "standard"
        tv[:] = (time - t0) / np.timedelta64(1, "s")
        enc = residual_encoding(time.size)
        res = nc.createVariable(
            "residual",
            "f8",
            ("station", "time"),
            zlib=enc["zlib"],
            chunksizes=enc["chunksizes"],
            fill_value=enc["_FillValue"],
        )
        res.units, res.long_name = "m", "synthetic tropospheric residual"
        block = []
        for s in range(n_stations):
            series, t = next(it)
            block.append(series)
            truth.append(t)
            if len(block) == chunk_stations or s == n_stations - 1:
                res[s + 1 - len(block) : s + 1, :] = np.asarray(block)
                block = []
        for name, vals in zip(("lat", "lon", "height"), next(it)):
            v = nc.createVariable(name, "f8", ("station",))
            v.setncatts(POSITION_ATTRS[name])
            v[:] = vals
        res.coordinates = "lat lon height"
    return truth


def truth_to_json(truth: list[StationTruth]) -> list[dict]:
    """Return the truths as JSON-ready dicts."""
    return [asdict(t) for t in truth]


def truth_from_json(rows: list[dict]) -> list[StationTruth]:
    """Rebuild the truths from :func:`truth_to_json`'s dicts."""
    return [StationTruth(**r) for r in rows]


def true_max_psd(t: StationTruth, f: np.ndarray, dt: float) -> np.ndarray:
    """Return the true sampled PSD (m^2/Hz, two-sided) of the station's noisiest stretch.

    The FOGM at its largest seasonal sigma plus the white noise, as sampled
    every ``dt``; the storm step is a fault, not part of the noise.
    """
    return FOGM(t.sigma_max_m, t.tau_s).sampled_psd(f, dt) + WhiteNoise(t.white_sigma_m**2 * dt).psd(f)


def storm_profile(n: int, start: int, duration: int, ramp: int) -> np.ndarray:
    """Return a storm's mean change of unit size over ``n`` samples.

    From ``start``, a linear ramp of ``ramp`` samples up, held until ``start + duration``, a ramp of ``ramp`` samples
    down (Appendix A's shape: the detector's own template, :func:`tropobound.segmentation.faults.trapezoid`).
    """
    from tropobound.segmentation.faults import trapezoid

    r = np.zeros(n)
    prof = trapezoid(duration, ramp)
    stop = min(n, start + prof.size)
    r[start:stop] = prof[: stop - start]
    return r


def storm_station_series(
    rng: np.random.Generator,
    n: int,
    dt: float,
    sigma: float,
    tau: float,
    white: float = 0.004,
    gap_fraction: float = 0.02,
    step_m: float = 0.0,
    start: int = 0,
    duration_s: float = 7 * DAY,
    ramp_s: float = 6 * 3600.0,
) -> np.ndarray:
    """One station's residuals (m).

    A stationary FOGM (``sigma`` m, ``tau`` s) plus white noise, random gaps, and optionally a storm of ``step_m``
    (:func:`storm_profile`) from sample ``start``: the fault-power benchmark's and tests' station.
    """
    from scipy import signal

    phi, _ = FOGM(1.0, tau).discrete(dt)
    drive = rng.standard_normal(n) * sigma * np.sqrt(1 - phi**2)
    x = signal.lfilter([1.0], [1.0, -phi], drive, zi=[phi * sigma * rng.standard_normal()])[0]
    x += white * rng.standard_normal(n)
    if step_m:
        x += step_m * storm_profile(n, start, int(round(duration_s / dt)), int(round(ramp_s / dt)))
    x[rng.random(n) < gap_fraction] = np.nan
    return x
