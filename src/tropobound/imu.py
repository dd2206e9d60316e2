"""Static IMU recordings to a bounding model per channel in one call, without Snakemake (Section 5.2).

:func:`fit` runs, in memory, what the workflow's ``imu`` target runs on
files: each recording's contract check, turn-on bias, log-binned two-sided
PSD with its upper confidence limit and Allan deviation; the envelope over
the recordings per channel; the white + FOGM + random-walk bound (Eq. 26);
holding each recording out in turn and the lift to its calibrated coverage. The settings are
the ``imu`` keys of ``config/config.yaml``, with the schema's defaults.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from tropobound.config import settings as _settings
from tropobound.config_types import ImuSection, section
from tropobound.errors import InputError
from tropobound.io.imu import recording_dataset, uniform_times, validate_recording
from tropobound.noise.bound import CompositeFit
from tropobound.noise.models import NoiseModel
from tropobound.stages.imu import fit_imu, read_recording, recording_spectra

__all__ = ["ImuBound", "fit"]


@dataclass(frozen=True)
class ImuBound:
    """What :func:`fit` returns.

    Attributes
    ----------
    models : dict of str to NoiseModel
        Per channel, the bound offered (lifted to ``imu.bound.coverage``), in SI
        units (rad/s for gyros, m/s2 for accelerometers).
    fits : dict of str to CompositeFit
        The fits behind them: white level ``N0``, FOGM ``sigma_G`` and
        ``tau_G``, random walk ``K``, margins.
    envelope : xarray.Dataset
        ``envelope`` and ``bound`` on ``(channel, frequency)`` (Hz), two-sided
        PSDs: the workflow's ``results/imu/envelope.nc``.
    spectra : list of xarray.Dataset
        Each recording's spectrum and Allan deviation.
    coverage : dict of str to dict
        Per channel, the leave-one-recording-out record and ``applied_db``.
    settings : dict
        The full configuration used, defaults filled in.
    record : dict
        The model record, field for field the workflow's ``results/imu/model.json`` for the same recordings and
        settings (but the inputs: names and digests of what was given).
    """

    models: dict[str, NoiseModel]
    fits: dict[str, CompositeFit]
    envelope: xr.Dataset
    spectra: list[xr.Dataset]
    coverage: dict[str, dict]
    settings: dict = field(repr=False)
    record: dict = field(default_factory=dict, repr=False)


def _recording(
    item, i: int, dt: float | None, channels: Sequence[str] | None, units: Sequence[str] | None, imu: ImuSection
) -> xr.Dataset:
    limits = imu.limits
    if isinstance(item, str | os.PathLike):
        return read_recording(item, imu)
    if isinstance(item, xr.Dataset):
        return validate_recording(item, limits=limits)
    x = np.asarray(item, dtype=float)
    name, source = f"recording_{i:02d}", "<recordings given to tropobound.imu.fit>"
    if x.ndim != 2 or dt is None or channels is None or units is None:
        raise InputError(source, f"{name}: an array needs shape (time, channel), dt, channels and units")
    if len(channels) != x.shape[1] or len(units) != x.shape[1]:
        raise InputError(source, f"{name}: {x.shape[1]} channels, but {len(channels)} names and {len(units)} units")
    rec = recording_dataset(name, source, uniform_times(x.shape[0], float(dt)), x, list(channels), list(units))
    return validate_recording(rec, limits=limits)


def fit(
    recordings: Sequence,
    dt: float | None = None,
    *,
    config: Mapping | None = None,
    channels: Sequence[str] | None = None,
    units: Sequence[str] | None = None,
    threads: int = 1,
) -> ImuBound:
    """Bound every channel of static IMU recordings by white + FOGM + random walk (Eq. 26), as the workflow does.

    Parameters
    ----------
    recordings : sequence
        Files (``.nc``, ``.csv``, ``.rda``, read as ``imu.recordings`` are),
        datasets of the recording contract (``signal`` on ``time x channel``
        in SI units, with ``kind`` and ``units`` on ``channel``), or numpy
        arrays on ``(time, channel)`` with ``dt``, ``channels`` and ``units``.
    dt : float, optional
        Sample interval of array recordings, s.
    config : mapping, optional
        Settings by the keys of ``config/config.yaml``, e.g.
        ``{"imu": {"psd": {"segments": 8}}}``; the rest are the workflow's defaults.
    channels, units : sequence of str, optional
        Names and units (e.g. ``deg/s``, ``g``, ``rad/s``, ``m/s2``) of the
        array recordings' columns.
    threads : int
        Threads per recording (channels in parallel).

    Returns
    -------
    ImuBound

    Raises
    ------
    tropobound.errors.InputError
        A recording that breaks the contract, named with the problem.
    tropobound.errors.ConfigError
        A setting the schema or the consistency checks refuse.
    """
    if isinstance(recordings, str | os.PathLike | xr.Dataset | np.ndarray):
        recordings = [recordings]
    cfg = _settings(dict(config or {}))
    imu = section("imu", cfg["imu"])
    recs = [_recording(r, i, dt, channels, units, imu) for i, r in enumerate(recordings)]
    specs = [recording_spectra(rec, imu, threads=threads) for rec in recs]
    res = fit_imu(specs, imu, {str(sp.attrs["recording"]): _digest(rec) for rec, sp in zip(recs, specs)})
    models = {c: f.model for c, f in res.fits.items()}
    return ImuBound(models, res.fits, res.envelope, specs, res.coverage, cfg, res.record)


def _digest(rec: xr.Dataset) -> str:
    """SHA-256 of a recording's samples as read (SI units)."""
    return hashlib.sha256(np.ascontiguousarray(rec["signal"].values).tobytes()).hexdigest()
