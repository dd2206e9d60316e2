"""The IMU stages: per-recording spectra, the per-channel envelope and the Eq. 26 bound, the model record.

Inertial errors contain flicker (1/f) noise, an unstable process whose ACF
cannot be estimated, so the PSDs come from periodograms (:func:`spectra`)
and the bound is the sum of Eq. 26 fitted per channel over all recordings
(:func:`fit_channels`).

Turn-on bias: the mean of a run is its bias (its spread over runs is the
bias repeatability, Eq. 25's ``b_r``); it is reported per recording and
channel and removed before the PSD and the Allan deviation.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Literal

import numpy as np
import pandas as pd
import xarray as xr

from tropobound import __version__
from tropobound.config_types import IMU_MODEL_KEYS, ImuBoundSection, ImuPsdSection, ImuSection, TauGrid
from tropobound.errors import InputError
from tropobound.io.imu import QUANTISED_LEVELS, quantisation
from tropobound.noise.allan import allan_deviation, octave_taus, spec_model
from tropobound.noise.bound import CompositeFit, check_bound, fit_composite
from tropobound.spectral.psd import PSD_CONVENTION, log_bins, periodogram_psd, welch_psd
from tropobound.stages.coverage import (
    Calibration,
    coverage_record,
    recording_coverage,
    spread_shape,
)
from tropobound.stages.fit import grid_edge_warning
from tropobound.units import DEG, G0, SI

__all__ = [
    "ImuSpectraParams",
    "spectra",
    "channel_envelope",
    "find_lines",
    "fit_with_lines",
    "fit_channels",
    "bound_channels",
    "ImuResult",
    "fit_imu",
    "recording_spectra",
    "read_recording",
    "datasheet_specs",
    "named_datasheet",
    "quantisation_check",
    "spec_for",
    "imu_model_record",
    "attach_coverage",
    "composite_model",
    "feasible_table",
]


#: The spectra's frequency coordinate: what :func:`tropobound.spectral.psd.log_bins` places each bin at.
FREQUENCY_ATTRS = {"units": "Hz", "long_name": "mean frequency of the PSD ordinates averaged in the bin"}


#: The ``imu.psd`` section's defaults.
_PSD = ImuPsdSection()


@dataclass(frozen=True)
class ImuSpectraParams:
    """How a recording's PSD is estimated (config ``imu.psd``)."""

    method: Literal["welch", "periodogram"] = _PSD.method
    segments: int = _PSD.segments  # Welch: the record is cut into this many (half-overlapping: 2 segments - 1 averages)
    bins_per_decade: int = _PSD.bins_per_decade
    window: str = "hann"
    confidence: float = _PSD.confidence  # one-sided level of the per-bin upper limit that is bounded (0: the estimate)

    @classmethod
    def from_config(cls, psd: ImuPsdSection) -> ImuSpectraParams:
        """From the ``imu.psd`` configuration."""
        return cls(psd.method, psd.segments, psd.bins_per_decade, confidence=psd.confidence)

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
        """Upper confidence limit of a PSD estimate (:func:`tropobound.spectral.confidence.upper_limit`)."""
        from tropobound.spectral.confidence import upper_limit

        return upper_limit(S, dof, self.confidence)

    def estimate(self, x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Return the frequencies (Hz) and the PSD estimate of ``x`` sampled every ``dt`` seconds, by ``method``."""
        if self.method == "welch":
            return welch_psd(x, dt, self.segments, self.window)
        if self.method == "periodogram":
            return periodogram_psd(x, dt, self.window)
        raise ValueError(f"unknown PSD method {self.method!r}: 'welch' or 'periodogram'")


def spectra(
    rec: xr.Dataset, params: ImuSpectraParams = ImuSpectraParams(), min_clusters: int = 9, threads: int = 1
) -> xr.Dataset:
    """Return a recording's turn-on biases, log-binned two-sided PSDs and Allan deviations, per channel.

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
    from tropobound.stages.parallel import THREADS, fan_out

    dt = float(np.median(np.diff(rec["time"].values)).astype("timedelta64[ns]").astype(np.int64)) / 1e9
    x = rec["signal"].values
    n = x.shape[0]
    bias = x.mean(axis=0)
    taus = octave_taus(n, 1.0 / dt, min_clusters)
    levels, steps = quantisation(x)

    def one(j: int):
        y = x[:, j] - bias[j]
        f, S = params.estimate(y, dt)
        fb, Sb, nb = log_bins(f, S, params.bins_per_decade)
        t, adev, err, _ = allan_deviation(y, 1.0 / dt, taus)
        return fb, Sb, nb, t, adev, err

    out = fan_out(one, range(x.shape[1]), threads, THREADS)  # a closure over the recording: threads only
    fb, nb, t = out[0][0], out[0][2], out[0][3]
    dof = params.dof(nb, n)
    psd = np.stack([o[1] for o in out])
    adev = (np.stack([o[4] for o in out]), np.stack([o[5] for o in out]))
    return _spectra_dataset(rec, params, bias, (fb, psd, nb, dof), (t, *adev), (levels, steps), dt, n)


def _spectra_dataset(rec, params, bias, spectrum, allan, quantised, dt: float, n: int) -> xr.Dataset:
    """Return :func:`spectra`'s dataset from its parts.

    ``spectrum`` is ``(frequency, psd, ordinates, dof)``, ``allan`` ``(tau, adev, adev_err)``, ``quantised``
    ``(levels, steps)``.
    """
    fb, psd, nb, dof = spectrum
    t, adev, adev_err = allan
    levels, steps = quantised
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
            "adev": (("channel", "tau"), adev, {"long_name": "overlapping Allan deviation"}),
            "adev_err": (("channel", "tau"), adev_err, {"long_name": "1-sigma error of adev"}),
        },
        coords={
            "channel": ch.values,
            "kind": ("channel", rec["kind"].values),
            "units": ("channel", rec["units"].values),
            "source_units": ("channel", rec["source_units"].values),
            "levels": ("channel", levels, {"long_name": "distinct values of the channel's samples"}),
            "quantisation_step": (
                "channel",
                steps,
                {"long_name": "least difference between the channel's distinct values", "comment": "units(channel)"},
            ),
            "frequency": ("frequency", fb, FREQUENCY_ATTRS),
            "tau": ("tau", t, {"units": "s", "long_name": "Allan averaging time"}),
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
        }
        | ({"datasheet": rec.attrs["datasheet"]} if rec.attrs.get("datasheet") else {}),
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
            "frequency": ("frequency", common, FREQUENCY_ATTRS),
        },
        attrs={"sample_interval_s": specs[0].attrs["sample_interval_s"], "psd_convention": PSD_CONVENTION},
    )


#: A bin is a candidate line when it exceeds the median of its LINE_NEIGHBOURS neighbours on each side by
#: LINE_FACTOR (and both adjacent bins); at most ``imu.bound.max_lines`` are tried, the most prominent first.
LINE_FACTOR = 2.0
LINE_NEIGHBOURS = 2


def find_lines(envelope: np.ndarray, f: np.ndarray) -> list[tuple[float, tuple[float, float]]]:
    """Candidate narrow lines of a channel's envelope, ``(f0, widths)``, the most prominent first.

    A line's ``f0`` is its bin's frequency; ``widths`` are the two damping
    ratios it is tried with, for a bin of width ``D`` (half the distance
    between the adjacent bins' frequencies):

    - *power-matched*: half-power width ``2 D / pi``, ``zeta = D / (pi f0)``.
      Its peak, set on the bin's excess over the other terms, then carries
      exactly the bin's excess power (a Lorentzian's area is ``pi / 2`` times
      peak x half-power width): the line's variance is the power the estimate
      measured in the bin, not more.
    - *bin-wide*: half-power width ``D``, ``zeta = D / (2 f0)``, whose
      flanks also cover a line that the estimate spread into the next bins.
    """
    E, n, w = np.asarray(envelope, float), len(f), LINE_NEIGHBOURS
    found = []
    for k in range(w, n - w):
        around = np.median(np.r_[E[k - w : k], E[k + 1 : k + 1 + w]])
        if E[k] > LINE_FACTOR * around and E[k] > max(E[k - 1], E[k + 1]):
            width = 0.5 * (f[k + 1] - f[k - 1])
            zetas = (min(0.5, width / (np.pi * f[k])), min(0.5, 0.5 * width / f[k]))
            found.append((E[k] / around, float(f[k]), tuple(float(z) for z in zetas)))
    return [(f0, z) for _, f0, z in sorted(found, reverse=True)]


#: How far from a line's frequency (relative) a recording's peak is looked for when measuring the line's spread.
LINE_SEARCH = 0.5


def tolerant_envelope(envelope: np.ndarray, f: np.ndarray, lines: Sequence[float], tolerance: float) -> np.ndarray:
    """Return the envelope with each line's peak held over the band its frequency may move in.

    A line found at the bin ``f0`` may sit anywhere in that bin, ``[lo, hi]`` (its edges: the geometric means
    of neighbouring bins' frequencies), and may move by ``tolerance`` (relative) from there: every bin ``j``
    overlapping ``[lo (1 - tolerance), hi (1 + tolerance)]`` is raised to the level the line's power has there,
    ``E_k w_k / w_j`` (a bin's value is the power in it over its width ``w``). A unit whose line (of the same
    power, narrower than a bin) sits anywhere in that band lies under a bound of this envelope.
    """
    f = np.asarray(f, dtype=float)
    mid = np.sqrt(f[1:] * f[:-1])
    lo = np.r_[f[0] ** 2 / mid[0], mid]
    hi = np.r_[mid, f[-1] ** 2 / mid[-1]]
    out = np.array(envelope, dtype=float)
    for f0 in lines:
        k = int(np.argmin(np.abs(f - f0)))
        band = (hi > lo[k] * (1.0 - tolerance)) & (lo < hi[k] * (1.0 + tolerance))
        out[band] = np.maximum(out[band], envelope[k] * (hi[k] - lo[k]) / (hi[band] - lo[band]))
    return out


def line_spread(rows: np.ndarray, f: np.ndarray, f0: float, search: float = LINE_SEARCH) -> float:
    """Return the relative spread of a line's frequency over recordings: ``max |f_r / f0 - 1|`` (0: none moves).

    ``rows`` are the recordings' PSDs of one channel on the bins ``f``; each recording's peak is its largest bin
    within ``[f0 / (1 + search), f0 (1 + search)]``, counted where it stands ``LINE_FACTOR`` above the median of
    that search window (the recording shows the line).
    """
    band = (f >= f0 / (1.0 + search)) & (f <= f0 * (1.0 + search))
    if band.sum() < 3:
        return 0.0
    spread = 0.0
    for r in np.asarray(rows, dtype=float):
        k = int(np.argmax(r[band]))
        if r[band][k] > LINE_FACTOR * np.median(r[band]):
            spread = max(spread, abs(f[band][k] / f0 - 1.0))
    return spread


def line_tolerance(rows: np.ndarray, f: np.ndarray, envelope: np.ndarray, max_lines: int, minimum: float) -> float:
    """Return a channel's line tolerance: the recordings' largest line spread (:func:`line_spread`), >= ``minimum``.

    0 where the channel has no candidate line (:func:`find_lines` on ``envelope``, the first ``max_lines``).
    """
    lines = [f0 for f0, _ in find_lines(envelope, f)[: max(0, int(max_lines))]]
    if not lines:
        return 0.0
    return max(float(minimum), *(line_spread(rows, f, f0) for f0 in lines))


def fit_with_lines(
    envelope: np.ndarray, f: np.ndarray, dt: float, tau_grid: np.ndarray, max_lines: int, tolerance: float = 0.0
) -> CompositeFit:
    """Fit Eq. 26's bound, then give each candidate line its own term where that lowers the predicted variance.

    Candidate lines come from :func:`find_lines`, each tried at both its widths; the predicted variance is
    :meth:`~tropobound.noise.bound.CompositeFit.stationary_variance`. A line is kept, at the width that predicts
    less, with the tightest bound of the tau_G scan among those that predict less than the best bound so far; the
    paper's bound when no line pays. It keeps the fit without lines (``without_lines``).

    With a ``tolerance`` (relative, ``imu.bound.line_tolerance``) every fit is of the envelope with each
    candidate line held over ``f0 (1 +- tolerance)`` (:func:`tolerant_envelope`), and a line term is at least as
    wide as that band (``zeta >= tolerance``): the bound covers the line wherever in the band it sits.
    """
    candidates = find_lines(envelope, f)[: max(0, int(max_lines))]
    if tolerance > 0 and candidates:
        envelope = tolerant_envelope(envelope, f, [f0 for f0, _ in candidates], tolerance)
        candidates = [(f0, tuple(min(0.5, max(z, tolerance)) for z in zetas)) for f0, zetas in candidates]
    base = fit_composite(envelope, f, dt, tau_grid)
    best, chosen = base, []
    for f0, zetas in candidates:
        trials = []
        for zeta in zetas:
            line = (f0, zeta)
            trial = fit_composite(
                envelope, f, dt, tau_grid, lines=(*chosen, line), max_variance=best.stationary_variance(dt)
            )
            if trial is not None and len(trial.lines) > len(best.lines):
                trials.append((trial.stationary_variance(dt), len(trials), trial, line))
        if trials:
            _, _, best, line = min(trials)
            chosen = [*chosen, line]
    return dataclasses.replace(best, without_lines=base) if best.lines else best


def fit_channels(
    env: xr.Dataset, tau_grid: np.ndarray, max_lines: int = 0, tolerances: dict[str, float] | None = None
) -> dict[str, CompositeFit]:
    """:func:`fit_with_lines` for every channel of the envelope (``tolerances``: each channel's line tolerance)."""
    dt = env.attrs["sample_interval_s"]
    f = env["frequency"].values
    tol = tolerances or {}
    return {
        str(c): fit_with_lines(env["envelope"].sel(channel=c).values, f, dt, tau_grid, max_lines, tol.get(str(c), 0.0))
        for c in env["channel"].values
    }


def channel_line_tolerances(
    specs: list[xr.Dataset], env: xr.Dataset, max_lines: int, minimum: float
) -> dict[str, float]:
    """Per channel, :func:`line_tolerance` over the recordings' upper limits on the envelope's bins."""
    f = env["frequency"].values
    return {
        str(c): line_tolerance(
            np.stack([s["psd_upper"].sel(channel=c, frequency=f).values for s in specs]),
            f,
            env["envelope"].sel(channel=c).values,
            max_lines,
            minimum,
        )
        for c in env["channel"].values
    }


def tolerance_price(fit: CompositeFit, fixed: CompositeFit, tolerance: float, f: np.ndarray, dt: float) -> dict:
    """Return what a channel's line tolerance costs against fixed lines, before any lift: variance and PSD ratios."""
    with np.errstate(divide="ignore", invalid="ignore"):
        db = 10.0 * np.log10(fit.model.sampled_psd(f, dt) / fixed.model.sampled_psd(f, dt))
    return {
        "line_tolerance": tolerance,
        "line_tolerance_price": {
            "variance_ratio": float(fit.stationary_variance(dt) / fixed.stationary_variance(dt)),
            "max_psd_db": float(np.nanmax(db)),
            "what": "the bound with lines held over f0 (1 +- line_tolerance) against fixed lines: the variance per "
            "sample it predicts (random walk aside) and its largest PSD rise, before the lift",
        },
    }


def bound_channels(
    specs: list[xr.Dataset], b: ImuBoundSection
) -> tuple[xr.Dataset, dict[str, CompositeFit], list[Calibration], dict[str, dict]]:
    """Return the recordings' spectra to each channel's offered bound.

    Envelope, white + FOGM + random-walk fit (Eq. 26), each recording held out in turn, and the lift to
    ``imu.bound.coverage`` (:mod:`tropobound.stages.coverage`) plus ``margin_db``.

    Parameters
    ----------
    specs : list of xarray.Dataset
        :func:`spectra` of each recording.
    b : ImuBoundSection
        The ``imu.bound`` configuration (``tau_grid``, ``coverage``, ``coverage_strict``, ``margin_db``).

    Returns
    -------
    env : xarray.Dataset
        :func:`channel_envelope`, with ``bound``: each channel's offered model, sampled.
    fits : dict of str to CompositeFit
        Per channel, lifted by the dB recorded in ``coverage[channel]["lift_db"]``.
    calibrations : list of Calibration
        One per channel (its units the recordings; none held out with a single recording).
    coverage : dict of str to dict
        Per channel, :func:`tropobound.stages.coverage.coverage_record` of its calibration.
    """
    env = channel_envelope(specs)
    taus = np.geomspace(b.tau_grid.min_s, b.tau_grid.max_s, b.tau_grid.n)
    max_lines = b.max_lines
    tolerances = channel_line_tolerances(specs, env, max_lines, b.line_tolerance)
    fits = fit_channels(env, taus, max_lines, tolerances)
    dt = env.attrs["sample_interval_s"]
    f = env["frequency"].values
    fixed = {  # the price's reference: refitted only where a tolerance changed the fit
        c: fit_with_lines(env["envelope"].sel(channel=c).values, f, dt, taus, max_lines) if tolerances[c] else fit
        for c, fit in fits.items()
    }

    def fit(envelope, f, channel):
        m = fit_with_lines(envelope, f, dt, taus, max_lines, tolerances[channel]).model
        return m, m.sampled_psd(f, dt)

    shape = spread_shape if b.lift == "spread" else None
    cals = recording_coverage(
        specs, fit, coverage=b.coverage, strict=b.coverage_strict, shape=shape, confidence=b.confidence
    )
    margin = b.margin_db
    coverage = {}
    refit = partial(fit_with_lines, f=f, dt=dt, tau_grid=taus, max_lines=max_lines)
    for c in fits:
        coverage[c] = coverage_record(cals[c]) | tolerance_price(fits[c], fixed[c], tolerances[c], f, dt)
        fits[c] = lifted_fit(fits[c], cals[c], margin, env["envelope"].sel(channel=c).values, f, dt, refit)
        coverage[c]["lift_db"] = cals[c].applied_db + margin
        coverage[c]["lift_db_min"] = float(np.min(cals[c].lift_db)) + margin
    env["bound"] = (
        ("channel", "frequency"),
        np.stack([fits[str(c)].model.sampled_psd(f, dt) for c in env["channel"].values]),
        {"long_name": "white + FOGM + random-walk bound (Eq. 26), sampled"},
    )
    return env, fits, list(cals.values()), coverage


def lifted_fit(
    fit: CompositeFit,
    cal: Calibration,
    margin_db: float,
    envelope: np.ndarray,
    f: np.ndarray,
    dt: float,
    refit: Callable[[np.ndarray], CompositeFit],
) -> CompositeFit:
    """Return the offered bound: ``fit`` lifted by the calibration's lift plus ``margin_db``.

    A uniform lift raises every term (:meth:`~tropobound.noise.bound.CompositeFit.inflated`). A shaped one
    (:func:`~tropobound.stages.coverage.spread_shape`) is not a raise of the terms: the bound is refitted by
    ``refit`` (the run's :func:`fit_with_lines`, envelope -> fit) above the fitted PSD lifted by
    ``cal.lift_db + margin_db``, so it lies on or above that at every frequency, and its margin is stated over
    the envelope.
    """
    if cal.shape is None or cal.applied_db <= 0:
        return fit.inflated(cal.applied_db + margin_db, envelope, f, dt)
    target = fit.model.sampled_psd(f, dt) * 10.0 ** ((cal.lift_db + margin_db) / 10.0)
    out = refit(target)
    margin, at = check_bound(out.model.sampled_psd(f, dt), envelope, f)
    return dataclasses.replace(out, min_margin_db=margin, margin_frequency=at)


def datasheet_specs() -> pd.DataFrame:
    """Return the manufacturer noise figures shipped with the package (STIM300, ADIS16405, ADIS16488)."""
    from importlib.resources import files

    return pd.read_csv(files("tropobound") / "data" / "imu_datasheet_specs.csv")


def spec_for(name: str, kind: str):
    """Return the datasheet PSD (white + flicker, :func:`tropobound.allan.spec_model`) of IMU ``name``, one kind."""
    df = datasheet_specs()
    row = df[df["imu"] == name]
    if row.empty:
        raise InputError("imu.datasheet", f"no datasheet for IMU {name!r}; known: {', '.join(df['imu'])}")
    r = row.iloc[0]
    if kind == "gyro":
        return spec_model("gyro", float(r["gyro_arw_deg_per_sqrt_h"]), float(r["gyro_bias_instability_deg_per_h"]))
    return spec_model("accel", float(r["accel_vrw_m_per_s_per_sqrt_h"]), float(r["accel_bias_instability_mg"]))


def check_noise_levels(specs: list[xr.Dataset], spec_name: str | None, factor: float = 10.0) -> None:
    """Refuse a channel whose white noise is ``factor`` times its datasheet's or more, either way.

    The recording's PSD over its top decade (where white noise dominates) against the datasheet's PSD
    there (``imu.datasheet``, :func:`spec_for`), as an amplitude ratio: a recording in rad/s labelled
    deg/s reads 57 times too quiet, the reverse 57 times too loud, g labelled mg 1000 times. None:
    no datasheet named, nothing to check against.
    """
    if not spec_name:
        return
    for sp in specs:
        f = sp["frequency"].values
        top = f >= f.max() / 10
        for c, kind in zip(sp["channel"].values, sp["kind"].values):
            ref = spec_for(spec_name, str(kind)).psd(f[top])
            ratio = float(np.sqrt(np.median(sp["psd"].sel(channel=c).values[top] / ref)))
            if not 1 / factor < ratio < factor:
                raise InputError(
                    sp.attrs.get("source", sp.attrs.get("recording", "?")),
                    f"recording {sp.attrs.get('recording', '?')}: channel {c}: white noise {ratio:.3g} times the "
                    f"{spec_name} datasheet's (imu.datasheet), {'louder' if ratio > 1 else 'quieter'} by more than "
                    f"{factor:g} times: {_unit_guess(str(kind), ratio)} Fix imu.channel_units (or the file's "
                    'units), or set imu.datasheet to this sensor\'s row ("" for none)',
                )


def _unit_guess(kind: str, ratio: float) -> str:
    """Return what a noise ratio to the datasheet suggests about the units."""
    looks = {
        "gyro": ((180 / np.pi, "deg/s labelled rad/s?"), (np.pi / 180, "rad/s labelled deg/s?")),
        "accel": ((G0, "m/s2 labelled g?"), (1 / G0, "g labelled m/s2?")),
    }[kind]
    best = min(looks, key=lambda x: abs(np.log(ratio / x[0])))
    return f"it looks like {best[1]}" if abs(np.log(ratio / best[0])) < np.log(3) else "are the units right?"


def imu_model_record(
    fits: dict[str, CompositeFit], env: xr.Dataset, specs: list[xr.Dataset], spec_name: str | None, provenance: dict
) -> dict:
    """``results/imu/model.json``.

    Per channel the bound (Table 1 parameters, SI and datasheet units), its discrete-time state-space form, its margin,
    the turn-on biases and how it compares with the datasheet.
    """
    dt = env.attrs["sample_interval_s"]
    f = env["frequency"].values
    out = {
        "model": "white+fogm+random_walk (Eq. 26)"
        + (" + spectral lines" if any(x.lines for x in fits.values()) else ""),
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
            "lines": [_line_record(x) for x in fit.lines],
            "stationary_variance": fit.stationary_variance(dt),
            "quantisation": quantisation_check(
                np.array([int(s["levels"].sel(channel=c)) for s in specs]),
                np.array([float(s["quantisation_step"].sel(channel=c)) for s in specs]),
                fit,
                dt,
                unit,
            ),
        }
        if fit.without_lines is not None:
            b = fit.without_lines
            entry["without_lines"] = {
                "N": float(np.sqrt(b.level)),
                "sigma_G": b.sigma_g,
                "tau_G_s": b.tau_g,
                "K": b.K,
                "stationary_variance": b.stationary_variance(dt),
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


def attach_coverage(model: dict, coverage: dict[str, dict], requested: float | None, tau_grid: TauGrid) -> dict:
    """Return ``model`` with each channel's calibration (``bound_channels``' coverage records) and the warnings.

    The model's ``coverage_reached`` is the lowest channel's; ``warnings`` are the
    channels' unreachable levels and every tau_G at an end of ``imu.bound.tau_grid``
    (:func:`~tropobound.stages.fit.grid_edge_warning`). A channel whose FOGM is not
    used (sigma_G = 0) has no tau_G to widen, so its tau_G is never warned about.
    """
    channels = {}
    for c, e in model["channels"].items():
        edge = (
            grid_edge_warning(e["tau_G_s"], tau_grid, "imu.bound.tau_grid", f"{c}: tau_G") if e["sigma_G"] > 0 else ""
        )
        quantised = e["quantisation"]["warning"]
        channels[c] = e | {
            "warnings": [w for w in (edge, f"{c}: {quantised}" if quantised else "") if w],
            "inflation_db": coverage[c]["lift_db"],
            "coverage": coverage[c],
        }
    return model | {
        "channels": channels,
        "coverage_requested": requested,
        "coverage_reached": min(r["coverage_reached"] for r in coverage.values()),
        "confidence": min(r["confidence"] for r in coverage.values()),
        "n_units": max(r["n_units"] for r in coverage.values()),
        "held_out": "recording",
        "warnings": [r["warning"] for r in coverage.values() if r["warning"]]
        + [w for e in channels.values() for w in e["warnings"]],
    }


@dataclass(frozen=True)
class ImuResult:
    """What :func:`fit_imu` returns.

    Attributes
    ----------
    envelope : xarray.Dataset
        :func:`channel_envelope` with each channel's ``bound`` (``results/imu/envelope.nc``).
    fits : dict of str to CompositeFit
        Per channel, the bound offered, lifted.
    calibrations : list of Calibration
        One per channel, the recordings its units.
    coverage : dict of str to dict
        Per channel, the calibration's record.
    record : dict
        ``results/imu/model.json``.
    """

    envelope: xr.Dataset
    fits: dict[str, CompositeFit]
    calibrations: list[Calibration]
    coverage: dict[str, dict]
    record: dict


def read_recording(path: str | os.PathLike, imu: ImuSection) -> xr.Dataset:
    """Read a recording as ``imu.recordings`` are: ``imu.variable``, ``channel_units``, ``mat`` and ``limits``."""
    from tropobound.io.imu import read_imu

    return read_imu(path, imu.variable, imu.channel_units or None, imu.limits, imu.mat)


def recording_spectra(rec: xr.Dataset, imu: ImuSection, threads: int = 1) -> xr.Dataset:
    """Return a recording's spectra and Allan deviation by ``imu.psd`` and ``imu.allan`` (rule imu_spectra)."""
    return spectra(rec, ImuSpectraParams.from_config(imu.psd), imu.allan.min_clusters, threads=threads)


def named_datasheet(specs: list[xr.Dataset], configured: str) -> str | None:
    """Return the datasheet row to compare with: ``imu.datasheet``, else the one every recording names, else None.

    A recording names its sensor by a netCDF ``datasheet`` attribute (the synthetic default's STIM300); nothing is
    drawn or checked against a datasheet no one named.
    """
    if configured:
        return configured
    named = {s.attrs.get("datasheet") for s in specs}
    return named.pop() if len(named) == 1 and None not in named else None


def quantisation_check(spec_levels: np.ndarray, steps: np.ndarray, fit: CompositeFit, dt: float, unit: str) -> dict:
    """Return a channel's quantisation: its fewest levels and largest step over the recordings, and the check.

    Quantised (at most :data:`~tropobound.io.imu.QUANTISED_LEVELS` levels in some recording), its rounding noise
    is ``step**2 / 12`` per sample; the bound's white level per sample (``level / dt``) must be at least that.
    """
    step = float(np.max(steps))
    noise = step**2 / 12.0
    white = fit.level / dt
    quantised = bool(np.min(spec_levels) <= QUANTISED_LEVELS)
    out = {
        "levels": int(np.min(spec_levels)),
        "step": step,
        "quantised": quantised,
        "noise_var_per_sample": noise,
        "white_var_per_sample": white,
        "white_covers": bool(white >= noise),
        "warning": "",
    }
    if quantised:
        covers = "covers" if out["white_covers"] else "does NOT cover"
        out["warning"] = (
            f"quantised: {out['levels']} distinct values, step {step:.4g} {unit} (rounding noise {noise:.3g} "
            f"({unit})^2 per sample); the bound's white part {covers} it "
            f"({white:.3g} ({unit})^2 per sample)"
        )
    return out


def fit_imu(specs: list[xr.Dataset], imu: ImuSection, inputs: dict[str, str]) -> ImuResult:
    """Check, bound, calibrate and record the channels: what rule ``imu_model`` and :func:`tropobound.imu.fit` run.

    ``specs`` are the recordings' :func:`recording_spectra`; ``inputs`` each recording's name or path -> its
    SHA-256, for the record's provenance (with the ``imu`` settings the model depends on).
    """
    datasheet = named_datasheet(specs, imu.datasheet)
    check_noise_levels(specs, datasheet)
    env, fits, cals, coverage = bound_channels(specs, imu.bound)
    provenance = {
        "tropobound_version": __version__,
        "config": imu.model_dump(mode="json", include=set(IMU_MODEL_KEYS)),
        "inputs": inputs,
    }
    record = imu_model_record(fits, env, specs, datasheet, provenance)
    record = attach_coverage(record, coverage, imu.bound.coverage, imu.bound.tau_grid)
    return ImuResult(env, fits, cals, coverage, record)


def _line_record(line) -> dict:
    """Return a line term in the units a filter takes: its variance and the continuous driving PSD ``q``."""
    return {
        "f0_hz": line.f0,
        "zeta": line.zeta,
        "width_hz": 2 * line.zeta * line.f0,
        "sigma": line.sigma,
        "variance": line.sigma**2,
        "q_continuous": line.q,
    }


def _datasheet_units(kind: str, N: float, fit: CompositeFit) -> dict:
    """Return the bound in the units datasheets use: random walk per sqrt(h), FOGM sigma in deg/h or mg."""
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
    """Return the bound of one channel of ``model.json`` as a :class:`tropobound.models.SumModel`."""
    from tropobound.noise.models import FOGM, RandomWalk, SpectralLine, SumModel, WhiteNoise

    lines = tuple(SpectralLine(x["sigma"], x["f0_hz"], x["zeta"]) for x in entry.get("lines", []))
    return SumModel(
        (WhiteNoise(entry["white_level"]), FOGM(entry["sigma_G"], entry["tau_G_s"]), RandomWalk(entry["K"]), *lines)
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
