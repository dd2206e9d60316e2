"""The workflow's method as one call, without Snakemake: residuals in, a bounding model out.

:func:`fit_bound` runs, in memory, what the workflow's jobs run on files:
validation against the data contract, segmentation and classification
(Section 3, Appendix A), the windowed ACF-to-PSD estimates of each segment
(Eq. 11-13), the envelope over every segment of every station (Eq. 19), the
calibration of its coverage on stations held out one at a time, and the
bound (a FOGM, Section 5.1, or the configured model) lifted to it. The settings are the workflow's: the keys of
``config/config.yaml``, with the schema's defaults for whatever is not given. The fit itself is
:func:`tropobound.stages.fleet.fit_fleet`, the function rule ``fit_bound`` runs.

Memory holds the whole fleet at once: this is for a notebook's few to few
hundred stations. A fleet of thousands is the workflow's job, which holds
one batch of stations per job.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from tropobound.config import settings as _settings
from tropobound.config_types import IMU_READ_KEYS, Settings, section
from tropobound.errors import InputError
from tropobound.io.residuals import validate_residuals
from tropobound.noise.models import NoiseModel
from tropobound.stages.coverage import Calibration, held_out_envelopes
from tropobound.stages.fit import IN_MEMORY, FleetFit, fleet_envelope
from tropobound.stages.fleet import fit_fleet
from tropobound.stages.monitor import MonitorResult, monitor_fleet, read_deployed
from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra, segments_table

__all__ = ["FleetBound", "export", "fit_bound", "fleet_spectra", "monitor", "residual_dataset"]

POSITIONS = ("lat", "lon", "height")


@dataclass(frozen=True)
class FleetBound:
    """What :func:`fit_bound` returns.

    Attributes
    ----------
    model : NoiseModel
        The bound offered (lifted to ``bound.coverage``, plus ``bound.margin_db``):
        its ``sampled_psd(f, dt)`` lies on or above the envelope at every frequency.
    fit : FleetFit
        The fit behind it: ``kind``, ``sigma`` (m), ``tau`` (s), the frontier,
        the minimum margin and where it falls, and the inflation applied.
    envelope : xarray.Dataset
        On ``frequency`` (Hz): ``envelope`` (Eq. 19, m2/Hz, two-sided), the
        station and segment that set it, ``bound`` and ``margin`` (dB); the
        same as the workflow's ``results/envelope.nc``.
    segments : pandas.DataFrame
        Every segment of every station with its category, statistics and, for
        faults, step and statistic: the workflow's ``segments.csv``.
    coverage : dict
        The calibration (stations, or station-years when the record spans
        two, held out one at a time): the coverage statement, requested and
        reached, the scores; the workflow's ``model/coverage.json``.
    inflation_db : float
        What the calibration and ``bound.margin_db`` raised the fitted model's PSD by, dB.
    calibration : Calibration
        Every held-out unit's score (:class:`tropobound.stages.coverage.Calibration`).
    settings : dict
        The full configuration used, defaults filled in.
    record : dict
        The model record, field for field the workflow's ``model/fit.json`` for the same data and settings
        (but the input's name and digest: the data in memory, not a file).
    """

    model: NoiseModel
    fit: FleetFit
    envelope: xr.Dataset
    segments: pd.DataFrame
    coverage: dict
    inflation_db: float
    settings: dict = field(repr=False)
    calibration: Calibration | None = field(default=None, repr=False)
    record: dict = field(default_factory=dict, repr=False)


def _station_ids(n: int) -> list[str]:
    return [f"S{i:03d}" for i in range(n)]


def residual_dataset(
    residuals: xr.DataArray | xr.Dataset | np.ndarray,
    dt: float | None = None,
    variable: str = "residual",
    units: str = "m",
    start: str = "2000-01-01",
) -> xr.Dataset:
    """Return the data contract's dataset from what a notebook holds.

    ``residual`` on ``station x time`` with ``lat``, ``lon``, ``height``; not yet checked (:func:`fit_bound` checks it).

    Parameters
    ----------
    residuals : xarray.Dataset, xarray.DataArray or numpy.ndarray
        A Dataset with ``variable``; a DataArray on ``(station, time)`` or on
        ``time`` alone (one station); a numpy array of one station's series or
        of ``(station, time)``. NaN marks a missing epoch.
    dt : float, optional
        Sample interval, s: needed where there is no datetime ``time``
        coordinate (numpy input), and then the epochs start at ``start``.
    variable : str
        The residual variable of a Dataset.
    units : str
        Units of the values where the input does not say (``units``
        attribute): m, cm or mm.
    start : str
        The first epoch of a series without times.
    """
    if isinstance(residuals, xr.Dataset):
        if variable not in residuals:
            raise InputError(IN_MEMORY, f"no variable {variable!r} (variables are {sorted(map(str, residuals))})")
        ds = residuals
        da = residuals[variable]
    else:
        da = residuals if isinstance(residuals, xr.DataArray) else xr.DataArray(np.asarray(residuals, dtype=float))
        ds = None
    if da.ndim == 1:
        da = da.expand_dims(station=_station_ids(1)) if "station" not in da.coords else da.expand_dims("station")
    if "time" not in da.dims or "station" not in da.dims:
        if da.ndim != 2 or not isinstance(residuals, np.ndarray):
            raise InputError(IN_MEMORY, f"expected dimensions ('station', 'time'), got {da.dims}")
        da = da.rename(dict(zip(da.dims, ("station", "time"))))
    da = da.transpose("station", "time")
    if "time" not in da.coords or not np.issubdtype(da["time"].dtype, np.datetime64):
        if dt is None:
            raise InputError(IN_MEMORY, "no datetime 'time' coordinate: give the sample interval dt (s)")
        t0 = np.datetime64(start, "ns")
        da = da.assign_coords(time=t0 + (np.arange(da.sizes["time"]) * float(dt) * 1e9).astype("timedelta64[ns]"))
    if "station" not in da.coords:
        da = da.assign_coords(station=_station_ids(da.sizes["station"]))
    src = ds if ds is not None else da
    have = src.variables if isinstance(src, xr.Dataset) else src.coords
    n = da.sizes["station"]
    coords = {c: ("station", np.asarray(src[c].values, float) if c in have else np.zeros(n)) for c in POSITIONS}
    attrs = dict(da.attrs)
    attrs.setdefault("units", units)
    return xr.Dataset(
        {"residual": (("station", "time"), np.asarray(da.values, dtype=float), attrs)},
        coords={"station": da["station"].values.astype(str), "time": da["time"].values, **coords},
    )


def fleet_spectra(dataset: xr.Dataset, cfg: Settings, *, threads: int = 1) -> tuple[xr.Dataset, list[xr.Dataset]]:
    """Check the data, then estimate every station's segments and spectra: what :func:`fit_bound` starts from.

    The data contract's checks of :func:`residual_dataset`'s output, then every station's segments and Eq. 13 estimates,
    with the settings ``cfg``. Returns the validated dataset (m) and the stations' spectra.
    """
    params = SpectralParams.from_settings(cfg)
    ds = validate_residuals(dataset, IN_MEMORY, "residual", **params.contract_limits(cfg.validation))
    return ds, batch_spectra(ds, params, threads=threads, scheduler="threads")


def fit_bound(
    residuals: xr.DataArray | xr.Dataset | np.ndarray,
    dt: float | None = None,
    *,
    config: Mapping | None = None,
    variable: str = "residual",
    units: str = "m",
    threads: int = 1,
) -> FleetBound:
    """Fit a PSD-bounding error model to tropospheric residuals (Sections 3 to 5), as the workflow does.

    Parameters
    ----------
    residuals : xarray.Dataset, xarray.DataArray or numpy.ndarray
        Residuals, m (or ``units``), on ``station x time``, NaN for missing
        epochs (:func:`residual_dataset` says what is accepted). Without
        ``lat``/``lon``/``height`` the stations are put at 0 deg, 0 deg, 0 m
        (positions only label the report's map).
    dt : float, optional
        Sample interval, s, for input without a datetime ``time`` coordinate.
    config : mapping, optional
        Settings by the keys of ``config/config.yaml`` (nested), e.g.
        ``{"bound": {"model": "fogm_white"}, "window": {"T1_s": 3600, "T2_s": 7200}}``;
        the rest are the workflow's defaults.
    variable, units : str
        As in :func:`residual_dataset`.
    threads : int
        Threads for the segment PSDs (Dask's threaded scheduler).

    Returns
    -------
    FleetBound

    Raises
    ------
    tropobound.errors.InputError
        Input that breaks the data contract (naming the station and the
        problem), as the workflow's validation would.
    tropobound.errors.ConfigError
        A setting the schema or the consistency checks refuse.

    Examples
    --------
    Two weeks of one station at 1-min sampling, a FOGM of 5 cm and 1 h, with a window of 2 h to 4 h:

    >>> import numpy as np, tropobound
    >>> from tropobound.synthetic.fleet import storm_station_series
    >>> x = storm_station_series(np.random.default_rng(0), 20160, 60.0, 0.05, 3600.0)
    >>> b = tropobound.fit_bound(x, dt=60.0, config={"window": {"T1_s": 7200, "T2_s": 14400}})
    >>> bool((b.envelope["bound"] >= b.envelope["envelope"]).all())
    True
    """
    cfg = _settings(dict(config or {}))
    typed = section("", cfg)
    ds, spectra = fleet_spectra(residual_dataset(residuals, dt, variable, units), typed, threads=threads)
    step = float(ds.attrs["sample_interval_s"])
    segments = segments_table(spectra)
    res = fit_fleet(
        fleet_envelope([batch_envelope(spectra)]),
        segments,
        [held_out_envelopes(spectra, ds["time"].values[0])],
        step,
        typed,
        by_year=typed.coverage.by_year,
        input_path=None,
        input_sha256=hashlib.sha256(np.ascontiguousarray(ds["residual"].values).tobytes()).hexdigest(),
    )
    return FleetBound(
        res.fit.model, res.fit, res.envelope, segments, res.coverage, res.lift_db, cfg, res.calibration, res.record
    )


def monitor(
    residuals: xr.DataArray | xr.Dataset | np.ndarray,
    model: str | os.PathLike,
    dt: float | None = None,
    *,
    config: Mapping | None = None,
    variable: str = "residual",
    units: str = "m",
    threads: int = 1,
) -> MonitorResult:
    """Judge new residuals against a deployed bound, never refitting it, as ``snakemake monitor`` does.

    The residuals go through the fit's validation, segmentation and Eq. 13 estimates (:func:`fleet_spectra`),
    then :func:`tropobound.stages.monitor.monitor_fleet`, the function rule ``monitor_check`` runs: each segment
    exceeds when the lower ``monitor.confidence`` limit of its estimate lies above the model's PSD somewhere
    (family-wise per station).

    Parameters
    ----------
    residuals, dt, variable, units, threads
        As :func:`fit_bound` takes them.
    model : path-like
        The deployed model (a copy of ``model/fit.json`` or ``fleet_model.json``).
    config : mapping, optional
        Settings by the keys of ``config/config.yaml``; ``window`` and ``psd.estimator`` must be the model's.

    Returns
    -------
    tropobound.stages.monitor.MonitorResult
        ``summary`` is field for field the workflow's ``monitor/summary.json`` for the same data and model.

    Raises
    ------
    tropobound.errors.InputError
        Residuals that break the data contract, or a model that does not match them or the settings.
    """
    cfg = section("", _settings(dict(config or {})))
    deployed = read_deployed(model)
    _, spectra = fleet_spectra(residual_dataset(residuals, dt, variable, units), cfg, threads=threads)
    return monitor_fleet(spectra, deployed, model, cfg.monitor.confidence)


#: The formats ``tropobound export --format`` prints.
EXPORT_FORMATS = ("kalibr", "vins", "rtklib", "json")


def _read_record(path: Path, kind) -> dict:
    import json

    from pydantic import ValidationError

    if not path.is_file():
        raise InputError(path, "no such model record: run the workflow (or `snakemake imu`) in this directory first")
    try:
        record = json.loads(path.read_text())
        kind.model_validate(record)
    except (ValueError, ValidationError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(path, f"not a {kind.__name__} (a tropobound model record): {first}") from None
    return record


def _export_run(prefix: Path, run_dir: Path, dt: float | None, write: bool):
    """Return the tropospheric exports of one run under ``results/[{model}/]`` (rule ``export_model``'s stages)."""
    import json

    from tropobound.io.files import read_table
    from tropobound.io.residuals import open_validated
    from tropobound.records import ModelRecord
    from tropobound.stages.export import export_troposphere

    model = _read_record(prefix / "model" / "fit.json", ModelRecord)
    config = model["provenance"]["config"]
    export = section("export")
    if dt:  # beside the intervals export.dt_s names
        export = section("export", {"dt_s": [*export.dt_s, dt]})
    validation = json.loads((prefix / "data" / "validation.json").read_text())
    store = validation["copy"] or validation["store"]
    variable = "residual" if validation["copy"] else validation["variable"]
    env = xr.load_dataset(prefix / "envelope.nc", engine="netcdf4")
    flt = section("bound.filter", config["bound"]["filter"])
    segments = read_table(prefix / "segments.csv")
    with open_validated(Path(run_dir) / store, variable) as residuals:  # an absolute store stays itself
        res = export_troposphere(model, env, segments, residuals, flt, export)
    if write:
        res.write(prefix / "model" / "exports")
    return res


def _export_imu(results: Path, run_dir: Path, write: bool):
    """Return the IMU exports (rule ``export_imu``'s stages), from ``results/imu/``."""
    from tropobound.records import ImuModelRecord
    from tropobound.stages.export import export_imu, recordings_of

    model = _read_record(results / "imu" / "model.json", ImuModelRecord)
    prov = model["provenance"]
    imu = section("imu", {k: v for k, v in prov["config"].items() if k in IMU_READ_KEYS})
    paths = [p if Path(p).is_absolute() else str(Path(run_dir) / p) for p in prov["inputs"]]
    env = xr.load_dataset(results / "imu" / "envelope.nc", engine="netcdf4")
    res = export_imu(model, env, recordings_of(paths, imu), section("export"))
    if write:
        res.write(results / "imu" / "exports")
    return res


def export(run_dir: str | os.PathLike = ".", *, dt: float | None = None, imu: bool | None = None, write: bool = True):
    """Export a finished run's bounds in the forms the user's filter reads, each still a bound and Kalman-checked.

    What rules ``export_model`` and ``export_imu`` run (:mod:`tropobound.stages.export`), from the records a run
    left in ``run_dir/results``: for every tropospheric run (``results/`` and ``results/{model}/``) the FOGM's
    ``(sigma, tau)`` and discrete ``(phi, q)`` (also at ``dt``, s), RTKLIB's random walk and a white + random-walk
    pair; for an IMU model (``results/imu/``; ``imu`` None: when there is one) kalibr's and VINS-Fusion's pairs.
    With ``write`` the files are (re)written under each run's ``exports/``.

    Returns
    -------
    dict
        ``{"troposphere": {run name: TroposphereExport}, "imu": ImuExport or None}``.

    Raises
    ------
    tropobound.errors.InputError
        No model record in ``run_dir``, or one that is not a tropobound record (named with the file).
    """
    results = Path(run_dir) / "results"
    prefixes = [p.parent.parent for p in sorted(results.glob("*model/fit.json"))]
    prefixes += [p.parent.parent for p in sorted(results.glob("*/model/fit.json"))]
    has_imu = (results / "imu" / "model.json").exists()
    if not prefixes and not (imu or has_imu):
        raise InputError(results / "model" / "fit.json", "no model record: run the workflow here first")
    tropo = {("" if p == results else p.name): _export_run(p, Path(run_dir), dt, write) for p in prefixes}
    do_imu = has_imu if imu is None else imu
    return {"troposphere": tropo, "imu": _export_imu(results, Path(run_dir), write) if do_imu else None}
